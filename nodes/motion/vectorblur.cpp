// vectorblur: motion blur as a gather over time (docs/motion-blur.md; assumptions in vectorblur.h).
//
// Per output pixel X and per time t of the shutter, a few candidate pixels q are asked whether
// their own path brings them onto X at t: X itself, the pixel X's own motion points back to, and
// the pixel the neighbourhood's dominant motion points back to (each refined once through that
// pixel's own motion, which solves q + D_q(t) = X where motion varies across a surface, as on a
// turning box). The nearest of those that land composites over the farther ones; what none
// covers is the farthest candidate's colour, the background continued behind what moved.
// This is McGuire et al.'s reconstruction filter (2012) with its foreground/background
// classification made exact per time sample instead of per sample along one line: a moving
// foreground spreads over the background (the dominant candidate lands there), the background it
// uncovers shows (nothing lands, the farther candidate fills), and a still surface in front of a
// moving one stays sharp (it lands on itself at every t and is nearer).
#include "nodes/motion/vectorblur.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>

namespace prism::nodes::motion {

namespace {

constexpr int kTile = 16;

// A pixel's path: its offset at time t (frames) from where it is at the frame.
struct Path {
  float px, py, nx, ny;
  bool curved;
  void at(float t, float& dx, float& dy) const {
    if (curved) {
      // The parabola through prev (t = -1), 0 (t = 0) and next (t = 1).
      const float ax = 0.5f * (nx - px), ay = 0.5f * (ny - py), bx = 0.5f * (nx + px), by = 0.5f * (ny + py);
      dx = t * (ax + t * bx);
      dy = t * (ay + t * by);
    } else if (t >= 0) {
      dx = t * nx;
      dy = t * ny;
    } else {
      dx = -t * px;
      dy = -t * py;
    }
  }
};

// The farthest the path strays from the pixel within the shutter (sampled: a parabola's
// extreme within a quarter frame is within a hair of the sampled one).
float extent(const Path& p, float t0, float t1) {
  float m = 0;
  for (int i = 0; i <= 8; ++i) {
    float dx, dy;
    p.at(t0 + (t1 - t0) * float(i) / 8.0f, dx, dy);
    m = std::max(m, std::sqrt(dx * dx + dy * dy));
  }
  return m;
}

float depthKey(float d) { return std::isfinite(d) && d > 0 ? d : std::numeric_limits<float>::infinity(); }

// A per-pixel jitter in [0, 1) that depends on the pixel alone (the same image for any thread
// count): the time strata's offset, which turns the strobing of S fixed copies into fine noise.
float jitter(int x, int y) {
  uint32_t h = uint32_t(x) * 0x8da6b343u ^ uint32_t(y) * 0xd8163841u;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return float(h >> 8) * (1.0f / 16777216.0f);
}

}  // namespace

namespace {
MotionPlanes sized(size_t n) {
  MotionPlanes p;
  p.prevX.resize(n), p.prevY.resize(n), p.nextX.resize(n), p.nextY.resize(n);
  return p;
}
}  // namespace

MotionPlanes fromPrismMotion(const float* u, const float* v, const float* bu, const float* bv, size_t n) {
  MotionPlanes p = sized(n);
  for (size_t i = 0; i < n; ++i) {
    // The point is at (x + u, y - v) on the next frame, in rows that run down.
    p.nextX[i] = u[i], p.nextY[i] = -v[i];
    p.prevX[i] = bu ? bu[i] : -u[i];
    p.prevY[i] = bv ? -bv[i] : v[i];
  }
  return p;
}

MotionPlanes fromCyclesVector(const float* X, const float* Y, const float* Z, const float* W, size_t n) {
  MotionPlanes p = sized(n);
  for (size_t i = 0; i < n; ++i) {
    p.prevX[i] = X[i], p.prevY[i] = -Y[i];
    p.nextX[i] = Z ? -Z[i] : -X[i];
    p.nextY[i] = W ? W[i] : Y[i];
  }
  return p;
}

Image vectorBlur(const Image& image, const MotionPlanes& motion, const std::vector<float>& depthIn,
                 const VectorBlurSettings& s, VectorBlurStats* stats) {
  const int W = image.width(), H = image.height();
  const size_t N = size_t(W) * H;
  const float t0 = s.shutterOpen, t1 = s.shutterClose;
  const bool curved = s.path == MotionPath::Curved;

  // Paths, shortened to max_length where they reach further.
  std::vector<Path> path(N);
  std::vector<float> ext(N);
  std::atomic<size_t> clamped{0};
  tbb::task_arena arena(s.threads > 0 ? s.threads : tbb::task_arena::automatic);
  auto rows = [&](int begin, int end, auto f) {
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<int>(begin, end, 4), [&](const tbb::blocked_range<int>& r) {
        for (int y = r.begin(); y != r.end(); ++y) f(y);
      });
    });
  };
  rows(0, H, [&](int y) {
    size_t local = 0;
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      Path p{motion.prevX[i], motion.prevY[i], motion.nextX[i], motion.nextY[i], curved};
      for (float* v : {&p.px, &p.py, &p.nx, &p.ny})
        if (!std::isfinite(*v)) *v = 0;
      // Vectors so long that the extent's squares would overflow a float are brought to 1e15 px
      // first, their directions kept: the extent is then finite and max_length shortens it.
      const float longest = std::max({std::fabs(p.px), std::fabs(p.py), std::fabs(p.nx), std::fabs(p.ny)});
      if (longest > 1e15f) {
        const float k = 1e15f / longest;
        p.px *= k, p.py *= k, p.nx *= k, p.ny *= k;
      }
      float e = extent(p, t0, t1);
      if (e > s.maxLength) {
        const float k = s.maxLength / e;
        p.px *= k, p.py *= k, p.nx *= k, p.ny *= k;
        e = s.maxLength;
        ++local;
      }
      path[i] = p;
      ext[i] = e;
    }
    clamped += local;
  });
  std::vector<float> depth(N);
  for (size_t i = 0; i < N; ++i) depth[i] = depthKey(depthIn[i]);

  // Tile maximum, then the longest path of any tile near enough to reach each tile (McGuire's
  // neighbour max, over as many tiles as max_length spans rather than a fixed 3x3).
  const int tw = (W + kTile - 1) / kTile, th = (H + kTile - 1) / kTile;
  std::vector<float> tileExt(size_t(tw) * th, 0.0f);
  std::vector<size_t> tileIdx(size_t(tw) * th, 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x, t = size_t(y / kTile) * tw + x / kTile;
      if (ext[i] > tileExt[t]) tileExt[t] = ext[i], tileIdx[t] = i;
    }
  std::vector<float> domExt(size_t(tw) * th, 0.0f);
  std::vector<size_t> domIdx(size_t(tw) * th, 0);
  // No further than the frame's tiles: a max_length of 1e10 px must not overflow the count.
  const int reach = int(std::min(std::ceil(double(s.maxLength) / kTile) + 1.0, double(std::max(tw, th))));
  for (int ty = 0; ty < th; ++ty)
    for (int tx = 0; tx < tw; ++tx) {
      float best = 0;
      size_t bi = 0;
      for (int sy = std::max(0, ty - reach); sy <= std::min(th - 1, ty + reach); ++sy)
        for (int sx = std::max(0, tx - reach); sx <= std::min(tw - 1, tx + reach); ++sx) {
          const float m = tileExt[size_t(sy) * tw + sx];
          const float gx = float(std::max(0, std::abs(sx - tx) - 1) * kTile);
          const float gy = float(std::max(0, std::abs(sy - ty) - 1) * kTile);
          if (m > best && std::sqrt(gx * gx + gy * gy) <= m + 1.0f) best = m, bi = tileIdx[size_t(sy) * tw + sx];
        }
      domExt[size_t(ty) * tw + tx] = best;
      domIdx[size_t(ty) * tw + tx] = bi;
    }

  const auto& channels = image.channels();
  const size_t C = channels.size();
  std::vector<const float*> src(C);
  std::vector<std::vector<float>> out(C);
  for (size_t k = 0; k < C; ++k) {
    src[k] = channels[k].data->data();
    out[k].resize(N);
  }
  const int S = std::max(1, s.samples);
  std::atomic<size_t> moving{0}, uncovered{0};
  rows(0, H, [&](int y) {
    std::vector<double> acc(C);
    size_t localMoving = 0, localUncovered = 0;
    for (int x = 0; x < W; ++x) {
      const size_t X = size_t(y) * W + x, tile = size_t(y / kTile) * tw + x / kTile;
      if (domExt[tile] == 0.0f) {
        for (size_t k = 0; k < C; ++k) out[k][X] = src[k][X];
        continue;
      }
      ++localMoving;
      std::fill(acc.begin(), acc.end(), 0.0);
      const Path& dom = path[domIdx[tile]];
      const float j = jitter(x, y);
      for (int i = 0; i < S; ++i) {
        const float t = t0 + (t1 - t0) * (float(i) + j) / float(S);
        // Candidates, and how far from X each one's path lands at t (the larger of |dx|, |dy|).
        std::array<size_t, 5> cand;
        std::array<float, 5> miss;
        int n = 0;
        auto add = [&](size_t q) {
          for (int k = 0; k < n; ++k)
            if (cand[size_t(k)] == q) return;
          float dx, dy;
          path[q].at(t, dx, dy);
          const float ex = float(int(q % W)) + dx - float(x), ey = float(int(q / W)) + dy - float(y);
          cand[size_t(n)] = q;
          miss[size_t(n)] = std::max(std::fabs(ex), std::fabs(ey));
          ++n;
        };
        auto back = [&](const Path& p) {
          float dx, dy;
          p.at(t, dx, dy);
          const int qx = std::clamp(int(std::lround(float(x) - dx)), 0, W - 1);
          const int qy = std::clamp(int(std::lround(float(y) - dy)), 0, H - 1);
          return size_t(qy) * W + qx;
        };
        add(X);
        for (const Path* p : std::array<const Path*, 2>{&path[X], &dom}) {
          const size_t q = back(*p);
          add(q);
          add(back(path[q]));
        }
        // The nearest of those landing within X's pixel (a nearest-pixel lookup of a uniform
        // motion always lands within half a pixel on each axis, so a uniformly moving edge is
        // exact); failing that, the nearest looked-up one landing within a pixel (motion that
        // varies across a surface, where the lookup and the refinement still miss by a little);
        // failing that, nothing lands and the farthest candidate stands for what the frame hid
        // behind the mover.
        size_t pick = size_t(-1), loose = size_t(-1), farthest = cand[0];
        for (int k = 0; k < n; ++k) {
          const size_t q = cand[size_t(k)];
          if (miss[size_t(k)] <= 0.5f && (pick == size_t(-1) || depth[q] < depth[pick])) pick = q;
          // X itself missing by over half a pixel has moved out of it: what shows there then is
          // what it uncovers, not a near miss.
          if (k > 0 && miss[size_t(k)] < 1.0f && (loose == size_t(-1) || depth[q] < depth[loose])) loose = q;
          if (depth[q] > depth[farthest]) farthest = q;
        }
        if (pick == size_t(-1)) pick = loose;
        if (pick == size_t(-1)) {
          ++localUncovered;
          pick = farthest;
        }
        for (size_t ch = 0; ch < C; ++ch) acc[ch] += src[ch][pick];
      }
      for (size_t k = 0; k < C; ++k) out[k][X] = float(acc[k] / double(S));
    }
    moving += localMoving;
    uncovered += localUncovered;
  });

  Image result(image.dataWindow(), image.displayWindow());
  for (size_t k = 0; k < C; ++k) result.addChannel(channels[k].name, std::move(out[k]));
  result.camera = image.camera;
  result.attributes = image.attributes;
  if (stats) {
    stats->movingPixels = moving;
    stats->uncoveredSamples = uncovered;
    stats->clampedPixels = clamped;
  }
  return result;
}

}  // namespace prism::nodes::motion
