// add: the sum of any number of inputs, channel by channel. Summed left to right in float, the
// order the inputs are listed, so a rebuilt beauty is reproducible to the bit.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Add : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return firstInputLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>& in, const std::vector<std::string>& out) const override {
    // Left to right in float: ((a + b) + c) + ..., an input that lacks the channel adding nothing.
    return foldOverInputs(in, out, [](const float* sum, const float* b, float* o, size_t n) {
      for (size_t i = 0; i < n; ++i) o[i] = sum[i] + b[i];
    });
  }
};

}  // namespace

graph::OpSpec addOp() {
  return {"add", "the sum of its inputs, channel by channel",
          {{"inputs", graph::InputArity::Many, "images of one frame, summed in the listed order; a channel the first has and another lacks counts that one as 0"}},
          {},
          [] { return std::make_unique<Add>(); }};
}

}  // namespace prism::nodes
