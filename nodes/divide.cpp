// divide: A / B, channel by channel, and 0 where B is 0. Dividing a pass by its colour pass (to
// recover lighting from Cycles' DiffDir / DiffCol, say) meets B = 0 on every pixel with no such
// surface; 0 there is the value that multiplies back correctly, where Inf or NaN would poison
// every later node.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Divide : public PixelOp {
 public:
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    return elementwise(2, out, [](const float* const* src, size_t C, size_t c, float* o, size_t n) {
      const float *a = src[c], *b = src[C + c];
      for (size_t i = 0; i < n; ++i) o[i] = b[i] == 0.0f ? 0.0f : a[i] / b[i];
    });
  }
};

}  // namespace

graph::OpSpec divideOp() {
  return {"divide", "A / B, channel by channel; 0 where B is 0 (safe division)",
          {{"a", graph::InputArity::One, "numerator"},
           {"b", graph::InputArity::One, "denominator; same size and channels as a"}},
          {},
          [] { return std::make_unique<Divide>(); }};
}

}  // namespace prism::nodes
