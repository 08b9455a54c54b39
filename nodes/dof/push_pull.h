#pragma once
// layered's in-fill: what a nearer surface hides of a layer, interpolated from what is known
// around it (docs/dof.md, layered step 3).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "nodes/dof/dof.h"
#include "nodes/dof/planes.h"

namespace prism::nodes::dof {

// The most planes pushPull fills at a time: a layer's channels and its coverage.
inline constexpr size_t kMaxFillPlanes = kMaxDefocusChannels + 1;

// Push-pull (Gortler et al. 1996): fills what the weights leave open from coarser averages,
// leaving fully known pixels as they are. On return v holds complete (weight 1) values.
// Only pixels with `feeds` set build the coarser levels; the others keep their values but are
// not interpolated from. Pixels are paired on the grid of level0's origin (ox, oy >= 0), which
// each level halves. `levels` is scratch kept between calls. Throws prism::Error for more
// than kMaxFillPlanes planes.
void pushPull(Planes& level0, std::vector<Planes>& levels, const std::vector<uint8_t>& feeds);

// Marks the pixels within `reach` (a square) of a pixel whose weight is below 1, the open ones
// included: the boundary that a push-pull fill of the open pixels should draw from.
void holeBand(const std::vector<float>& wgt, int w, int h, int reach, std::vector<uint8_t>& band);

}  // namespace prism::nodes::dof
