#pragma once
// Shared by the ImageBufAlgo ops. Each one's layout() computes its output windows by the same
// arithmetic its compute() hands OpenImageIO, so a graph is validated against the windows it will
// really get; this check is what keeps the two from drifting apart.
#include "core/graph/op.h"

namespace prism::nodes {

// Fails through ctx, as an internal error, unless `result` has the layout's data and display
// windows: downstream nodes were validated (and may have fixed their own windows) against them.
void checkPromisedWindows(graph::ComputeContext& ctx, const Image& result, const graph::Layout& promised);

// crop, reformat and transform move pixels but not channels: each reads of its input exactly the
// channels asked of it.
class WindowOp : public graph::Op {
 public:
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>&) const override {
    return {demanded};
  }
};

// `b` moved by (dx, dy).
inline Box shifted(const Box& b, int dx, int dy) { return {b.x0 + dx, b.y0 + dy, b.x1 + dx, b.y1 + dy}; }

}  // namespace prism::nodes
