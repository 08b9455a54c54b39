// over: Porter-Duff A over B for premultiplied images, out = A + B·(1 − A.alpha), every channel
// (alpha included, which gives A.a + B.a·(1 − A.a)).
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include <algorithm>

namespace prism::nodes {

namespace {

class Over : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override { alpha_ = ctx.string("alpha"); }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    graph::Layout out = sameLayout(ctx, in);
    if (!in[0].has(alpha_))
      ctx.failInput(0, "has channels " + describeChannels(in[0].channels) + " but no alpha channel '" + alpha_ +
                           "' (see the alpha parameter)");
    return out;
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    graph::PixelPlan p;
    std::vector<std::string> readsA = out;
    auto at = std::find(readsA.begin(), readsA.end(), alpha_);
    const size_t alphaIndex = size_t(at - readsA.begin());
    if (at == readsA.end()) readsA.push_back(alpha_);
    p.reads = {readsA, out};
    const size_t C = out.size(), CA = readsA.size();
    p.kernel = [C, CA, alphaIndex](const float* const* in, float* const* o, size_t n) {
      const float* alpha = in[alphaIndex];
      for (size_t c = 0; c < C; ++c) {
        const float *a = in[c], *b = in[CA + c];
        float* d = o[c];
        for (size_t i = 0; i < n; ++i) d[i] = a[i] + b[i] * (1.0f - alpha[i]);
      }
    };
    return p;
  }

 private:
  std::string alpha_;
};

}  // namespace

graph::OpSpec overOp() {
  return {"over", "A over B (premultiplied): A + B*(1 - A.alpha)",
          {{"a", graph::InputArity::One, "foreground, premultiplied, with an alpha channel"},
           {"b", graph::InputArity::One, "background; same frame and channels as a"}},
          {{"alpha", graph::ParamType::String, "A", "A's alpha channel"}},
          [] { return std::make_unique<Over>(); }};
}

}  // namespace prism::nodes
