// add: the sum of any number of inputs, channel by channel. Summed left to right in float, the
// order the inputs are listed, so a rebuilt beauty is reproducible to the bit.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Add : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>& in, const std::vector<std::string>& out) const override {
    return elementwise(in.size(), out, [k = in.size()](const float* const* src, size_t C, size_t c, float* o, size_t n) {
      const float* a = src[c];
      for (size_t i = 0; i < n; ++i) o[i] = a[i];
      for (size_t j = 1; j < k; ++j) {
        const float* b = src[j * C + c];
        for (size_t i = 0; i < n; ++i) o[i] += b[i];
      }
    });
  }
};

}  // namespace

graph::OpSpec addOp() {
  return {"add", "the sum of its inputs, channel by channel",
          {{"inputs", graph::InputArity::Many, "images of one frame and equal channels, summed in the listed order"}},
          {},
          [] { return std::make_unique<Add>(); }};
}

}  // namespace prism::nodes
