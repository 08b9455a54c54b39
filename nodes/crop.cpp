// crop: keeps the pixels inside a box given in display coordinates, as oiiotool --crop: the data
// window becomes the box's intersection with the input's data window and the display window is
// kept. prism never pads, so a box reaching past the data window gives the intersection where
// oiiotool gives the whole box with black around. With `cut`, as oiiotool --cut, the box becomes
// the frame: the display window is the box moved to the origin, and the pixels move with it.
#include "nodes/algorithm.h"
#include "nodes/geometry.h"
#include "nodes/nodes.h"

namespace prism::nodes {

namespace {

class Crop : public WindowOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    box_ = {ctx.integer("x"), ctx.integer("y"), 0, 0};
    box_.x1 = box_.x0 + ctx.integer("width");
    box_.y1 = box_.y0 + ctx.integer("height");
    cut_ = ctx.boolean("cut");
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    const Box keep = intersectionOf(box_, in[0].data);
    if (keep.empty())
      ctx.fail("x", "the box " + describeBox(box_) + " does not overlap " + ctx.inputLabel(0) +
                        "'s pixels (data window " + describeBox(in[0].data) + ")");
    layout_ = windows(keep, in[0].display);
    layout_.channels = in[0].channels;
    return layout_;
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& src = in[0];
    const Box keep = intersectionOf(box_, src.dataWindow());
    if (keep.empty()) ctx.fail("x", "the box " + describeBox(box_) + " does not overlap the input's pixels (" +
                                        describeBox(src.dataWindow()) + ")");
    oiio::Algorithm a;
    a.name = "crop";
    a.box = windowOf(keep);
    Image out = runAlgorithm(ctx, a, src, inLayoutOrder(layout_.channels, demanded));
    const graph::Layout w = windows(out.dataWindow(), out.displayWindow());
    if (cut_) {
      Image moved(w.data, w.display);
      moved.camera = out.camera;
      moved.attributes = out.attributes;
      for (const auto& c : out.channels()) moved.addChannel(c.name, c.data);
      out = std::move(moved);
    }
    checkPromisedWindows(ctx, out, layout_);
    return out;
  }

 private:
  // The output's windows for crop's data and display windows (as IBA::crop leaves them). oiiotool
  // --cut makes the box the new frame with its top left the origin, and the pixels move with it.
  graph::Layout windows(const Box& data, const Box& display) const {
    graph::Layout l;
    l.data = cut_ ? shifted(data, -box_.x0, -box_.y0) : data;
    l.display = cut_ ? Box{0, 0, box_.width(), box_.height()} : display;
    return l;
  }

  Box box_;
  bool cut_ = false;
  graph::Layout layout_;
};

}  // namespace

graph::OpSpec cropOp() {
  return {"crop", "the pixels inside a box (as oiiotool --crop; with cut, as --cut)",
          {{"input", graph::InputArity::One, "the image"}},
          {{"x", graph::ParamType::Integer, 0, "the box's left edge, display coordinates (x right)", {}, -kMaxResolution,
            kMaxResolution},
           {"y", graph::ParamType::Integer, 0, "the box's top edge, display coordinates (y down)", {}, -kMaxResolution,
            kMaxResolution},
           {"width", graph::ParamType::Integer, nullptr, "the box's width in pixels", {}, 1, kMaxResolution},
           {"height", graph::ParamType::Integer, nullptr, "the box's height in pixels", {}, 1, kMaxResolution},
           {"cut", graph::ParamType::Boolean, false,
            "false: keep the display window; true: the box becomes the display window, moved to the origin"}},
          [] { return std::make_unique<Crop>(); }};
}

}  // namespace prism::nodes
