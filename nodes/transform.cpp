// transform: scale, rotate and translate through ImageBufAlgo::warp with one 3x3 matrix, so the
// image is filtered once. Points map as p' = (p - pivot)·scale, rotated by `rotate` degrees
// (clockwise on screen: y points down, as oiiotool --rotate), + pivot + translate. The pivot is the
// display window's centre unless given. The data and display windows are kept; what the input's
// data window does not cover comes in black. The matrix is built with the Imath calls of
// ImageBufAlgo::rotate, so a rotation alone equals oiiotool --rotate.
#include "nodes/algorithm.h"
#include "nodes/geometry.h"
#include "nodes/nodes.h"

#include <Imath/ImathMatrix.h>

#include <cmath>

namespace prism::nodes {

namespace {

class Transform : public WindowOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    const auto t = ctx.numbers("translate");
    const auto s = ctx.numbers("scale");
    if (t.size() > 2) ctx.fail("translate", "expected one number or [x, y], got " + std::to_string(t.size()) + " numbers");
    if (s.size() > 2) ctx.fail("scale", "expected one number or [x, y], got " + std::to_string(s.size()) + " numbers");
    translate_ = {float(t[0]), float(t.size() == 2 ? t[1] : t[0])};
    scale_ = {float(s[0]), float(s.size() == 2 ? s[1] : s[0])};
    if (scale_.x == 0 || scale_.y == 0) ctx.fail("scale", "expected a non-zero scale: the matrix must be invertible");
    rotate_ = float(ctx.number("rotate"));
    pivotX_ = ctx.optionalNumber("pivot_x");
    pivotY_ = ctx.optionalNumber("pivot_y");
    filter_ = filterName(ctx.string("filter"));
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    if (in[0].channels.empty()) ctx.failInput(0, "has no channels");
    // warp without recompute_roi fills the input's data window in its display window, so content
    // moved outside the data window is cut there, as oiiotool --rotate without :recompute_roi=1.
    layout_ = in[0];
    return layout_;
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& src = in[0];
    const Box& full = src.displayWindow();
    // As ImageBufAlgo::rotate's centre, in float.
    const float px = pivotX_ ? float(*pivotX_) : 0.5f * float(full.x0 + full.x1);
    const float py = pivotY_ ? float(*pivotY_) : 0.5f * float(full.y0 + full.y1);
    Imath::M33f M;
    M.translate(Imath::V2f(-px, -py));
    M *= Imath::M33f().setScale(scale_);
    M.rotate(rotate_ * float(M_PI / 180.0));
    M *= Imath::M33f().translate(Imath::V2f(px, py));
    M *= Imath::M33f().translate(translate_);
    oiio::Algorithm a;
    a.name = "warp";
    a.strings["filter"] = filter_;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a.matrix.push_back(M[r][c]);
    Image out = runAlgorithm(ctx, a, src, inLayoutOrder(layout_.channels, demanded));
    checkPromisedWindows(ctx, out, layout_);
    return out;
  }

 private:
  Imath::V2f translate_{0, 0}, scale_{1, 1};
  float rotate_ = 0;
  std::optional<double> pivotX_, pivotY_;
  std::string filter_;
  graph::Layout layout_;
};

}  // namespace

graph::OpSpec transformOp() {
  return {"transform", "scale, rotate and translate in one filtered warp (ImageBufAlgo::warp; as oiiotool --rotate)",
          {{"input", graph::InputArity::One, "the image"}},
          {{"translate", graph::ParamType::Numbers, 0.0, "[x, y] in pixels (y down), or one number for both"},
           {"rotate", graph::ParamType::Number, 0.0, "degrees, clockwise on screen (as oiiotool --rotate)"},
           {"scale", graph::ParamType::Numbers, 1.0, "[x, y] factors about the pivot, or one number for both"},
           {"pivot_x", graph::ParamType::OptionalNumber, nullptr, "the pivot's x; unset: the display window's centre"},
           {"pivot_y", graph::ParamType::OptionalNumber, nullptr, "the pivot's y; unset: the display window's centre"},
           {"filter", graph::ParamType::Choice, "default", "OpenImageIO filter; default: lanczos3 (as OpenImageIO's warp)",
            filterChoices()}},
          [] { return std::make_unique<Transform>(); }};
}

}  // namespace prism::nodes
