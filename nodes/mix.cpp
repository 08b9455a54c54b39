// mix: A·(1 − t) + B·t with t = factor, or factor × mask where a mask is given. Written as two
// products rather than A + (B − A)·t so t = 0 and t = 1 give A and B exactly.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

namespace prism::nodes {

namespace {

class Mix : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    factor_ = float(ctx.number("factor"));
    maskChannel_ = ctx.string("mask_channel");
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    graph::Layout out = sameLayout(ctx, in, 0, 2);
    if (in.size() > 2) {
      sameDisplay(ctx, in);
      const auto& m = in[2].channels;
      if (m.size() != 1 && std::find(m.begin(), m.end(), maskChannel_) == m.end())
        ctx.failInput(2, "has channels " + describeChannels(m) + ": a mask needs one channel, or a channel '" +
                             maskChannel_ + "' (see mask_channel)");
      if (m.size() == 1) maskChannel_ = m[0];
    }
    hasMask_ = in.size() > 2;
    return out;
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    graph::PixelPlan p;
    p.reads = {out, out};
    if (hasMask_) p.reads.push_back({maskChannel_});
    const size_t C = out.size();
    const float f = factor_;
    const bool mask = hasMask_;
    p.kernel = [C, f, mask](const float* const* in, float* const* o, size_t n) {
      const float* m = mask ? in[2 * C] : nullptr;
      for (size_t c = 0; c < C; ++c) {
        const float *a = in[c], *b = in[C + c];
        float* d = o[c];
        if (m)
          for (size_t i = 0; i < n; ++i) {
            const float t = f * m[i];
            d[i] = a[i] * (1.0f - t) + b[i] * t;
          }
        else
          for (size_t i = 0; i < n; ++i) d[i] = a[i] * (1.0f - f) + b[i] * f;
      }
    };
    return p;
  }

 private:
  float factor_ = 1;
  std::string maskChannel_;
  bool hasMask_ = false;
};

}  // namespace

graph::OpSpec mixOp() {
  return {"mix", "A*(1-t) + B*t, t = factor or factor*mask",
          {{"a", graph::InputArity::One, "the image at t = 0"},
           {"b", graph::InputArity::One, "the image at t = 1; same frame and channels as a"},
           {"mask", graph::InputArity::Optional, "optional matte, same frame: one channel, or the one named mask_channel"}},
          {{"factor", graph::ParamType::Number, 1.0, "t, or the mask's multiplier", {}, 0.0, 1.0},
           {"mask_channel", graph::ParamType::String, "A", "the mask's channel when it has several"}},
          [] { return std::make_unique<Mix>(); }};
}

}  // namespace prism::nodes
