// zdefocus: depth of field from a sharp image and its depth pass (docs/dof.md).
//
// gather: every output pixel averages the neighbours whose own circle of confusion covers it,
// each weighted by 1/area of its circle (scatter written as a gather). A neighbour behind the
// pixel may reach it only as far as the pixel's own circle, so a blurred background does not
// bleed over a sharper object in front of it.
//
// layered: the image is cut into layers by circle-of-confusion radius (1 px apart up to 8 px,
// then `layer_step` apart), each pixel going to the nearest. Layers whose circles are close
// (within 3 px or 30%) count as one surface that the layering cut in two: their blurs add, as
// every pixel of a continuous surface scatters its own light. A layer of another surface is
// composited "over" what lies behind it. Back to front, each layer is filled behind the nearer
// surfaces (push-pull interpolation of its premultiplied colour and coverage from the pixels
// next to them, the farther layers counting as known transparent), then blurred as a whole with
// its radius (at a coarser resolution above 8 px). The fill is what a blurred foreground
// reveals; without it a layer's edge would composite over nothing and darken. Filling behind a
// layer of the same surface instead would count that surface twice where its blur spreads out.
#include "nodes/zdefocus.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/error.h"
#include "core/plane.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

DefocusLens DefocusLens::fromCamera(const Camera& camera, int imageHeight) {
  DefocusLens lens;
  lens.apertureRadius = camera.apertureRadius;
  lens.focusDistance = camera.effectiveFocusDistance();
  lens.pixelsPerTan = 0.5f * float(imageHeight) / camera.tanHalfFov();
  return lens;
}

std::vector<float> depthFromZdepth(const std::vector<float>& zdepth, float near, float far) {
  std::vector<float> d(zdepth.size());
  for (size_t i = 0; i < d.size(); ++i) d[i] = near + (1.0f - zdepth[i]) * (far - near);
  return d;
}

namespace {

constexpr float kPi = 3.14159265358979f;

// The bokeh as a gauge: shape(o) <= radius is inside. A disc's gauge is |o|; a regular polygon
// inscribed in the circle has max_k (o . n_k) / cos(pi / blades) over its edge normals n_k.
// Offsets are in image pixels (y down); the polygon is oriented on screen (y up).
struct Bokeh {
  int blades = 0;
  std::vector<float> nx, ny;  // edge normals, screen orientation
  float apothem = 1;          // cos(pi / blades)
  Bokeh(int b, float rotationDeg) : blades(b) {
    if (blades < 3) return;
    apothem = std::cos(kPi / float(blades));
    for (int k = 0; k < blades; ++k) {
      const float a = (rotationDeg + 90.0f) * kPi / 180.0f + (float(k) + 0.5f) * 2.0f * kPi / float(blades);
      nx.push_back(std::cos(a));
      ny.push_back(std::sin(a));
    }
  }
  float gauge(float dx, float dy) const {
    if (blades < 3) return std::sqrt(dx * dx + dy * dy);
    float h = -HUGE_VALF;
    for (int k = 0; k < blades; ++k) h = std::max(h, dx * nx[k] - dy * ny[k]);
    return h / apothem;
  }
  // The chord of the shape of radius r at image row offset oy: [lo, hi] in x; false if empty.
  bool chord(float r, float oy, float& lo, float& hi) const {
    if (blades < 3) {
      const float q = r * r - oy * oy;
      if (q <= 0) return false;
      hi = std::sqrt(q);
      lo = -hi;
      return true;
    }
    lo = -HUGE_VALF;
    hi = HUGE_VALF;
    const float a = r * apothem, sy = -oy;
    for (int k = 0; k < blades; ++k) {
      const float rhs = a - ny[k] * sy;
      if (std::fabs(nx[k]) < 1e-6f) {
        if (rhs < 0) return false;
      } else if (nx[k] > 0) {
        hi = std::min(hi, rhs / nx[k]);
      } else {
        lo = std::max(lo, rhs / nx[k]);
      }
    }
    return hi > lo;
  }
};

// One row of a kernel of constant radius: the source row at `oy` rows above the output row
// contributes the integral of that row over [x + offL, x + offR] (pixel i spans [i, i+1)).
// The span's length is the shape's exact area within the row's strip, so the kernel integrates
// to the shape's area and its rim is antialiased.
struct SpanRow {
  int oy;
  int il, ir;    // floor of the offsets
  float fl, fr;  // their fractions
};

struct Kernel {
  std::vector<SpanRow> rows;
  int reach = 0;  // max |offset| in x or y, in pixels
  double area = 0;
};

Kernel makeKernel(const Bokeh& bokeh, float r) {
  Kernel k;
  const int K = int(std::ceil(r + 0.5f));
  for (int oy = -K; oy <= K; ++oy) {
    double len = 0, centre = 0;
    if (bokeh.blades < 3) {
      // Exact strip area of the disc: F(y) = y sqrt(r^2 - y^2) + r^2 asin(y / r).
      auto F = [r](double y) {
        y = std::clamp(y, -double(r), double(r));
        return y * std::sqrt(std::max(0.0, double(r) * r - y * y)) + double(r) * r * std::asin(y / r);
      };
      len = F(oy + 0.5) - F(oy - 0.5);
    } else {
      constexpr int kSub = 64;
      double weighted = 0;
      for (int s = 0; s < kSub; ++s) {
        float lo, hi;
        if (!bokeh.chord(r, float(oy) - 0.5f + (float(s) + 0.5f) / kSub, lo, hi)) continue;
        len += double(hi - lo) / kSub;
        weighted += double(hi - lo) / kSub * 0.5 * double(hi + lo);
      }
      if (len > 0) centre = weighted / len;
    }
    if (len <= 1e-9) continue;
    // Output x gathers sources q with x - q in [centre - len/2, centre + len/2].
    const double offL = 0.5 - centre - 0.5 * len, offR = 0.5 - centre + 0.5 * len;
    SpanRow row;
    // The kernel is applied as a gather, so the source row is the output row minus the offset.
    row.oy = -oy;
    row.il = int(std::floor(offL));
    row.fl = float(offL - row.il);
    row.ir = int(std::floor(offR));
    row.fr = float(offR - row.ir);
    k.rows.push_back(row);
    k.area += len;
    k.reach = std::max({k.reach, std::abs(oy), std::abs(row.il) + 1, std::abs(row.ir) + 1});
  }
  return k;
}

template <class F>
void parallelRows(int begin, int end, F f) {
  tbb::parallel_for(tbb::blocked_range<int>(begin, end, 4), [&](const tbb::blocked_range<int>& r) {
    for (int y = r.begin(); y != r.end(); ++y) f(y);
  });
}

// ---------------------------------------------------------------------------------------------
// gather

struct GatherTables {
  std::vector<int> dx, dy;
  std::vector<float> h;        // gauge of each offset, ascending
  std::vector<float> invArea;  // 1 / area of the soft-rimmed shape, per radius step
  static constexpr float kStep = 1.0f / 32.0f;
  float coverage(float c, float gauge) const { return std::clamp(c - gauge + 0.5f, 0.0f, 1.0f); }
  float inverseArea(float c) const {
    const float u = (c - 0.5f) / kStep;
    const int i = std::min(int(u), int(invArea.size()) - 2);
    const float t = u - float(i);
    return invArea[i] * (1.0f - t) + invArea[i + 1] * t;
  }
};

GatherTables makeGatherTables(const Bokeh& bokeh, float maxRadius) {
  GatherTables t;
  const int K = int(std::ceil(maxRadius + 1.0f));
  struct Off {
    int dx, dy;
    float h;
  };
  std::vector<Off> offs;
  for (int dy = -K; dy <= K; ++dy)
    for (int dx = -K; dx <= K; ++dx) {
      const float h = bokeh.gauge(float(dx), float(dy));
      if (h <= maxRadius + 0.5f) offs.push_back({dx, dy, h});
    }
  std::stable_sort(offs.begin(), offs.end(), [](const Off& a, const Off& b) { return a.h < b.h; });
  for (const auto& o : offs) {
    t.dx.push_back(o.dx);
    t.dy.push_back(o.dy);
    t.h.push_back(o.h);
  }
  const int steps = int(std::ceil((maxRadius - 0.5f) / GatherTables::kStep)) + 2;
  t.invArea.resize(size_t(steps));
  for (int i = 0; i < steps; ++i) {
    const float c = 0.5f + float(i) * GatherTables::kStep;
    double area = 0;
    for (size_t j = 0; j < t.h.size() && t.h[j] < c + 0.5f; ++j) area += t.coverage(c, t.h[j]);
    t.invArea[size_t(i)] = float(1.0 / area);
  }
  return t;
}

void gather(const std::vector<const float*>& src, const std::vector<float>& coc, int W, int H, float maxRadius,
            const Bokeh& bokeh, const std::vector<float*>& out, std::vector<uint8_t>& reached) {
  const GatherTables tab = makeGatherTables(bokeh, maxRadius);
  const size_t C = src.size();
  // A pixel can only be reached from pixels within the largest circle around it: per tile, the
  // search radius is the largest circle of any tile near enough to reach it.
  constexpr int T = 16;
  const int tw = (W + T - 1) / T, th = (H + T - 1) / T;
  std::vector<float> tileMax(size_t(tw) * th, 0.0f), tileReach(size_t(tw) * th, 0.0f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float& m = tileMax[size_t(y / T) * tw + x / T];
      m = std::max(m, std::fabs(coc[size_t(y) * W + x]));
    }
  const int tr = int(std::ceil(maxRadius / T)) + 1;
  for (int ty = 0; ty < th; ++ty)
    for (int tx = 0; tx < tw; ++tx) {
      float r = 0;
      for (int sy = std::max(0, ty - tr); sy <= std::min(th - 1, ty + tr); ++sy)
        for (int sx = std::max(0, tx - tr); sx <= std::min(tw - 1, tx + tr); ++sx) {
          const float gx = float(std::max(0, std::abs(sx - tx) - 1) * T);
          const float gy = float(std::max(0, std::abs(sy - ty) - 1) * T);
          const float m = tileMax[size_t(sy) * tw + sx];
          if (std::sqrt(gx * gx + gy * gy) <= m + 1.0f) r = std::max(r, m);
        }
      tileReach[size_t(ty) * tw + tx] = r;
    }
  parallelRows(0, H, [&](int y) {
    std::vector<double> acc(C);
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      const float sp = coc[p], cp = std::fabs(sp);
      const float limit = tileReach[size_t(y / T) * tw + x / T] + 0.5f;
      std::fill(acc.begin(), acc.end(), 0.0);
      double wsum = 0;
      bool others = false;
      for (size_t j = 0; j < tab.h.size() && tab.h[j] < limit; ++j) {
        const int qx = x - tab.dx[j], qy = y - tab.dy[j];
        if (qx < 0 || qy < 0 || qx >= W || qy >= H) continue;
        const size_t q = size_t(qy) * W + qx;
        const float sq = coc[q];
        float c = std::fabs(sq);
        if (sq > sp) c = std::min(c, cp);  // q lies behind p
        c = std::max(c, 0.5f);
        const float cover = tab.coverage(c, tab.h[j]);
        if (cover <= 0.0f) continue;
        const double w = double(cover) * tab.inverseArea(c);
        for (size_t k = 0; k < C; ++k) acc[k] += w * src[k][q];
        wsum += w;
        others = others || q != p;
      }
      reached[p] = others ? 1 : 0;
      for (size_t k = 0; k < C; ++k) out[k][p] = float(acc[k] / wsum);
    }
  });
}

// ---------------------------------------------------------------------------------------------
// layered

struct Box {
  int x0, y0, x1, y1;  // [x0, x1) x [y0, y1)
  bool empty() const { return x1 <= x0 || y1 <= y0; }
};

// A stack of planes at one resolution: `planes` value planes (premultiplied) and one weight.
struct Planes {
  int w = 0, h = 0;
  std::vector<std::vector<float>> v;
  std::vector<float> wgt;
  void resize(int w_, int h_, size_t n) {
    w = w_;
    h = h_;
    // Buffers of an earlier layer are kept (fresh pages cost as much as the work) and not
    // cleared: every value is written before it is read.
    v.resize(n);
    for (auto& plane : v) plane.resize(size_t(w) * h);
    wgt.resize(size_t(w) * h);
  }
};

// Bilinear sample of a plane of size w x h at the position of pixel (x, y) of a plane twice or
// `scale` times as fine (pixel centres aligned).
inline void bilinearSetup(int x, int scale, int w, int& i0, int& i1, float& t) {
  const float u = std::clamp((float(x) + 0.5f) / float(scale) - 0.5f, 0.0f, float(w - 1));
  i0 = int(u);
  i1 = std::min(i0 + 1, w - 1);
  t = u - float(i0);
}

// Push-pull (Gortler et al. 1996): fills what the weights leave open from coarser averages,
// leaving fully known pixels as they are. On return v holds complete (weight 1) values.
// Only pixels with `feeds` set build the coarser levels; the others keep their values but are
// not interpolated from. `levels` is scratch kept between calls.
void pushPull(Planes& level0, std::vector<Planes>& levels, const std::vector<uint8_t>& feeds) {
  if (levels.empty()) levels.resize(1);
  std::swap(levels[0], level0);
  const size_t n = levels[0].v.size();
  size_t count = 1;
  while (levels[count - 1].w > 1 || levels[count - 1].h > 1) {
    if (levels.size() <= count) levels.resize(count + 1);
    const Planes& f = levels[count - 1];
    Planes& c = levels[count];
    c.resize((f.w + 1) / 2, (f.h + 1) / 2, n);
    parallelRows(0, c.h, [&](int y) {
      for (int x = 0; x < c.w; ++x) {
        double ws = 0;
        double vs[16] = {0};
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx) {
            const int fx = 2 * x + dx, fy = 2 * y + dy;
            if (fx >= f.w || fy >= f.h) continue;
            const size_t i = size_t(fy) * f.w + fx;
            if (count == 1 && !feeds[i]) continue;
            ws += f.wgt[i];
            for (size_t k = 0; k < n; ++k) vs[k] += f.v[k][i];
          }
        const size_t o = size_t(y) * c.w + x;
        if (ws <= 0) {
          c.wgt[o] = 0;
          for (size_t k = 0; k < n; ++k) c.v[k][o] = 0;
          continue;
        }
        const double wc = std::min(1.0, ws);
        c.wgt[o] = float(wc);
        for (size_t k = 0; k < n; ++k) c.v[k][o] = float(vs[k] * (wc / ws));
      }
    });
    ++count;
  }
  {
    Planes& top = levels[count - 1];
    for (size_t k = 0; k < n; ++k) top.v[k][0] = top.wgt[0] > 0 ? top.v[k][0] / top.wgt[0] : 0.0f;
    top.wgt[0] = 1;
  }
  for (size_t l = count - 1; l-- > 0;) {
    Planes& f = levels[l];
    const Planes& c = levels[l + 1];
    parallelRows(0, f.h, [&](int y) {
      int y0, y1;
      float ty;
      bilinearSetup(y, 2, c.h, y0, y1, ty);
      for (int x = 0; x < f.w; ++x) {
        const size_t i = size_t(y) * f.w + x;
        const float open = 1.0f - std::min(1.0f, f.wgt[i]);
        if (open <= 0.0f) continue;
        int x0, x1;
        float tx;
        bilinearSetup(x, 2, c.w, x0, x1, tx);
        for (size_t k = 0; k < n; ++k) {
          const auto& cv = c.v[k];
          const float a = cv[size_t(y0) * c.w + x0] * (1 - tx) + cv[size_t(y0) * c.w + x1] * tx;
          const float b = cv[size_t(y1) * c.w + x0] * (1 - tx) + cv[size_t(y1) * c.w + x1] * tx;
          f.v[k][i] += open * (a * (1 - ty) + b * ty);
        }
        f.wgt[i] = 1;
      }
    });
  }
  std::swap(levels[0], level0);
}

// Blurs every plane with the kernel (data outside the planes is zero) and divides by the
// kernel's weight inside the frame, so circles cut by the frame edge keep their brightness.
// `frameW`, `frameH`: the frame's extent in this grid, from the planes' origin (ox, oy).
// `prefix` is scratch kept between calls.
void blurPlanes(const Kernel& kernel, std::vector<std::vector<float>>& planes, int w, int h, int ox, int oy,
                float frameW, float frameH, std::vector<std::vector<float>>& prefix) {
  const size_t n = planes.size();
  const int pad = kernel.reach + 2, pw = w + 2 * pad + 1;
  // Row prefix sums with constant extension on both sides: P[i] = sum of the row before i.
  prefix.resize(n);
  for (auto& pl : prefix) pl.resize(size_t(pw) * h);
  parallelRows(0, h, [&](int y) {
    for (size_t k = 0; k < n; ++k) {
      float* P = prefix[k].data() + size_t(y) * pw;
      const float* row = planes[k].data() + size_t(y) * w;
      double s = 0;
      for (int i = 0; i < pad; ++i) P[i] = 0;
      for (int x = 0; x < w; ++x) {
        P[pad + x] = float(s);
        s += row[x];
      }
      for (int i = pad + w; i < pw; ++i) P[i] = float(s);
    }
  });
  // In-frame weight of a source position: the integral of the frame's indicator along a row.
  auto frameIntegral = [frameW](float u) { return std::clamp(u, 0.0f, frameW); };
  parallelRows(0, h, [&](int y) {
    std::vector<float> acc(n * size_t(w), 0.0f);
    std::vector<float> norm(size_t(w), 0.0f);
    for (const SpanRow& r : kernel.rows) {
      const int sy = y + r.oy;
      const float rowIn = std::clamp(frameH - float(oy + sy), 0.0f, 1.0f) * (oy + sy >= 0 ? 1.0f : 0.0f);
      if (rowIn > 0)
        for (int x = 0; x < w; ++x) {
          const float ax = float(ox + x);
          norm[size_t(x)] += rowIn * (frameIntegral(ax + float(r.ir) + r.fr) - frameIntegral(ax + float(r.il) + r.fl));
        }
      if (sy < 0 || sy >= h) continue;
      for (size_t k = 0; k < n; ++k) {
        const float* P = prefix[k].data() + size_t(sy) * pw + pad;
        float* a = acc.data() + k * size_t(w);
        for (int x = 0; x < w; ++x) {
          const float* pr = P + x + r.ir;
          const float* pl = P + x + r.il;
          a[x] += (pr[0] + r.fr * (pr[1] - pr[0])) - (pl[0] + r.fl * (pl[1] - pl[0]));
        }
      }
    }
    for (size_t k = 0; k < n; ++k) {
      float* o = planes[k].data() + size_t(y) * w;
      const float* a = acc.data() + k * size_t(w);
      for (int x = 0; x < w; ++x) o[x] = norm[size_t(x)] > 0 ? float(a[x] / norm[size_t(x)]) : 0.0f;
    }
  });
}

// For each coarse pixel of a `scale` times coarser grid over [begin, end), the fine pixels and
// their tent weights (divided by scale, so a coarse pixel holds an average).
std::vector<std::vector<std::pair<int, float>>> tentTaps(int begin, int end, int scale, int coarse) {
  std::vector<std::vector<std::pair<int, float>>> taps{size_t(coarse)};
  for (int x = begin; x < end; ++x) {
    const float u = std::clamp((float(x - begin) + 0.5f) / float(scale) - 0.5f, 0.0f, float(coarse - 1));
    const int i = int(u);
    const float t = u - float(i);
    taps[size_t(i)].push_back({x, (1.0f - t) / float(scale)});
    if (t > 0 && i + 1 < coarse) taps[size_t(i + 1)].push_back({x, t / float(scale)});
  }
  return taps;
}

// Marks the pixels within `reach` (a square) of a pixel whose weight is below 1, the open ones
// included: the boundary that a push-pull fill of the open pixels should draw from.
void holeBand(const std::vector<float>& wgt, int w, int h, int reach, std::vector<uint8_t>& band) {
  std::vector<uint8_t> rows(size_t(w) * h);
  parallelRows(0, h, [&](int y) {
    const float* wr = wgt.data() + size_t(y) * w;
    uint8_t* o = rows.data() + size_t(y) * w;
    int lastOpen = -1 - reach;  // the last open pixel at or left of x
    for (int x = 0; x < w; ++x) {
      if (wr[x] < 1.0f) lastOpen = x;
      o[x] = x - lastOpen <= reach;
    }
    int nextOpen = w + reach;  // the next open pixel at or right of x
    for (int x = w - 1; x >= 0; --x) {
      if (wr[x] < 1.0f) nextOpen = x;
      if (nextOpen - x <= reach) o[x] = 1;
    }
  });
  band.resize(size_t(w) * h);
  parallelRows(0, h, [&](int y) {
    const int y0 = std::max(0, y - reach), y1 = std::min(h - 1, y + reach);
    uint8_t* o = band.data() + size_t(y) * w;
    std::memcpy(o, rows.data() + size_t(y0) * w, size_t(w));
    for (int yy = y0 + 1; yy <= y1; ++yy) {
      const uint8_t* r = rows.data() + size_t(yy) * w;
      for (int x = 0; x < w; ++x) o[x] |= r[x];
    }
  });
}

std::vector<float> layerRadii(float maxRadius, float step) {
  std::vector<float> radii;
  for (float r = 1.0f; r < maxRadius - 1e-3f; r += std::max(1.0f, step * r)) radii.push_back(r);
  radii.push_back(maxRadius);
  return radii;
}

void layered(const std::vector<const float*>& src, const std::vector<float>& coc, const std::vector<float>& depth,
             int W, int H, const DefocusSettings& settings, const Bokeh& bokeh, const std::vector<float*>& out,
             std::vector<uint8_t>& reached) {
  const size_t C = src.size(), N = size_t(W) * H;
  const std::vector<float> radii = layerRadii(settings.maxRadius, settings.layerStep);
  const int J = int(radii.size()), L = 2 * J + 1;
  // Back to front: +radii[J-1] ... +radii[0], 0 (the focus), -radii[0] ... -radii[J-1].
  auto radiusOf = [&](int k) { return k < J ? radii[size_t(J - 1 - k)] : k == J ? 0.0f : radii[size_t(k - J - 1)]; };
  auto indexOfRadius = [&](int j, bool far) { return j < 0 ? J : far ? J - 1 - j : J + 1 + j; };
  // Signed circle radius of layer k (positive behind the focus plane), and whether two layers are
  // taken for one surface cut in two by the layering: circles within 3 px or 30% of each other.
  // Such layers add (each pixel scatters its own light, as a lens does on a continuous surface);
  // layers farther apart composite "over", the nearer hiding the farther.
  auto signedRadius = [&](int k) { return k < J ? radii[size_t(J - 1 - k)] : k == J ? 0.0f : -radii[size_t(k - J - 1)]; };
  auto sameSurface = [&](int a, int b) {
    const float sa = signedRadius(a), sb = signedRadius(b);
    return std::fabs(sa - sb) <= std::max(3.0f, 0.3f * std::max(std::fabs(sa), std::fabs(sb)));
  };

  // Each pixel goes to the layer whose circle is nearest its own in area (so a layer's mean
  // area is right). Splitting pixels between two layers would make "over" count a surface's
  // rim twice where both halves blur past it.
  std::vector<uint16_t> first(N);
  parallelRows(0, H, [&](int y) {
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      const float s = coc[p], a = std::fabs(s);
      if (a < 0.5f) {
        first[p] = uint16_t(J);
        continue;
      }
      int j = int(std::upper_bound(radii.begin(), radii.end(), a) - radii.begin()) - 1;  // radii[j] <= a
      if (j < J - 1) {
        const float lo = j < 0 ? 0.5f : radii[size_t(j)], hi = radii[size_t(j + 1)];
        if (a * a >= 0.5f * (lo * lo + hi * hi)) ++j;
      }
      first[p] = uint16_t(j < 0 ? J : indexOfRadius(std::min(j, J - 1), s > 0));
    }
  });
  // Each layer's bounding box: per row the first and last pixel of each layer, then merged.
  std::vector<int> rowFirst(size_t(H) * L, W), rowLast(size_t(H) * L, -1);
  parallelRows(0, H, [&](int y) {
    int* lo = rowFirst.data() + size_t(y) * L;
    int* hi = rowLast.data() + size_t(y) * L;
    const uint16_t* f = first.data() + size_t(y) * W;
    for (int x = 0; x < W; ++x) {
      lo[f[x]] = std::min(lo[f[x]], x);
      hi[f[x]] = x;
    }
  });
  std::vector<Box> bbox(size_t(L), Box{W, H, 0, 0});
  for (int y = 0; y < H; ++y)
    for (int k = 0; k < L; ++k) {
      const size_t i = size_t(y) * L + k;
      if (rowLast[i] < 0) continue;
      Box& b = bbox[size_t(k)];
      b.x0 = std::min(b.x0, rowFirst[i]);
      b.x1 = std::max(b.x1, rowLast[i] + 1);
      b.y0 = std::min(b.y0, y);
      b.y1 = std::max(b.y1, y + 1);
    }
  // How far nearer layers reach: what they reveal of a layer behind them must be filled.
  std::vector<float> nearerReach(size_t(L) + 1, 0.0f);
  for (int k = L - 1; k >= 0; --k)
    nearerReach[size_t(k)] = std::max(nearerReach[size_t(k) + 1], bbox[size_t(k)].empty() ? 0.0f : radiusOf(k));

  // Per pixel, the surface being gathered (premultiplied colour, coverage, its nearest layer) and
  // everything behind it composited. A layer of another surface first puts the gathered one
  // "over" what lies behind.
  // Full-image planes come mapped (core/plane.h): faulting them in page by page cost more than
  // the compositing. surfaceLayer holds the layer index + 1, 0 for none.
  const std::vector<float*>& acc = out;  // zero on entry; normalised in place at the end
  const auto planes = newPlanes(C + 4, N);
  std::vector<float*> surface(C);
  for (size_t c = 0; c < C; ++c) surface[c] = planes[c]->data();
  float *accA = planes[C]->data(), *surfaceA = planes[C + 1]->data(), *nearA = planes[C + 2]->data(),
        *surfaceLayer = planes[C + 3]->data();
  auto flush = [&](size_t p) {
    const float a = surfaceA[p];
    if (a <= 0.0f) return;
    // Added coverage past 1 (circles of one surface overlapping) is the same light counted
    // twice over, not more opaque.
    const float norm = a > 1.0f ? 1.0f / a : 1.0f, keep = 1.0f - a * norm;
    for (size_t c = 0; c < C; ++c) {
      acc[c][p] = surface[c][p] * norm + keep * acc[c][p];
      surface[c][p] = 0.0f;
    }
    accA[p] = a * norm + keep * accA[p];
    surfaceA[p] = 0.0f;
  };
  Planes g;
  std::vector<Planes> pyramid;
  std::vector<uint8_t> feeds;
  std::vector<std::vector<float>> prefix;
  for (int k = 0; k < L; ++k) {
    if (bbox[size_t(k)].empty()) continue;
    const float r = radiusOf(k);
    int scale = 1;
    while (r / float(scale) > 8.0f) scale *= 2;
    const int pad = int(std::ceil(std::max(r, nearerReach[size_t(k) + 1]))) + 2;
    Box b = bbox[size_t(k)];
    b.x0 = std::max(0, b.x0 - pad) / scale * scale;
    b.y0 = std::max(0, b.y0 - pad) / scale * scale;
    b.x1 = std::min(W, b.x1 + pad);
    b.y1 = std::min(H, b.y1 + pad);
    const int lw = (b.x1 - b.x0 + scale - 1) / scale, lh = (b.y1 - b.y0 + scale - 1) / scale;
    // The layer at its working resolution: premultiplied colour, coverage, and as weight what is
    // known there (this layer and the transparent layers behind it).
    g.resize(lw, lh, C + 1);
    // Down to the working resolution with tent weights (a pixel goes to the four nearest coarse
    // pixels), which keeps every pixel's energy and its centroid: a box would move a point.
    const std::vector<std::vector<std::pair<int, float>>> tapsX = tentTaps(b.x0, b.x1, scale, lw);
    const std::vector<std::vector<std::pair<int, float>>> tapsY = tentTaps(b.y0, b.y1, scale, lh);
    if (scale == 1) {
      parallelRows(0, lh, [&](int ly) {
        const size_t row = size_t(b.y0 + ly) * W + b.x0;
        for (int lx = 0; lx < lw; ++lx) {
          const size_t p = row + lx, o = size_t(ly) * lw + lx;
          const int f = first[p];
          const bool mine = f == k;
          for (size_t c = 0; c < C; ++c) g.v[c][o] = mine ? src[c][p] : 0.0f;
          g.v[C][o] = mine ? 1.0f : 0.0f;
          g.wgt[o] = f <= k || sameSurface(k, f) ? 1.0f : 0.0f;
        }
      });
    } else
      parallelRows(0, lh, [&](int ly) {
        for (int lx = 0; lx < lw; ++lx) {
          double m = 0, known = 0;
          double v[16] = {0};
          for (const auto& [y, wy] : tapsY[size_t(ly)])
            for (const auto& [x, wx] : tapsX[size_t(lx)]) {
              const size_t p = size_t(y) * W + x;
              const int f = first[p];
              // Known here: this layer, and as transparent the farther ones and the nearer ones of
              // its own surface. Nearer surfaces hide it, and it is filled behind them.
              const float mk = f == k ? 1.0f : 0.0f;
              const float far = f < k || (f > k && sameSurface(k, f)) ? 1.0f : 0.0f;
              const double w = double(wx) * wy;
              m += w * mk;
              known += w * (mk + far);
              if (mk > 0)
                for (size_t c = 0; c < C; ++c) v[c] += w * mk * src[c][p];
            }
          const size_t o = size_t(ly) * lw + lx;
          for (size_t c = 0; c < C; ++c) g.v[c][o] = float(v[c]);
          g.v[C][o] = float(m);
          g.wgt[o] = float(known);
        }
      });
    // The fill behind a nearer surface interpolates only from the pixels that touch it, the best
    // guess of what continues behind it. Fed from everything known, the coarse levels would
    // mix in what lies far across the frame (on the bench scene: frame RMSE 0.0075 against
    // 0.0070 fed from a 1-pixel ring; wider rings score between).
    holeBand(g.wgt, lw, lh, 1, feeds);
    pushPull(g, pyramid, feeds);
    if (r > 0) {
      const Kernel kernel = makeKernel(bokeh, r / float(scale));
      blurPlanes(kernel, g.v, lw, lh, b.x0 / scale, b.y0 / scale, float(W) / float(scale), float(H) / float(scale),
                 prefix);
    }
    const bool nearer = k > J;
    parallelRows(b.y0, b.y1, [&](int y) {
      int y0, y1;
      float ty;
      bilinearSetup(y - b.y0, scale, lh, y0, y1, ty);
      for (int x = b.x0; x < b.x1; ++x) {
        int x0, x1;
        float tx;
        bilinearSetup(x - b.x0, scale, lw, x0, x1, tx);
        auto sample = [&](const std::vector<float>& pl) {
          if (scale == 1) return pl[size_t(y - b.y0) * lw + (x - b.x0)];
          const float a = pl[size_t(y0) * lw + x0] * (1 - tx) + pl[size_t(y0) * lw + x1] * tx;
          const float c = pl[size_t(y1) * lw + x0] * (1 - tx) + pl[size_t(y1) * lw + x1] * tx;
          return a * (1 - ty) + c * ty;
        };
        const float alpha = std::clamp(sample(g.v[C]), 0.0f, 1.0f);
        const size_t p = size_t(y) * W + x;
        if (alpha <= 0.0f) continue;
        if (surfaceLayer[p] > 0 && !sameSurface(int(surfaceLayer[p]) - 1, k)) flush(p);
        for (size_t c = 0; c < C; ++c) surface[c][p] += sample(g.v[c]);
        surfaceA[p] += alpha;
        surfaceLayer[p] = float(k + 1);
        if (nearer) nearA[p] = alpha + (1.0f - alpha) * nearA[p];
      }
    });
  }
  parallelRows(0, H, [&](int y) {
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      flush(p);
      reached[p] = nearA[p] > 0.0f ? 1 : 0;
      const float a = accA[p];
      for (size_t c = 0; c < C; ++c) out[c][p] = a > 1e-6f ? out[c][p] / a : src[c][p];
    }
  });
}

}  // namespace

Image defocus(const Image& image, const std::vector<float>& depth, const DefocusLens& lens,
              const DefocusSettings& settings) {
  const int W = image.width(), H = image.height();
  const size_t N = image.pixelCount();
  if (depth.size() != N)
    throw Error("defocus: the depth has " + std::to_string(depth.size()) + " values for " + std::to_string(N) +
                " pixels");
  if (image.channels().size() > 15) throw Error("defocus: at most 15 channels at a time");
  std::vector<const float*> src;
  for (const auto& c : image.channels()) src.push_back(c.data->data());
  const size_t C = src.size();
  // A depth pass averages the depths its samples hit, so a pixel on a silhouette holds a depth
  // between the two surfaces, where neither is, and would be blurred as neither. Such pixels
  // (between the nearest and farthest of their 3x3 neighbourhood by more than 5% of each) take
  // the extreme nearer to their own value, the surface that covers most of them.
  const int threads = settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  std::vector<float> snapped(depth), coc(N);
  const auto outPlanes = newPlanes(C, N);
  std::vector<float*> out(C);
  for (size_t c = 0; c < C; ++c) out[c] = outPlanes[c]->data();
  std::vector<uint8_t> reached(N, 0);
  const Bokeh bokeh(settings.blades, settings.rotationDeg);
  arena.execute([&] {
    parallelRows(0, H, [&](int y) {
      for (int x = 0; x < W; ++x) {
        const size_t p = size_t(y) * W + x;
        if (settings.snapEdges) {
          const float d = depth[p];
          float lo = d, hi = d;
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int qx = std::clamp(x + dx, 0, W - 1), qy = std::clamp(y + dy, 0, H - 1);
              const float e = depth[size_t(qy) * W + qx];
              lo = std::min(lo, e);
              hi = std::max(hi, e);
            }
          if (d > lo * 1.05f && d < hi * 0.95f) snapped[p] = d - lo < hi - d ? lo : hi;
        }
        const float d = snapped[p];
        // Depth 0 or below (no surface in a pass without a far value) is taken as infinitely far.
        const float s = d > 0 ? lens.signedCoc(d) : lens.apertureRadius / lens.focusDistance * lens.pixelsPerTan;
        coc[p] = std::isfinite(s) ? std::clamp(s, -settings.maxRadius, settings.maxRadius) : 0.0f;
      }
    });
    if (settings.method == DefocusMethod::Gather)
      gather(src, coc, W, H, settings.maxRadius, bokeh, out, reached);
    else
      layered(src, coc, snapped, W, H, settings, bokeh, out, reached);
  });
  // The focus plane is left as it was, unless a nearer blurred pixel reaches over it.
  for (size_t p = 0; p < N; ++p)
    if (std::fabs(coc[p]) < 0.5f && !reached[p])
      for (size_t c = 0; c < C; ++c) out[c][p] = src[c][p];
  Image result(W, H);
  for (size_t c = 0; c < C; ++c) result.addChannel(image.channels()[c].name, outPlanes[c]);
  result.camera = image.camera;
  return result;
}

// ---------------------------------------------------------------------------------------------
// The node

namespace {

constexpr double kFromCamera = -1;

class ZDefocus : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    where_ = ctx.where();
    settings_.method = ctx.string("method") == "gather" ? DefocusMethod::Gather : DefocusMethod::Layered;
    settings_.maxRadius = float(ctx.number("max_radius"));
    settings_.blades = ctx.integer("blades");
    settings_.rotationDeg = float(ctx.number("rotation"));
    settings_.layerStep = float(ctx.number("layer_step"));
    if (settings_.blades == 1 || settings_.blades == 2)
      ctx.fail("blades", "expected 0 (a disc) or 3 or more blades, got " + std::to_string(settings_.blades));
    aperture_ = optional(ctx, "aperture");
    fstop_ = optional(ctx, "fstop");
    focalMm_ = optional(ctx, "focal_length_mm");
    focus_ = optional(ctx, "focus_distance");
    near_ = optional(ctx, "near");
    far_ = optional(ctx, "far");
    if (aperture_ && fstop_) ctx.fail("fstop", "give either 'aperture' (the lens radius) or 'fstop', not both");
    if (aperture_ && !(*aperture_ >= 0))
      ctx.fail("aperture", "expected a lens radius >= 0 in scene units, got " + num(*aperture_));
    if (fstop_ && !(*fstop_ > 0)) ctx.fail("fstop", "expected a positive f-number N (f/N), got " + num(*fstop_));
    if (focalMm_ && !(*focalMm_ > 0))
      ctx.fail("focal_length_mm", "expected a positive focal length in mm, got " + num(*focalMm_));
    if (focus_ && !(*focus_ > 0))
      ctx.fail("focus_distance", "expected a positive distance along the viewing axis, got " + num(*focus_));
    if (near_ && far_ && !(*far_ > *near_))
      ctx.fail("far", "expected far > near (" + num(*near_) + "), got " + num(*far_));
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    sameSize(ctx, in);
    if (in[0].channels.empty()) ctx.failInput(0, "has no channels");
    if (in[0].channels.size() > 15)
      ctx.failInput(0, "has " + std::to_string(in[0].channels.size()) + " channels; give one layer (at most 15)");
    const auto& d = in[1].channels;
    auto has = [&](const char* c) { return std::find(d.begin(), d.end(), c) != d.end(); };
    if (has("Z"))
      depthChannel_ = "Z", zdepth_ = false;
    else if (has("depth.Z"))
      depthChannel_ = "depth.Z", zdepth_ = false;
    else if (has("Y") && d.size() == 1)
      depthChannel_ = "Y", zdepth_ = true;
    else if (has("zdepth.Y"))
      depthChannel_ = "zdepth.Y", zdepth_ = true;
    else
      ctx.failInput(1, "has channels " + describeChannels(d) +
                           ": expected a depth layer (depth.Z, distance along the viewing axis) or a zdepth layer "
                           "(zdepth.Y, with near and far)");
    return {in[0].width, in[0].height, in[0].channels};
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>&) const override {
    return {demanded, {depthChannel_}};
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& image = in[0];
    const std::optional<Camera> cam = image.camera ? image.camera : in[1].camera;
    const std::vector<float>& raw = *in[1].channel(depthChannel_).data;
    std::vector<float> depth;
    if (zdepth_) {
      if ((!near_ || !far_) && !cam)
        fail(near_ ? "far" : "near", "the zdepth input has no camera in its header: give near and far");
      const float n = float(near_ ? *near_ : cam->near), f = float(far_ ? *far_ : cam->far);
      if (!(f > n)) fail("far", "expected far > near, got near " + num(n) + " and far " + num(f));
      depth = depthFromZdepth(raw, n, f);
    } else {
      depth = raw;
    }
    DefocusLens lens;
    if (cam) lens = DefocusLens::fromCamera(*cam, image.height());
    if (focalMm_) {
      // The field of view this focal length has on the 24 mm film back the renderer assumes.
      lens.pixelsPerTan = float(image.height()) * float(*focalMm_) / Camera::kFilmHeightMm;
    } else if (!cam) {
      fail("focal_length_mm", "the image has no camera in its header: give focal_length_mm (and a lens)");
    }
    if (aperture_) {
      lens.apertureRadius = float(*aperture_);
    } else if (fstop_) {
      const float fMm = focalMm_ ? float(*focalMm_) : cam->focalLengthMm();
      lens.apertureRadius = fMm * 1e-3f / (2.0f * float(*fstop_));
    } else if (!cam) {
      fail("aperture", "the image has no camera in its header: give aperture or fstop");
    }
    if (focus_) {
      lens.focusDistance = float(*focus_);
    } else if (!cam) {
      fail("focus_distance", "the image has no camera in its header: give focus_distance");
    }
    if (!(lens.focusDistance > 0))
      fail("focus_distance", "the camera's focus distance is " + num(lens.focusDistance) + ": give focus_distance");
    if (!(lens.apertureRadius > 0))
      ctx.warn("the lens has no aperture (a pinhole): nothing to defocus; give aperture or fstop");
    Image picked(image.width(), image.height());
    for (const auto& c : image.channels())
      if (demanded.count(c.name)) picked.addChannel(c.name, c.data);
    picked.camera = image.camera;
    DefocusSettings s = settings_;
    s.threads = ctx.threads;
    // --stats prints counters as integers: in thousandths of a scene unit they still say something.
    ctx.counters["aperture_radius_milli"] = std::round(1000.0 * lens.apertureRadius);
    ctx.counters["focus_distance_milli"] = std::round(1000.0 * lens.focusDistance);
    return defocus(picked, depth, lens, s);
  }

 private:
  // -1, the default, means "take it from the camera": the graph format has no absent number.
  static std::optional<double> optional(graph::NodeContext& ctx, const std::string& p) {
    const double v = ctx.number(p);
    if (v == kFromCamera) return std::nullopt;
    return v;
  }
  static std::string num(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", v);
    return b;
  }
  [[noreturn]] void fail(const std::string& param, const std::string& message) const {
    throw Error(where_ + ": parameter '" + param + "': " + message);
  }

  std::string where_;
  DefocusSettings settings_;
  std::optional<double> aperture_, fstop_, focalMm_, focus_, near_, far_;
  std::string depthChannel_;
  bool zdepth_ = false;
};

}  // namespace

graph::OpSpec zdefocusOp() {
  const double none = kFromCamera;
  return {"zdefocus",
          "depth of field from a sharp image and its depth: gather or depth-sorted layers (docs/dof.md)",
          {{"image", graph::InputArity::One, "the sharp image: any layer (R G B A, a pass); every channel is blurred"},
           {"depth", graph::InputArity::One,
            "depth.Z (distance along the viewing axis) or zdepth.Y (1 - (depth - near)/(far - near)); same size"}},
          {{"method",
            graph::ParamType::Choice,
            "layered",
            "layered: depth-sorted layers composited back to front; gather: faster, leaks at edges",
            {"layered", "gather"}},
           {"aperture", graph::ParamType::Number, none,
            "lens radius in scene units; -1 (default): from fstop or the image's camera"},
           {"fstop", graph::ParamType::Number, none,
            "f-number N: radius = focal length / (2N); -1 (default): the camera's aperture"},
           {"focal_length_mm", graph::ParamType::Number, none,
            "focal length on a 24 mm film back (sets the pixel scale); -1: from the camera's field of view"},
           {"focus_distance", graph::ParamType::Number, none,
            "distance of the sharp plane along the viewing axis; -1: the camera's"},
           {"near", graph::ParamType::Number, none, "zdepth only: the near value; -1: the camera's"},
           {"far", graph::ParamType::Number, none, "zdepth only: the far value; -1: the camera's"},
           {"max_radius", graph::ParamType::Number, 32.0, "largest circle of confusion, pixels", {}, 1.0, 256.0},
           {"blades", graph::ParamType::Integer, 0, "bokeh: 0 a disc, >= 3 a regular polygon", {}, 0, 16},
           {"rotation", graph::ParamType::Number, 0.0, "polygon rotation, degrees counter-clockwise"},
           {"layer_step",
            graph::ParamType::Number,
            0.125,
            "layered: relative radius step between layers (at least 1 px)",
            {},
            0.01,
            4.0}},
          [] { return std::make_unique<ZDefocus>(); }};
}

}  // namespace prism::nodes
