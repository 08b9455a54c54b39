// clamp: every channel into [min, max]. NaN stays NaN (and is reported) rather than becoming a
// bound that would hide it.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Clamp : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    lo_ = float(ctx.number("min"));
    hi_ = float(ctx.number("max"));
    if (lo_ > hi_) ctx.fail("max", "expected max >= min (" + std::to_string(lo_) + "), got " + std::to_string(hi_));
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    return sameLayout(ctx, in);
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    return elementwise(1, out, [lo = lo_, hi = hi_](const float* const* src, size_t, size_t c, float* o, size_t n) {
      const float* a = src[c];
      for (size_t i = 0; i < n; ++i) o[i] = a[i] < lo ? lo : (a[i] > hi ? hi : a[i]);
    });
  }

 private:
  float lo_ = 0, hi_ = 1;
};

}  // namespace

graph::OpSpec clampOp() {
  return {"clamp", "every channel clamped to [min, max]; NaN passes through",
          {{"input", graph::InputArity::One, "the image"}},
          {{"min", graph::ParamType::Number, 0.0, "lower bound"}, {"max", graph::ParamType::Number, 1.0, "upper bound"}},
          [] { return std::make_unique<Clamp>(); }};
}

}  // namespace prism::nodes
