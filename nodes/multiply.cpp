// multiply: plain A·B, channel by channel (a pass times its colour pass, as Cycles rebuilds).
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Multiply : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    return elementwise(2, out, [](const float* const* src, size_t C, size_t c, float* o, size_t n) {
      const float *a = src[c], *b = src[C + c];
      for (size_t i = 0; i < n; ++i) o[i] = a[i] * b[i];
    });
  }
};

}  // namespace

graph::OpSpec multiplyOp() {
  return {"multiply", "A * B, channel by channel",
          {{"a", graph::InputArity::One, "first factor"},
           {"b", graph::InputArity::One, "second factor; same size and channels as a"}},
          {},
          [] { return std::make_unique<Multiply>(); }};
}

}  // namespace prism::nodes
