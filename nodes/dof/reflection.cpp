// reflectionDepth(): where a mirror-like reflection on each pixel comes to focus (docs/dof.md,
// "Reflections").
#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>

#include "nodes/dof/dof.h"
#include "nodes/dof/planes.h"

namespace prism::nodes {

std::vector<float> reflectionDepth(const std::vector<float>& depth, const std::array<const float*, 3>& N,
                                   const std::array<const float*, 3>& P, int W, int H, const glm::vec3& eye,
                                   const glm::vec3& forward, std::vector<float>* curvature,
                                   const std::vector<Light>* lights) {
  const float cosAligned = std::cos(kLightAligned);
  const size_t n = size_t(W) * size_t(H);
  std::vector<float> out(depth);
  if (curvature) curvature->assign(n, 0.0f);
  auto at = [&](const std::array<const float*, 3>& v, size_t i) { return glm::vec3(v[0][i], v[1][i], v[2][i]); };
  dof::parallelRows(0, H, [&](int y) {
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      const float d = depth[i];
      const glm::vec3 p = at(P, i), nrm = at(N, i);
      if (!(d > 0.0f) || !std::isfinite(d) || !std::isfinite(p.x + p.y + p.z) || !(glm::dot(nrm, nrm) > 0.0f))
        continue;
      // Each neighbour on the same surface (depth within 5 %, normals within 37 degrees) gives the
      // normal curvature toward it, dN.dP / |dP|^2: 1/R on a sphere of radius R, > 0 where the
      // normals spread (convex). Their mean is about the mean curvature.
      float sum = 0.0f;
      int count = 0;
      const int offsets[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
      for (const auto& o : offsets) {
        const int qx = x + o[0], qy = y + o[1];
        if (qx < 0 || qy < 0 || qx >= W || qy >= H) continue;
        const size_t j = size_t(qy) * W + qx;
        const glm::vec3 q = at(P, j), m = at(N, j);
        const glm::vec3 dP = q - p, dN = m - nrm;
        const float l2 = glm::dot(dP, dP);
        if (!(std::fabs(depth[j] - d) < 0.05f * d) || !(glm::dot(m, nrm) > 0.8f) || !(l2 > 0.0f) ||
            !std::isfinite(glm::dot(dN, dP)))
          continue;
        sum += glm::dot(dN, dP) / l2;
        ++count;
      }
      if (count == 0) continue;
      const float kappa = sum / float(count);
      if (curvature) (*curvature)[i] = kappa;
      const glm::vec3 ray = p - eye;
      const float length = glm::length(ray);
      const float axial = length > 0.0f ? glm::dot(ray, forward) / length : 1.0f;
      if (lights && !lights->empty() && length > 0.0f) {
        // The light the mirror direction points at, if any, and how far it is.
        const glm::vec3 unitNormal = glm::normalize(nrm), view = ray / length;
        const glm::vec3 mirror = view - 2.0f * glm::dot(view, unitNormal) * unitNormal;
        float best = -2.0f, distance = std::numeric_limits<float>::infinity();
        for (const Light& l : *lights) {
          if (l.type == LightType::Ambient) continue;
          const bool distant = l.type == LightType::Distant;
          const glm::vec3 toward = distant ? l.from - l.to : l.from - p;
          const float far = glm::length(toward);
          if (!(far > 0.0f)) continue;
          if (const float c = glm::dot(mirror, toward / far); c > best) {
            best = c;
            distance = distant ? std::numeric_limits<float>::infinity() : far;
          }
        }
        if (best >= cosAligned) {
          const float bend = 2.0f * kappa + (std::isfinite(distance) ? 1.0f / distance : 0.0f);
          if (bend > 0.0f) out[i] = d + axial * std::min(1.0f / bend, 1e6f);
          continue;
        }
      }
      // The mirror equation for an object far beside the radius: a convex surface's image lies
      // 1/(2 kappa) behind it, along the pixel's ray. Surfaces flatter than a radius of 100 times
      // their distance, and concave ones, keep their reflections at their depth: a flat mirror's
      // image lies as far behind it as what it reflects, which no pass says.
      if (!(kappa * d > 0.01f)) continue;
      out[i] = d + axial / (2.0f * kappa);
    }
  });
  return out;
}

}  // namespace prism::nodes
