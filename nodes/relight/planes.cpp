#include "nodes/relight/planes.h"

#include <glm/geometric.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace prism::relight {

namespace {

glm::vec3 at(const Planes3& p, size_t i) { return {p[0][i], p[1][i], p[2][i]}; }
bool usable(const glm::vec3& v) { return std::isfinite(v.x + v.y + v.z); }
constexpr float kCosFiveDegrees = 0.9961947f;

// A position whose distance from the camera a float holds: past 1.8e19 the length is Inf, and a
// tolerance of 1 % of it would put the pixel on every plane.
bool measurable(const glm::vec3& P, const glm::vec3& eye) { return std::isfinite(glm::length(P - eye)); }

}  // namespace

bool onPlane(const glm::vec3& P, const glm::vec3& point, const glm::vec3& normal, const glm::vec3& eye) {
  return std::fabs(glm::dot(P - point, normal)) < 0.01f * glm::length(P - eye);
}

bool isSurface(const Inputs& in, size_t i) {
  const glm::vec3 P = at(in.P, i), N = at(in.N, i);
  return P != glm::vec3(0.0f) && usable(P) && usable(N) && glm::dot(N, N) != 0.0f;
}

std::vector<size_t> surfacePixels(const Inputs& in) {
  // Counted per block, then each block's written at its offset: in parallel, and in scan order.
  constexpr size_t kBlock = 16384;
  const size_t n = size_t(in.width) * size_t(in.height), blocks = (n + kBlock - 1) / kBlock;
  std::vector<size_t> offset(blocks + 1, 0);
  std::vector<uint8_t> surface(n);
  tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
    size_t count = 0;
    for (size_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i) count += surface[i] = isSurface(in, i);
    offset[b + 1] = count;
  });
  for (size_t b = 0; b < blocks; ++b) offset[b + 1] += offset[b];
  std::vector<size_t> pixels(offset[blocks]);
  tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
    size_t at = offset[b];
    for (size_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i)
      if (surface[i]) pixels[at++] = i;
  });
  return pixels;
}

std::optional<PlaneFit> mostSharedPlane(const Inputs& in, const std::vector<size_t>& candidates,
                                        const glm::vec3& eye, double least) {
  if (candidates.size() < 16) return std::nullopt;
  const size_t proposeStride = std::max<size_t>(1, candidates.size() / 256);
  const size_t countStride = std::max<size_t>(1, candidates.size() / 8192);
  // The counted sample's unit normals, positions and distances, once: each is tested against
  // every proposal.
  struct Counted {
    glm::vec3 unitN, P;
    float distance;
  };
  std::vector<Counted> counted;
  for (size_t k = 0; k < candidates.size(); k += countStride) {
    const size_t i = candidates[k];
    const glm::vec3 P = at(in.P, i);
    if (measurable(P, eye)) counted.push_back({glm::normalize(at(in.N, i)), P, glm::length(P - eye)});
  }
  if (counted.empty()) return std::nullopt;
  size_t bestCount = 0, best = 0;
  for (size_t c = 0; c < candidates.size(); c += proposeStride) {
    if (!measurable(at(in.P, candidates[c]), eye)) continue;
    const glm::vec3 point = at(in.P, candidates[c]), normal = glm::normalize(at(in.N, candidates[c]));
    size_t count = 0;
    for (const Counted& k : counted)
      count += glm::dot(k.unitN, normal) > kCosFiveDegrees &&
               std::fabs(glm::dot(k.P - point, normal)) < 0.01f * k.distance;
    if (count > bestCount) {
      bestCount = count;
      best = candidates[c];
    }
  }
  if (double(bestCount) * double(candidates.size()) < least * double(counted.size())) return std::nullopt;
  const glm::vec3 seedPoint = at(in.P, best), seedNormal = glm::normalize(at(in.N, best));
  // Which candidates lie on it in parallel (at 1080p, millions of them), then their sums in scan
  // order, so that the plane's bits do not depend on the threads.
  std::vector<uint8_t> on(candidates.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, candidates.size(), 16384), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t k = r.begin(); k < r.end(); ++k) {
      const size_t i = candidates[k];
      on[k] = glm::dot(glm::normalize(at(in.N, i)), seedNormal) > kCosFiveDegrees && measurable(at(in.P, i), eye) &&
              onPlane(at(in.P, i), seedPoint, seedNormal, eye);
    }
  });
  PlaneFit fit;
  glm::vec3 normalSum(0.0f), pointSum(0.0f);
  for (size_t k = 0; k < candidates.size(); ++k)
    if (on[k]) {
      const size_t i = candidates[k];
      normalSum += glm::normalize(at(in.N, i));
      pointSum += at(in.P, i);
      fit.members.push_back(i);
    }
  fit.plane.pixels = fit.members.size();
  fit.plane.normal = glm::normalize(normalSum);
  fit.plane.point = pointSum / float(fit.plane.pixels);
  if (glm::dot(eye - fit.plane.point, fit.plane.normal) < 0.0f) fit.plane.normal = -fit.plane.normal;
  double squared = 0.0;
  for (size_t i : fit.members) {
    const double d = glm::dot(at(in.P, i) - fit.plane.point, fit.plane.normal);
    squared += d * d;
  }
  fit.plane.scatter = float(std::sqrt(squared / double(fit.members.size())));
  return fit;
}

size_t FramePlanes::bytes() const {
  size_t b = label.size();
  for (const auto* spansOf : {&rowFirst, &rowLast, &columnFirst, &columnLast})
    for (const auto& s : *spansOf) b += s.size() * sizeof(int32_t);
  return b;
}

bool FramePlanes::spans(size_t k, int x, int y) const {
  if (label[size_t(y) * size_t(width) + size_t(x)] == k) return true;
  const int32_t r0 = rowFirst[k][size_t(y)], r1 = rowLast[k][size_t(y)];
  const int32_t c0 = columnFirst[k][size_t(x)], c1 = columnLast[k][size_t(x)];
  return (r0 >= 0 && r0 <= x && x <= r1) || (c0 >= 0 && c0 <= y && y <= c1);
}

FramePlanes fitFramePlanes(const Inputs& in, const glm::vec3& eye) {
  FramePlanes f;
  f.width = in.width;
  f.height = in.height;
  const size_t w = size_t(in.width), n = w * size_t(in.height);
  f.label.assign(n, FramePlanes::kNone);
  std::vector<size_t> remaining = surfacePixels(in);
  const double least = double(remaining.size()) / 10.0;
  while (f.planes.size() < FramePlanes::kMostFramePlanes) {
    std::optional<PlaneFit> fit = mostSharedPlane(in, remaining, eye, least);
    if (!fit) break;
    const size_t k = f.planes.size();
    f.planes.push_back(fit->plane);
    f.rowFirst.emplace_back(size_t(in.height), -1);
    f.rowLast.emplace_back(size_t(in.height), -1);
    f.columnFirst.emplace_back(w, -1);
    f.columnLast.emplace_back(w, -1);
    for (size_t i : fit->members) {
      f.label[i] = uint8_t(k);
      const int32_t x = int32_t(i % w), y = int32_t(i / w);
      int32_t& r0 = f.rowFirst[k][size_t(y)];
      if (r0 < 0 || x < r0) r0 = x;
      f.rowLast[k][size_t(y)] = std::max(f.rowLast[k][size_t(y)], x);
      int32_t& c0 = f.columnFirst[k][size_t(x)];
      if (c0 < 0 || y < c0) c0 = y;
      f.columnLast[k][size_t(x)] = std::max(f.columnLast[k][size_t(x)], y);
    }
    remaining.erase(std::remove_if(remaining.begin(), remaining.end(),
                                   [&](size_t i) { return f.label[i] != FramePlanes::kNone; }),
                    remaining.end());
  }
  return f;
}

}  // namespace prism::relight
