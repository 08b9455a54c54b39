#pragma once
// Rules of shading that the renderer and the relight must apply identically: the relight equals a
// render to the bit only while both sides take the same decisions with the same float arithmetic.
// Each lives here once; change one and both sides change together.
#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <cmath>

namespace prism::shading {

// RenderMan's illuminance cone: a light is seen only from above the shading normal. Written as
// "not above" failing, so a NaN direction counts as below.
inline bool aboveHorizon(const glm::vec3& N, const glm::vec3& L) { return glm::dot(N, L) > 0.0f; }

// A unit vector perpendicular to unit N, for a surface that gives no tangent (a degenerate
// triangle edge, the passes, which store none) and for the frame of hemisphere samples. The axis
// crossed with N is the one least parallel to it.
inline glm::vec3 fallbackTangent(const glm::vec3& N) {
  const glm::vec3 axis = std::fabs(N.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
  return glm::normalize(glm::cross(axis, N));
}

}  // namespace prism::shading
