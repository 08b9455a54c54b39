// reformat: the image resized to a format of width x height pixels through ImageBufAlgo's filtered
// resize, as oiiotool does. `fit` says how the aspect ratio is kept:
//   distort    the whole image stretched to the format (oiiotool --resize)
//   letterbox  the whole image inside the format, centred (oiiotool --fit)
//   width, height   the format's width (height) filled, centred on the other axis
//                   (oiiotool --fit:fillmode=width / height)
//   fill       the format covered, centred: width or height, whichever leaves no border; the data
//              window then reaches past the display window
// Except with `exact`, an image fitted into the format is resized to whole pixels and placed on a
// whole-pixel offset (sharpest); `exact` resizes by the exact ratio and centres it to the sub-pixel
// (ImageBufAlgo::fit's exact mode). The display window becomes the format.
#include "nodes/algorithm.h"
#include "nodes/geometry.h"
#include "nodes/nodes.h"

#include <cmath>

namespace prism::nodes {

namespace {

class Reformat : public WindowOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    width_ = ctx.integer("width");
    height_ = ctx.integer("height");
    filter_ = filterName(ctx.string("filter"));
    fit_ = ctx.string("fit");
    exact_ = ctx.boolean("exact");
  }
  graph::Layout layout(graph::NodeContext&, const std::vector<graph::Layout>& in) override {
    layout_.data = dataWindow(in[0].data, in[0].display);
    layout_.display = format(in[0].display);
    layout_.channels = in[0].channels;
    return layout_;
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& src = in[0];
    const Box& full = src.displayWindow();
    oiio::Algorithm a;
    a.strings["filter"] = filter_;
    a.display = windowOf(format(full));
    if (fit_ == "distort") {
      a.name = "resize";
      a.box = windowOf(dataWindow(src.dataWindow(), full));
    } else {
      a.name = "fit";
      a.strings["fillmode"] = fillMode(full);
      a.numbers["exact"] = exact_ ? 1 : 0;
    }
    Image out = runAlgorithm(ctx, a, src, inLayoutOrder(layout_.channels, demanded));
    checkPromisedWindows(ctx, out, layout_);
    return out;
  }

 private:
  // The new display window: the format, at the old one's origin (as oiiotool --resize and --fit).
  Box format(const Box& full) const { return {full.x0, full.y0, full.x0 + width_, full.y0 + height_}; }
  // OpenImageIO's fill mode for `fit_` ("fill" is the one that covers: the opposite of letterbox).
  std::string fillMode(const Box& full) const {
    if (fit_ != "fill") return fit_;
    const float oldAspect = float(full.width()) / float(full.height()), newAspect = float(width_) / float(height_);
    return newAspect >= oldAspect ? "width" : "height";
  }
  // The result's data window, by the arithmetic of oiiotool --resize and ImageBufAlgo::fit (in
  // float, as theirs), so the layout promises exactly what OpenImageIO will make.
  Box dataWindow(const Box& data, const Box& full) const {
    if (fit_ == "distort") {
      const float wratio = float(width_) / float(full.width()), hratio = float(height_) / float(full.height());
      const int x = full.x0 + int(std::floor(float(data.x0 - full.x0) * wratio));
      const int y = full.y0 + int(std::floor(float(data.y0 - full.y0) * hratio));
      return {x, y, x + int(std::ceil(float(data.width()) * wratio)), y + int(std::ceil(float(data.height()) * hratio))};
    }
    if (exact_) return format(full);
    const float oldAspect = float(full.width()) / float(full.height()), newAspect = float(width_) / float(height_);
    std::string mode = fillMode(full);
    if (mode == "letterbox") mode = newAspect >= oldAspect ? "height" : "width";
    int w = width_, h = height_, x = 0, y = 0;
    if (mode == "height") {
      w = int(float(height_) * oldAspect + 0.5f);
      x = (width_ - w) / 2;
    } else {
      h = int(float(width_) / oldAspect + 0.5f);
      y = (height_ - h) / 2;
    }
    // fit resizes the whole frame whatever the data window, and then sets the data window's origin
    // to the offset alone (not the format's origin plus it); where nothing needs resizing it copies
    // the input instead, which keeps the data window's size.
    if (w == full.width() && h == full.height()) return {x, y, x + data.width(), y + data.height()};
    return {x, y, x + w, y + h};
  }

  int width_ = 0, height_ = 0;
  std::string filter_, fit_;
  bool exact_ = false;
  graph::Layout layout_;
};

}  // namespace

graph::OpSpec reformatOp() {
  return {"reformat", "resized to a format through ImageBufAlgo (as oiiotool --resize / --fit)",
          {{"input", graph::InputArity::One, "the image"}},
          {{"width", graph::ParamType::Integer, nullptr, "the format's width in pixels", {}, 1, kMaxResolution},
           {"height", graph::ParamType::Integer, nullptr, "the format's height in pixels", {}, 1, kMaxResolution},
           {"fit", graph::ParamType::Choice, "distort",
            "distort: stretch; letterbox: all of it inside; width, height: fill that axis; fill: cover the format",
            {"distort", "letterbox", "width", "height", "fill"}},
           {"exact", graph::ParamType::Boolean, false,
            "fitted: resize by the exact ratio and centre to the sub-pixel (else whole pixels, sharper)"},
           {"filter", graph::ParamType::Choice, "default",
            "OpenImageIO filter; default: blackman-harris enlarging, lanczos3 otherwise (as OpenImageIO)", filterChoices()}},
          [] { return std::make_unique<Reformat>(); }};
}

}  // namespace prism::nodes
