// defocus(): the circle of confusion per pixel, the chosen method, and the focus plane kept.
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/plane.h"
#include "nodes/dof/dof.h"
#include "nodes/dof/kernel.h"
#include "nodes/dof/methods.h"
#include "nodes/dof/planes.h"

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

// A depth pass averages the depths its samples hit, so a pixel on a silhouette holds a depth
// between the two surfaces, where neither is, and would be blurred as neither. Such pixels
// (between the nearest and farthest of their 3x3 neighbourhood by more than 5% of each) take
// the extreme nearer to their own value, the surface that covers most of them.
float silhouetteSnapped(const std::vector<float>& depth, int W, int H, int x, int y) {
  const float d = depth[size_t(y) * W + x];
  float lo = d, hi = d;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int qx = std::clamp(x + dx, 0, W - 1), qy = std::clamp(y + dy, 0, H - 1);
      const float e = depth[size_t(qy) * W + qx];
      lo = std::min(lo, e);
      hi = std::max(hi, e);
    }
  if (d > lo * 1.05f && d < hi * 0.95f) return d - lo < hi - d ? lo : hi;
  return d;
}

// The signed circle of confusion, clamped to the largest the settings allow.
float clampedCoc(const DefocusLens& lens, float d, float maxRadius) {
  // Depth 0 or below (no surface in a pass without a far value) is taken as infinitely far.
  const float s = d > 0 ? lens.signedCoc(d) : lens.apertureRadius / lens.focusDistance * lens.pixelsPerTan;
  return std::isfinite(s) ? std::clamp(s, -maxRadius, maxRadius) : 0.0f;
}

// The signed circle per pixel, and in `surfaceDepth` the depth it was computed from (snapped at
// silhouettes), which layered's depth-continuity test reads.
std::vector<float> circlesOfConfusion(const std::vector<float>& depth, int W, int H, const DefocusLens& lens,
                                      const DefocusSettings& settings, std::vector<float>& surfaceDepth) {
  std::vector<float> coc(depth.size());
  surfaceDepth.resize(depth.size());
  dof::parallelRows(0, H, [&](int y) {
    for (int x = 0; x < W; ++x) {
      const float d = settings.snapEdges ? silhouetteSnapped(depth, W, H, x, y) : depth[size_t(y) * W + x];
      coc[size_t(y) * W + x] = clampedCoc(lens, d, settings.maxRadius);
      surfaceDepth[size_t(y) * W + x] = d;
    }
  });
  return coc;
}

// The frame (the display window within the data window) in the data window's pixels: layered
// anchors on it what must not depend on an overscan border beyond it (tests/test_windows.cpp).
Box frameInData(const Image& image) {
  const Box& d = image.dataWindow();
  Box f = intersectionOf(image.displayWindow(), d);
  if (f.empty()) f = d;
  return {f.x0 - d.x0, f.y0 - d.y0, f.x1 - d.x0, f.y1 - d.y0};
}

// auto's result: gather's where the weight is 0, layered's where it is 1 (both bit for bit), a
// mix between.
Image mixedByWeight(const Image& gathered, const Image& layered, const std::vector<float>& weight) {
  Image out(gathered.dataWindow(), gathered.displayWindow());
  out.camera = gathered.camera;
  for (const auto& c : gathered.channels()) {
    const std::vector<float>&g = *c.data, &l = *layered.channel(c.name).data;
    std::vector<float> v(g.size());
    for (size_t p = 0; p < v.size(); ++p) {
      const float w = weight[p];
      v[p] = w <= 0.0f ? g[p] : w >= 1.0f ? l[p] : g[p] + w * (l[p] - g[p]);
    }
    out.addChannel(c.name, std::move(v));
  }
  return out;
}

// `run` (a defocus of the image) with gather and with layered, mixed by auto's weight.
template <class Run>
Image autoDefocus(const Image& image, const std::vector<float>& depth, const DefocusLens& lens,
                  const DefocusSettings& settings, Run run) {
  DefocusSettings s = settings;
  s.method = DefocusMethod::Gather;
  const Image gathered = run(s);
  s.method = DefocusMethod::Layered;
  const Image layered = run(s);
  return mixedByWeight(gathered, layered, autoLayeredWeight(depth, image.width(), image.height(), lens, settings));
}

}  // namespace

std::vector<float> autoLayeredWeight(const std::vector<float>& depth, int W, int H, const DefocusLens& lens,
                                     const DefocusSettings& settings) {
  if (depth.size() != size_t(W) * size_t(H))
    throw Error("defocus: the depth has " + std::to_string(depth.size()) + " values for " +
                std::to_string(size_t(W) * size_t(H)) + " pixels");
  std::vector<float> weight;
  tbb::task_arena arena(settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency());
  arena.execute([&] {
    std::vector<float> surfaceDepth;
    const std::vector<float> coc = circlesOfConfusion(depth, W, H, lens, settings, surfaceDepth);
    weight = dof::autoLayeredWeight(coc, surfaceDepth, W, H);
  });
  return weight;
}

Image defocus(const Image& image, const std::vector<float>& depth, const DefocusLens& lens,
              const DefocusSettings& settings) {
  if (settings.method == DefocusMethod::Auto)
    return autoDefocus(image, depth, lens, settings, [&](const DefocusSettings& s) { return defocus(image, depth, lens, s); });
  const int W = image.width(), H = image.height();
  const size_t N = image.pixelCount(), C = image.channels().size();
  if (depth.size() != N)
    throw Error("defocus: the depth has " + std::to_string(depth.size()) + " values for " + std::to_string(N) +
                " pixels");
  if (C > kMaxDefocusChannels)
    throw Error("defocus: at most " + std::to_string(kMaxDefocusChannels) + " channels at a time");
  std::vector<const float*> src;
  for (const auto& c : image.channels()) src.push_back(c.data->data());
  const auto outPlanes = newPlanes(C, N);
  std::vector<float*> out(C);
  for (size_t c = 0; c < C; ++c) out[c] = outPlanes[c]->data();
  std::vector<uint8_t> reached(N, 0);
  std::vector<float> coc, surfaceDepth;
  const dof::Bokeh bokeh(settings.blades, settings.rotationDeg);
  tbb::task_arena arena(settings.threads > 0 ? settings.threads : tbb::this_task_arena::max_concurrency());
  arena.execute([&] {
    coc = circlesOfConfusion(depth, W, H, lens, settings, surfaceDepth);
    if (settings.method == DefocusMethod::Gather)
      dof::gather(src, coc, W, H, settings.maxRadius, bokeh, out, reached);
    else
      dof::layered(src, coc, surfaceDepth, frameInData(image), W, H, settings, bokeh, out, reached);
  });
  // The focus plane is left as it was, unless a nearer blurred pixel reaches over it.
  for (size_t p = 0; p < N; ++p)
    if (std::fabs(coc[p]) < 0.5f && !reached[p])
      for (size_t c = 0; c < C; ++c) out[c][p] = src[c][p];
  Image result(image.dataWindow(), image.displayWindow());
  for (size_t c = 0; c < C; ++c) result.addChannel(image.channels()[c].name, outPlanes[c]);
  result.camera = image.camera;
  return result;
}

namespace {

// `base` with `sign` times `part` added to each channel that `part` also has.
Image plusPart(const Image& base, const Image& part, float sign) {
  Image out(base.dataWindow(), base.displayWindow());
  out.camera = base.camera;
  for (const auto& c : base.channels()) {
    const Channel* p = part.find(c.name);
    if (!p) {
      out.addChannel(c.name, c.data);
      continue;
    }
    std::vector<float> v(*c.data);
    for (size_t i = 0; i < v.size(); ++i) v[i] += sign * (*p->data)[i];
    out.addChannel(c.name, std::move(v));
  }
  return out;
}

}  // namespace

Image defocusWithReflection(const Image& image, const Image& reflection, const std::vector<float>& depth,
                            const std::vector<float>& reflectionDepth, const DefocusLens& lens,
                            const DefocusSettings& settings) {
  // The weight comes from the surfaces' depth for both parts: where a foreground covers another
  // surface is a matter of the surfaces, not of where their reflections focus.
  if (settings.method == DefocusMethod::Auto)
    return autoDefocus(image, depth, lens, settings, [&](const DefocusSettings& s) {
      return defocusWithReflection(image, reflection, depth, reflectionDepth, lens, s);
    });
  const size_t n = image.pixelCount();
  if (reflection.pixelCount() != n || reflectionDepth.size() != n)
    throw Error("defocus: the reflection and its depth must cover the image's " + std::to_string(n) + " pixels");
  Image reflected(image.dataWindow(), image.displayWindow());  // the reflection's channels the image has
  reflected.camera = image.camera;
  for (const auto& c : image.channels())
    if (const Channel* r = reflection.find(c.name)) reflected.addChannel(c.name, r->data);
  const Image out = defocus(plusPart(image, reflected, -1.0f), depth, lens, settings);
  if (reflected.channels().empty()) return out;
  return plusPart(out, defocus(reflected, reflectionDepth, lens, settings), 1.0f);
}

}  // namespace prism::nodes
