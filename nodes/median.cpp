// median: the median of each pixel's window per channel, as oiiotool --median WxH
// (ImageBufAlgo::median_filter); removes speckles (fireflies, stray NaN-free outliers) and keeps edges.
#include "nodes/algorithm.h"
#include "nodes/nodes.h"

namespace prism::nodes {

namespace {

class Median : public ChannelwiseOp {
 public:
  void configure(graph::NodeContext& ctx) override { size_ = sizeParam(ctx, "size", true, 1, 255); }
  // The window reaches half its height each side (at least one row, as median_filter rounds).
  std::optional<int> rowMargin() const override { return filterRows(int(size_.second) / 2 + 1); }

 protected:
  oiio::Algorithm algorithm() const override {
    oiio::Algorithm a;
    a.name = "median";
    a.numbers = {{"width", size_.first}, {"height", size_.second}};
    return a;
  }

 private:
  std::pair<double, double> size_;
};

}  // namespace

graph::OpSpec medianOp() {
  return {"median", "median filter of every channel (ImageBufAlgo median_filter, as oiiotool --median)",
          {{"input", graph::InputArity::One, "the image"}},
          {{"size", graph::ParamType::Numbers, 3.0,
            "window in whole pixels: one for both axes or [width, height]", {}, 1, 255}},
          [] { return std::make_unique<Median>(); },
          "rows and a margin of half the window's height (whole frame where the data window runs past the frame's top or bottom)"};
}

}  // namespace prism::nodes
