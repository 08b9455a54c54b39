#pragma once
// Shared by the ops that move pixels between windows (crop, reformat, transform). Until layouts
// carry windows, a layout is its data window's size and the engine hands these ops full-frame
// images; an input whose windows say otherwise is refused by name instead of producing an image of
// another size than the layout promised.
#include "core/graph/op.h"

namespace prism::nodes {

// The windows a layout stands for: data and display both [0, width) x [0, height).
inline Box frameOf(const graph::Layout& l) { return {0, 0, l.width, l.height}; }

// Fails through ctx unless `result` has the layout's size.
void checkPromisedSize(graph::ComputeContext& ctx, const Image& input, const Image& result, const graph::Layout& promised);

}  // namespace prism::nodes
