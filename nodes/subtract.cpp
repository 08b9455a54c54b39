// subtract: A - B, channel by channel.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Subtract : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    return elementwise(2, out, [](const float* const* src, size_t C, size_t c, float* o, size_t n) {
      const float *a = src[c], *b = src[C + c];
      for (size_t i = 0; i < n; ++i) o[i] = a[i] - b[i];
    });
  }
};

}  // namespace

graph::OpSpec subtractOp() {
  return {"subtract", "A - B, channel by channel",
          {{"a", graph::InputArity::One, "the image to subtract from"},
           {"b", graph::InputArity::One, "the image subtracted; same size and channels as a"}},
          {},
          [] { return std::make_unique<Subtract>(); }};
}

}  // namespace prism::nodes
