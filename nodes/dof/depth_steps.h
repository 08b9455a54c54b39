#pragma once
// Whether two neighbouring pixels lie on one surface or across a silhouette, from their depths
// alone: layered decides which layers are one surface by it, and auto where a foreground covers
// another surface (docs/dof.md, "layered" and "auto").
#include <algorithm>
#include <cmath>

namespace prism::nodes::dof {

// Inverse depth, the quantity the test compares: 0 (infinitely far) for a depth <= 0, non-finite
// or huge (Cycles' sky, 1e10, is 1e-10).
inline float inverseDepth(float d) { return d > 0 && std::isfinite(d) ? 1.0f / d : 0.0f; }

// Neighbours p, q (inverse depths up, uq) are continuous if their depths differ by at most 5% of
// the farther, or if their step is at most twice the smaller of the steps just before p and just
// after q on the same line (`before`, `after`: those pixels' inverse depths, null at the frame's
// edge): a plane's inverse depth is linear on screen, so its steps change slowly however grazing
// it is, while a silhouette's stands out from both sides.
inline bool isDepthStep(float up, float uq, const float* before, const float* after) {
  const float jump = std::fabs(uq - up);
  if (jump <= 0.05f * std::max(up, uq)) return false;
  if (!before && !after) return true;
  float around = INFINITY;
  if (before) around = std::min(around, std::fabs(up - *before));
  if (after) around = std::min(around, std::fabs(*after - uq));
  return jump > 2.0f * around;
}

}  // namespace prism::nodes::dof
