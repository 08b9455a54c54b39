// layered: the image is cut into layers by circle-of-confusion radius (1 px apart up to 8 px,
// then `layer_step` apart), each pixel going to the nearest. Layers whose circles are close
// (within 3 px or 30%) and whose seam in the image is mostly depth-continuous count as one
// surface that the layering cut in two: their blurs add, as every pixel of a continuous surface
// scatters its own light. A layer of another surface is
// composited "over" what lies behind it. Back to front, each layer is filled behind the nearer
// surfaces (push-pull interpolation of its premultiplied colour and coverage from the pixels
// next to them, the farther layers counting as known transparent), then blurred as a whole with
// its radius (at a coarser resolution above 8 px). The fill is what a blurred foreground
// reveals; without it a layer's edge would composite over nothing and darken. Filling behind a
// layer of the same surface instead would count that surface twice where its blur spreads out.
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

#include "core/plane.h"
#include "nodes/dof/blur.h"
#include "nodes/dof/depth_steps.h"
#include "nodes/dof/methods.h"
#include "nodes/dof/planes.h"
#include "nodes/dof/push_pull.h"

namespace prism::nodes::dof {

namespace {

// The layers by index k, back to front: +radii[J-1] ... +radii[0], 0 (the focus),
// -radii[0] ... -radii[J-1] (signed: positive behind the focus plane).
class LayerStack {
 public:
  LayerStack(float maxRadius, float step) {
    for (float r = 1.0f; r < maxRadius - 1e-3f; r += std::max(1.0f, step * r)) radii_.push_back(r);
    radii_.push_back(maxRadius);
    J_ = int(radii_.size());
  }
  int count() const { return 2 * J_ + 1; }
  bool inFront(int k) const { return k > J_; }
  float radius(int k) const {
    return k < J_ ? radii_[size_t(J_ - 1 - k)] : k == J_ ? 0.0f : radii_[size_t(k - J_ - 1)];
  }
  float signedRadius(int k) const {
    return k < J_ ? radii_[size_t(J_ - 1 - k)] : k == J_ ? 0.0f : -radii_[size_t(k - J_ - 1)];
  }
  // Whether two layers are taken for one surface cut in two by the layering: circles within 3 px
  // or 30% of each other, unless where they meet in the image the depth mostly steps
  // (markDepthSteps). Such layers add (each pixel scatters its own light, as a lens does on a
  // continuous surface); layers farther apart composite "over", the nearer hiding the farther.
  bool sameSurface(int a, int b) const {
    const float sa = signedRadius(a), sb = signedRadius(b);
    if (!split_.empty() && split_[size_t(a) * size_t(count()) + size_t(b)]) return false;
    return std::fabs(sa - sb) <= std::max(3.0f, 0.3f * std::max(std::fabs(sa), std::fabs(sb)));
  }
  // Circles alone cannot tell a surface cut in two by the layering from two surfaces at different
  // depths whose circles happen to be close: the sky (circle the limit 1/F) behind a far ground,
  // a ball's in-focus rim over the floor a few metres behind it. So every pair of layers that
  // meet in the image (4-neighbours, one pixel in each) is looked at across the seam: a pair is
  // continuous if its depths differ by at most 5% of the farther, or if its step in inverse depth
  // is at most twice the smaller of the steps just before and after it along the same line (a
  // plane's inverse depth is linear on screen, so its steps change slowly however grazing it is;
  // a silhouette's step stands out from both sides). Layers whose seam is mostly steps are two
  // surfaces whatever their circles.
  // Only pixels inside `frame` vote, less its outermost ones (their snapped depth depends on
  // whether an overscan border lies beyond), so that a border changes nothing.
  void markDepthSteps(const std::vector<uint16_t>& layer, const std::vector<float>& depth, const prism::Box& frame,
                      int W) {
    const size_t L = size_t(count());
    std::vector<float> u(depth.size());
    parallelRows(0, int(u.size() / size_t(W)), [&](int y) {
      for (size_t p = size_t(y) * W, e = p + size_t(W); p < e; ++p) u[p] = inverseDepth(depth[p]);
    });
    // Per ordered pair of layers: steps minus continuous pairs, summed per thread then together.
    tbb::enumerable_thread_specific<std::vector<int64_t>> votes([L] { return std::vector<int64_t>(L * L, 0); });
    const int x0 = frame.x0 + 1, y0 = frame.y0 + 1, x1 = frame.x1 - 1, y1 = frame.y1 - 1;
    parallelRows(y0, y1, [&](int y) {
      std::vector<int64_t>& steps = votes.local();
      auto look = [&](size_t p, size_t q, const float* before, const float* after) {
        const int a = layer[p], b = layer[q];
        if (a == b) return;
        const int64_t vote = isDepthStep(u[p], u[q], before, after) ? 1 : -1;
        steps[size_t(a) * L + size_t(b)] += vote;
        steps[size_t(b) * L + size_t(a)] += vote;
      };
      for (int x = x0; x < x1; ++x) {
        const size_t p = size_t(y) * W + x;
        if (x + 1 < x1) look(p, p + 1, x > x0 ? &u[p - 1] : nullptr, x + 2 < x1 ? &u[p + 2] : nullptr);
        if (y + 1 < y1) look(p, p + W, y > y0 ? &u[p - W] : nullptr, y + 2 < y1 ? &u[p + 2 * size_t(W)] : nullptr);
      }
    });
    std::vector<int64_t> steps(L * L, 0);
    for (const std::vector<int64_t>& v : votes)
      for (size_t i = 0; i < L * L; ++i) steps[i] += v[i];
    split_.assign(L * L, 0);
    for (size_t i = 0; i < L * L; ++i) split_[i] = steps[i] > 0 ? 1 : 0;
    splitSince_.assign(L * L, 0);
    for (size_t k = 0; k < L; ++k)
      for (size_t f = k; f-- > 0;) splitSince_[f * L + k] = splitSince_[(f + 1) * L + k] | split_[f * L + k];
  }
  // Whether layer k joins, at one pixel, the surface gathered there from layers first..last
  // (back to front): one surface with the last, and split by a depth step from none of them.
  // Checked against the last alone, a chain of layers each continuous with the next somewhere in
  // the image (a floor's strips, then the strips of a box standing on it) would add a far floor
  // and a nearer box's face into one surface where both blurs reach.
  bool continues(int first, int last, int k) const {
    return sameSurface(last, k) && (splitSince_.empty() || !splitSince_[size_t(first) * size_t(count()) + size_t(k)]);
  }
  // The layer of a pixel with signed circle `s`: the one whose circle is nearest its own in area
  // (so a layer's mean area is right). Splitting pixels between two layers would make "over"
  // count a surface's rim twice where both halves blur past it.
  int layerOf(float s) const {
    const float a = std::fabs(s);
    if (a < 0.5f) return J_;
    int j = int(std::upper_bound(radii_.begin(), radii_.end(), a) - radii_.begin()) - 1;  // radii[j] <= a
    if (j < J_ - 1) {
      const float lo = j < 0 ? 0.5f : radii_[size_t(j)], hi = radii_[size_t(j + 1)];
      if (a * a >= 0.5f * (lo * lo + hi * hi)) ++j;
    }
    return j < 0 ? J_ : indexOfRadius(std::min(j, J_ - 1), s > 0);
  }

 private:
  int indexOfRadius(int j, bool far) const { return j < 0 ? J_ : far ? J_ - 1 - j : J_ + 1 + j; }
  std::vector<float> radii_;
  int J_ = 0;
  std::vector<uint8_t> split_;       // count() x count(): 1 where two layers meet mostly across depth steps
  std::vector<uint8_t> splitSince_;  // [first][k]: split_[j][k] for some j in first..k-1
};

struct Box {
  int x0, y0, x1, y1;  // [x0, x1) x [y0, y1)
  bool empty() const { return x1 <= x0 || y1 <= y0; }
};

std::vector<uint16_t> assignLayers(const std::vector<float>& coc, int W, int H, const LayerStack& stack) {
  std::vector<uint16_t> layer(size_t(W) * H);
  parallelRows(0, H, [&](int y) {
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      layer[p] = uint16_t(stack.layerOf(coc[p]));
    }
  });
  return layer;
}

// Each layer's bounding box: per row the first and last pixel of each layer, then merged.
std::vector<Box> layerBoxes(const std::vector<uint16_t>& layer, int W, int H, int L) {
  std::vector<int> rowFirst(size_t(H) * L, W), rowLast(size_t(H) * L, -1);
  parallelRows(0, H, [&](int y) {
    int* lo = rowFirst.data() + size_t(y) * L;
    int* hi = rowLast.data() + size_t(y) * L;
    const uint16_t* f = layer.data() + size_t(y) * W;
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
  return bbox;
}

// Per layer k, how far the layers from k on (k and nearer) blur: what they reveal of a layer
// behind them must be filled. One entry more than layers, 0.
std::vector<float> nearerReach(const std::vector<Box>& bbox, const LayerStack& stack) {
  const int L = stack.count();
  std::vector<float> reach(size_t(L) + 1, 0.0f);
  for (int k = L - 1; k >= 0; --k)
    reach[size_t(k)] = std::max(reach[size_t(k) + 1], bbox[size_t(k)].empty() ? 0.0f : stack.radius(k));
  return reach;
}

// Where a layer is worked on: its box grown by how far it and the nearer layers blur, on a grid
// `scale` times coarser than the image, so that no kernel is wider than 17 rows.
struct LayerWindow {
  Box box;    // in image pixels, its origin on the coarse grid
  int scale;  // 1, 2, 4, ...
  int w, h;   // in coarse pixels
};

LayerWindow layerWindow(const Box& bbox, float r, float reachOfNearer, int W, int H) {
  int scale = 1;
  while (r / float(scale) > 8.0f) scale *= 2;
  const int pad = int(std::ceil(std::max(r, reachOfNearer))) + 2;
  Box b = bbox;
  b.x0 = std::max(0, b.x0 - pad) / scale * scale;
  b.y0 = std::max(0, b.y0 - pad) / scale * scale;
  b.x1 = std::min(W, b.x1 + pad);
  b.y1 = std::min(H, b.y1 + pad);
  return {b, scale, (b.x1 - b.x0 + scale - 1) / scale, (b.y1 - b.y0 + scale - 1) / scale};
}

// The image's pixels as layer k sees them: planes 0..C-1 its premultiplied colour, plane C its
// coverage, and as weight what is known there (this layer, and as transparent the farther
// layers and the nearer ones of its own surface). Nearer surfaces hide it: their pixels are
// unknown, to be filled.
struct LayerSource {
  const std::vector<const float*>& src;
  const std::vector<uint16_t>& layer;
  int W;
  const LayerStack& stack;
  int frameX0, frameY0;  // the frame's origin in the image's pixels
};

void sampleLayerAtFullResolution(const LayerSource& in, int k, const LayerWindow& win, Planes& g) {
  const size_t C = in.src.size();
  parallelRows(0, win.h, [&](int ly) {
    const size_t row = size_t(win.box.y0 + ly) * in.W + win.box.x0;
    for (int lx = 0; lx < win.w; ++lx) {
      const size_t p = row + lx, o = size_t(ly) * win.w + lx;
      const int f = in.layer[p];
      const bool mine = f == k;
      for (size_t c = 0; c < C; ++c) g.v[c][o] = mine ? in.src[c][p] : 0.0f;
      g.v[C][o] = mine ? 1.0f : 0.0f;
      g.wgt[o] = f <= k || in.stack.sameSurface(k, f) ? 1.0f : 0.0f;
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

// Down to the working resolution with tent weights (a pixel goes to the four nearest coarse
// pixels), which keeps every pixel's energy and its centroid: a box would move a point.
void sampleLayerDownsampled(const LayerSource& in, int k, const LayerWindow& win, Planes& g) {
  const size_t C = in.src.size();
  const Box& b = win.box;
  const std::vector<std::vector<std::pair<int, float>>> tapsX = tentTaps(b.x0, b.x1, win.scale, win.w);
  const std::vector<std::vector<std::pair<int, float>>> tapsY = tentTaps(b.y0, b.y1, win.scale, win.h);
  parallelRows(0, win.h, [&](int ly) {
    for (int lx = 0; lx < win.w; ++lx) {
      double m = 0, known = 0;
      double v[kMaxDefocusChannels] = {0};
      for (const auto& [y, wy] : tapsY[size_t(ly)])
        for (const auto& [x, wx] : tapsX[size_t(lx)]) {
          const size_t p = size_t(y) * in.W + x;
          const int f = in.layer[p];
          const float mk = f == k ? 1.0f : 0.0f;
          const float far = f < k || (f > k && in.stack.sameSurface(k, f)) ? 1.0f : 0.0f;
          const double w = double(wx) * wy;
          m += w * mk;
          known += w * (mk + far);
          if (mk > 0)
            for (size_t c = 0; c < C; ++c) v[c] += w * mk * in.src[c][p];
        }
      const size_t o = size_t(ly) * win.w + lx;
      for (size_t c = 0; c < C; ++c) g.v[c][o] = float(v[c]);
      g.v[C][o] = float(m);
      g.wgt[o] = float(known);
    }
  });
}

// Buffers one layer's work leaves for the next (fresh pages cost as much as the work).
struct LayerScratch {
  Planes layer;
  std::vector<Planes> pyramid;
  std::vector<uint8_t> feeds;
  std::vector<std::vector<float>> prefix;
};

// Fills layer k behind the nearer surfaces and blurs it with its radius, in `scratch.layer`.
void fillAndBlurLayer(const LayerSource& in, int k, const LayerWindow& win, const Bokeh& bokeh, int H,
                      LayerScratch& scratch) {
  Planes& g = scratch.layer;
  g.resize(win.w, win.h, in.src.size() + 1);
  if (win.scale == 1)
    sampleLayerAtFullResolution(in, k, win, g);
  else
    sampleLayerDownsampled(in, k, win, g);
  // The fill behind a nearer surface interpolates only from the pixels that touch it, the best
  // guess of what continues behind it. Fed from everything known, the coarse levels would
  // mix in what lies far across the frame (on the bench scene: frame RMSE 0.0075 against
  // 0.0070 fed from a 1-pixel ring; wider rings score between).
  // The fill's pyramid pairs pixels on a grid anchored at the frame (shifted to stay positive),
  // so that its averages, and so the fill, do not change with where the window starts: an
  // overscan border moves the window's origin, not the frame's.
  constexpr int kAnchor = 1 << 14;
  g.ox = (win.box.x0 - in.frameX0 + kAnchor * win.scale) / win.scale;
  g.oy = (win.box.y0 - in.frameY0 + kAnchor * win.scale) / win.scale;
  holeBand(g.wgt, win.w, win.h, 1, scratch.feeds);
  pushPull(g, scratch.pyramid, scratch.feeds);
  const float r = in.stack.radius(k);
  if (r > 0) {
    const float s = float(win.scale);
    const Kernel kernel = makeKernel(bokeh, r / s);
    blurPlanes(kernel, g.v, win.w, win.h, win.box.x0 / win.scale, win.box.y0 / win.scale, float(in.W) / s, float(H) / s,
               scratch.prefix);
  }
}

// Per pixel, the surface being gathered (premultiplied colour, coverage, its nearest layer) and
// everything behind it composited. A layer of another surface first puts the gathered one
// "over" what lies behind.
class Compositor {
 public:
  // `out` (zero on entry) accumulates what lies behind and is normalised in place by finish().
  // Full-image planes come mapped (core/plane.h): faulting them in page by page cost more than
  // the compositing.
  Compositor(const std::vector<float*>& out, size_t N, const std::vector<uint16_t>& layer,
             const std::vector<float>& coc)
      : acc_(out), layer_(layer), coc_(coc), planes_(newPlanes(out.size() + 4, N)), first_(N, 0) {
    const size_t C = out.size();
    for (size_t c = 0; c < C; ++c) surface_.push_back(planes_[c]->data());
    accA_ = planes_[C]->data();
    surfaceA_ = planes_[C + 1]->data();
    nearA_ = planes_[C + 2]->data();
    surfaceLayer_ = planes_[C + 3]->data();
  }

  // Adds layer k, as fillAndBlurLayer left it in `g` over `win`, to every pixel it covers.
  void add(const Planes& g, const LayerWindow& win, int k, const LayerStack& stack, int W) {
    const size_t C = acc_.size();
    const Box& b = win.box;
    const int scale = win.scale, lw = win.w, lh = win.h;
    const bool nearer = stack.inFront(k);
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
        if (surfaceLayer_[p] > 0 && !stack.continues(first_[p], int(surfaceLayer_[p]) - 1, k)) flush(p);
        if (surfaceA_[p] <= 0.0f) first_[p] = uint16_t(k);
        for (size_t c = 0; c < C; ++c) surface_[c][p] += sample(g.v[c]);
        surfaceA_[p] += alpha;
        surfaceLayer_[p] = float(k + 1);
        if (nearer) nearA_[p] = alpha + (1.0f - alpha) * nearA_[p];
      }
    });
  }

  // The last surface over the rest, divided by the accumulated coverage (`src` where there is
  // none); `reached` where a layer in front of the focus covers a pixel.
  void finish(const std::vector<const float*>& src, int W, int H, std::vector<uint8_t>& reached) {
    const size_t C = acc_.size();
    parallelRows(0, H, [&](int y) {
      for (int x = 0; x < W; ++x) {
        const size_t p = size_t(y) * W + x;
        flush(p);
        reached[p] = nearA_[p] > 0.0f ? 1 : 0;
        const float a = accA_[p];
        for (size_t c = 0; c < C; ++c) acc_[c][p] = a > 1e-6f ? acc_[c][p] / a : src[c][p];
      }
    });
  }

 private:
  // The gathered surface "over" what lies behind it.
  void flush(size_t p) {
    float a = surfaceA_[p];
    if (a <= 0.0f) return;
    // The gathered surface holds p's own layer if that lies between its first and last: the own
    // layer's blur always reaches its own pixel, so it was added if it came in that span.
    const int own = layer_[p];
    if (first_[p] <= own && own <= int(surfaceLayer_[p]) - 1) {
      // p's own surface: the pinhole sees it at p, so it covers p at least as much as it would
      // if its silhouette ran straight along p's border. Its layers, blurred with different
      // radii, can leave less: an in-focus rim in the 1 px layer beside the unblurred focus
      // layer spreads half of itself outward and gets nothing back, and the background showed
      // through a rim that a lens keeps sharp.
      const float least = std::fabs(coc_[p]) < 1.5f ? ownCoverage(std::fabs(coc_[p])) : 0.0f;
      if (a < least) {
        for (size_t c = 0; c < acc_.size(); ++c) surface_[c][p] *= least / a;
        a = least;
      }
    }
    // Added coverage past 1 (circles of one surface overlapping) is the same light counted
    // twice over, not more opaque.
    const float norm = a > 1.0f ? 1.0f / a : 1.0f, keep = 1.0f - a * norm;
    for (size_t c = 0; c < acc_.size(); ++c) {
      acc_[c][p] = surface_[c][p] * norm + keep * acc_[c][p];
      surface_[c][p] = 0.0f;
    }
    accA_[p] = a * norm + keep * accA_[p];
    surfaceA_[p] = 0.0f;
  }

  // The part of a disc of radius r centred on a pixel that lies on the pixel's side of a straight
  // line along its border (0.5 px from the centre).
  static float ownCoverage(float r) {
    if (r <= 0.5f) return 1.0f;
    const float t = 0.5f / r;
    return 1.0f - (std::acos(t) - t * std::sqrt(1.0f - t * t)) / float(M_PI);
  }

  const std::vector<float*>& acc_;
  const std::vector<uint16_t>& layer_;
  const std::vector<float>& coc_;
  std::vector<std::shared_ptr<std::vector<float>>> planes_;
  std::vector<float*> surface_;
  // surfaceLayer_ holds the layer index + 1, 0 for none.
  float *accA_, *surfaceA_, *nearA_, *surfaceLayer_;
  std::vector<uint16_t> first_;  // the farthest layer of the gathered surface
};

}  // namespace

void layered(const std::vector<const float*>& src, const std::vector<float>& coc, const std::vector<float>& depth,
             const prism::Box& frame, int W, int H, const DefocusSettings& settings, const Bokeh& bokeh,
             const std::vector<float*>& out, std::vector<uint8_t>& reached) {
  LayerStack stack(settings.maxRadius, settings.layerStep);
  const std::vector<uint16_t> layer = assignLayers(coc, W, H, stack);
  stack.markDepthSteps(layer, depth, frame, W);
  const std::vector<Box> bbox = layerBoxes(layer, W, H, stack.count());
  const std::vector<float> reach = nearerReach(bbox, stack);
  const LayerSource in{src, layer, W, stack, frame.x0, frame.y0};
  Compositor composite(out, size_t(W) * H, layer, coc);
  LayerScratch scratch;
  for (int k = 0; k < stack.count(); ++k) {
    if (bbox[size_t(k)].empty()) continue;
    const LayerWindow win = layerWindow(bbox[size_t(k)], stack.radius(k), reach[size_t(k) + 1], W, H);
    fillAndBlurLayer(in, k, win, bokeh, H, scratch);
    composite.add(scratch.layer, win, k, stack, W);
  }
  composite.finish(src, W, H, reached);
}

}  // namespace prism::nodes::dof
