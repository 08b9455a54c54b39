#pragma once
// layered's blur: one kernel over a whole layer through row prefix sums, so a kernel costs
// 2r + 1 lookups per pixel whatever its area (docs/dof.md, layered step 4).
#include <vector>

#include "nodes/dof/kernel.h"

namespace prism::nodes::dof {

// Blurs every plane with the kernel (data outside the planes is zero) and divides by the
// kernel's weight inside the frame, so circles cut by the frame edge keep their brightness.
// `frameW`, `frameH`: the frame's extent in this grid, from the planes' origin (ox, oy).
// `prefix` is scratch kept between calls.
void blurPlanes(const Kernel& kernel, std::vector<std::vector<float>>& planes, int w, int h, int ox, int oy,
                float frameW, float frameH, std::vector<std::vector<float>>& prefix);

}  // namespace prism::nodes::dof
