// auto: where layered's result is taken over gather's. layered composites a defocused foreground
// over what lies behind it by coverage, with that surface filled in behind it; gather mixes the
// two by weights and keeps the foreground's silhouette hard on its inside, so layered is right
// there. Elsewhere gather is: it keeps each pixel's own circle, where layered rounds it to its
// layer's and keeps a highlight whose circle is under 0.79 px in the unblurred focus layer (on
// the family's seed 2, twice gather's error from eight pixels), and beside a sharp highlight
// against a blurred sky layered spread the highlight into the sky (seed 12). So: layered within
// the reach of a depth step whose nearer side is the more blurred, gather elsewhere, feathered
// over 2 px.
#include <algorithm>
#include <cmath>

#include "nodes/dof/depth_steps.h"
#include "nodes/dof/methods.h"
#include "nodes/dof/planes.h"

namespace prism::nodes::dof {

namespace {

struct Seed {
  int x, y;
  float radius;  // the nearer side's circle
};

// Both pixels of every 4-neighbour pair across a depth step (isDepthStep, layered's test) whose
// nearer pixel has a circle of at least 1 px and larger than the farther one's.
std::vector<Seed> foregroundSteps(const std::vector<float>& coc, const std::vector<float>& depth, int W, int H) {
  std::vector<float> u(depth.size());
  for (size_t p = 0; p < u.size(); ++p) u[p] = inverseDepth(depth[p]);
  std::vector<float> radius(u.size(), 0.0f);
  auto look = [&](size_t p, size_t q, const float* before, const float* after) {
    if (!isDepthStep(u[p], u[q], before, after)) return;
    const bool pNearer = u[p] > u[q];
    const float nearer = std::fabs(coc[pNearer ? p : q]), farther = std::fabs(coc[pNearer ? q : p]);
    if (!(nearer >= 1.0f && nearer > farther)) return;
    radius[p] = std::max(radius[p], nearer);
    radius[q] = std::max(radius[q], nearer);
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      if (x + 1 < W) look(p, p + 1, x > 0 ? &u[p - 1] : nullptr, x + 2 < W ? &u[p + 2] : nullptr);
      if (y + 1 < H) look(p, p + W, y > 0 ? &u[p - W] : nullptr, y + 2 < H ? &u[p + 2 * size_t(W)] : nullptr);
    }
  std::vector<Seed> seeds;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (const float r = radius[size_t(y) * W + x]; r > 0) seeds.push_back({x, y, r});
  return seeds;
}

}  // namespace

std::vector<float> autoLayeredWeight(const std::vector<float>& coc, const std::vector<float>& depth, int W, int H) {
  const std::vector<Seed> seeds = foregroundSteps(coc, depth, W, H);
  // A pixel is within a step's reach if the nearer side's circle, plus 1 px for the rim of its
  // blur, reaches it from either pixel of the step; the weight falls to 0 over the next 2 px so
  // that the two results meet without a seam. (On the family of scenes the figures hardly move
  // with the margin or the feather: docs/dof.md.)
  constexpr float kMargin = 1.0f, kFeather = 2.0f;
  std::vector<float> weight(coc.size(), 0.0f);
  float farthest = 0;
  for (const Seed& s : seeds) farthest = std::max(farthest, s.radius + kMargin + 0.5f * kFeather);
  // The seeds come in rows from the top: a row looks only at those near enough to reach it.
  auto rowBelow = [&](float y) {
    return std::lower_bound(seeds.begin(), seeds.end(), y, [](const Seed& s, float v) { return float(s.y) < v; });
  };
  parallelRows(0, H, [&](int y) {
    float* row = weight.data() + size_t(y) * W;
    for (auto it = rowBelow(float(y) - farthest), end = rowBelow(float(y) + farthest + 1.0f); it != end; ++it) {
      const Seed& s = *it;
      const float reach = s.radius + kMargin + 0.5f * kFeather;  // where the weight reaches 0
      const float dy = float(y - s.y);
      if (std::fabs(dy) >= reach) continue;
      const int span = int(std::sqrt(reach * reach - dy * dy));
      for (int x = std::max(0, s.x - span), x1 = std::min(W - 1, s.x + span); x <= x1; ++x) {
        const float dx = float(x - s.x);
        const float w = std::clamp((s.radius + kMargin - std::sqrt(dx * dx + dy * dy)) / kFeather + 0.5f, 0.0f, 1.0f);
        row[x] = std::max(row[x], w);
      }
    }
  });
  return weight;
}

}  // namespace prism::nodes::dof
