#pragma once
// Shared pieces of the per-pixel ops: input checks and the element-wise kernel shape.
#include "core/graph/op.h"

#include <string>
#include <vector>

namespace prism::nodes {

class PixelOp : public graph::Op {
 public:
  bool perPixel() const override { return true; }
};

std::string describeChannels(const std::vector<std::string>& channels);

// Inputs [first, first + count) must all have the display window and the channels of input
// `first`; the error names the input that differs and what each has. Returns that common layout
// over the union of their data windows: per-pixel ops combine inputs over the union, each input
// 0 outside its own data window (Nuke's rule), which the engine arranges (core/graph/engine.cpp).
graph::Layout sameLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in, size_t first = 0,
                         size_t count = size_t(-1));

// Inputs must have the display window of input 0 (channels and data windows may differ).
void sameDisplay(graph::NodeContext& ctx, const std::vector<graph::Layout>& in);

// The union of the inputs' data windows.
Box dataUnion(const std::vector<graph::Layout>& in);

// A per-pixel op that reads the same channels of `inputs` inputs and combines them value by value.
template <class F>
graph::PixelPlan elementwise(size_t inputs, const std::vector<std::string>& out, F f) {
  graph::PixelPlan p;
  p.reads.assign(inputs, out);
  const size_t channels = out.size();
  p.kernel = [channels, f](const float* const* in, float* const* o, size_t n) {
    for (size_t c = 0; c < channels; ++c) f(in, channels, c, o[c], n);
  };
  return p;
}

// A two-input op of one size and channel set that combines A and B value by value with
// `Combine` (a - b, a * b, ...): subtract, multiply and divide differ only in that function.
template <class Combine>
class BinaryPixelOp : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    return elementwise(2, out, [](const float* const* src, size_t C, size_t c, float* o, size_t n) {
      const float *a = src[c], *b = src[C + c];
      const Combine combine;
      for (size_t i = 0; i < n; ++i) o[i] = combine(a[i], b[i]);
    });
  }
};

}  // namespace prism::nodes
