// fixnan: NaN and Inf values replaced, as oiiotool --fixnan (ImageBufAlgo::fixNonFinite): "box3"
// puts the mean of the finite values of the 3x3 neighbourhood in the same channel, "black" puts 0.
// The count of repaired pixels (pixels with a non-finite value in any channel computed) is a
// counter (--stats) and a warning, so a repair is never silent.
#include "nodes/algorithm.h"
#include "nodes/nodes.h"

namespace prism::nodes {

namespace {

class FixNan : public ChannelwiseOp {
 public:
  void configure(graph::NodeContext& ctx) override { mode_ = ctx.string("mode"); }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    Image out = ChannelwiseOp::compute(ctx, in, demanded);
    const double fixed = ctx.counters["pixels_fixed"];
    if (fixed > 0)
      ctx.warn("repaired " + std::to_string(size_t(fixed)) + " pixels with NaN/Inf values (mode " + mode_ + ")");
    return out;
  }

 protected:
  oiio::Algorithm algorithm() const override {
    oiio::Algorithm a;
    a.name = "fixnan";
    a.strings = {{"mode", mode_}};
    return a;
  }

 private:
  std::string mode_;
};

}  // namespace

graph::OpSpec fixnanOp() {
  return {"fixnan", "NaN and Inf replaced by the 3x3 mean of finite neighbours or by 0 (as oiiotool --fixnan)",
          {{"input", graph::InputArity::One, "the image"}},
          {{"mode", graph::ParamType::Choice, "box3",
            "box3: mean of the finite values around it in the same channel; black: 0", {"box3", "black"}}},
          [] { return std::make_unique<FixNan>(); }};
}

}  // namespace prism::nodes
