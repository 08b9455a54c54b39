// blur: a Gaussian blur, as oiiotool --blur WxH: ImageBufAlgo::make_kernel("gaussian", w, h) and
// convolve. `size` is the kernel's full width per axis in pixels (OpenImageIO's filter width, about
// six standard deviations of the Gaussian), not a radius.
#include "nodes/algorithm.h"
#include "nodes/nodes.h"

#include <cmath>

namespace prism::nodes {

namespace {

class Blur : public ChannelwiseOp {
 public:
  void configure(graph::NodeContext& ctx) override { size_ = sizeParam(ctx, "size", false, 1e-3, 1024); }
  // make_kernel's kernel is ceil(height) rows rounded up to odd, centred: half of that each side,
  // and one more row than it reaches so the margin never depends on the rounding.
  std::optional<int> rowMargin() const override { return filterRows(int(std::ceil(size_.second)) / 2 + 1); }

 protected:
  oiio::Algorithm algorithm() const override {
    oiio::Algorithm a;
    a.name = "blur";
    a.numbers = {{"width", size_.first}, {"height", size_.second}};
    return a;
  }

 private:
  std::pair<double, double> size_;
};

}  // namespace

graph::OpSpec blurOp() {
  return {"blur", "Gaussian blur of every channel (ImageBufAlgo convolve, as oiiotool --blur)",
          {{"input", graph::InputArity::One, "the image"}},
          {{"size", graph::ParamType::Numbers, 3.0,
            "Gaussian kernel width in pixels: one for both axes or [width, height] (oiiotool --blur WxH)", {}, 1e-3,
            1024}},
          [] { return std::make_unique<Blur>(); },
          "rows and a margin of half the kernel's height (whole frame where the data window runs past the frame's top or bottom)"};
}

}  // namespace prism::nodes
