#include "nodes/algorithm.h"

#include "nodes/geometry.h"
#include "nodes/pixel_op.h"

#include <cmath>

namespace prism::nodes {

oiio::Window windowOf(const Box& b) { return {b.x0, b.y0, b.width(), b.height()}; }
Box boxOf(const oiio::Window& w) { return {w.x, w.y, w.x + w.width, w.y + w.height}; }

Image runAlgorithm(graph::ComputeContext& ctx, oiio::Algorithm algorithm, const Image& in,
                   const std::vector<std::string>& channels, int alpha) {
  oiio::PixelsView view;
  view.data = windowOf(in.dataWindow());
  view.display = windowOf(in.displayWindow());
  view.alphaChannel = alpha;
  for (const auto& c : channels) {
    view.channels.push_back(c);
    view.planes.push_back(in.channel(c).data->data());
  }
  algorithm.threads = ctx.threads;
  oiio::WindowedPixels result;
  std::map<std::string, double> counters;
  std::string error;
  if (!oiio::api().runAlgorithm(algorithm, view, result, counters, error))
    ctx.fail("OpenImageIO's " + algorithm.name + ": " + error);
  if (result.data.width <= 0 || result.data.height <= 0)
    ctx.fail("OpenImageIO's " + algorithm.name + " left no pixels (data window " +
             describeBox(boxOf(result.data)) + ")");
  Image out(boxOf(result.data), boxOf(result.display));
  out.camera = in.camera;
  out.attributes = in.attributes;
  for (size_t c = 0; c < channels.size() && c < result.planes.size(); ++c)
    out.addChannel(channels[c], std::move(result.planes[c]));
  for (const auto& [k, v] : counters) ctx.counters[k] += v;
  return out;
}

const std::vector<std::string>& filterChoices() {
  static const std::vector<std::string> kChoices = {
      "default",   "box",     "triangle", "gaussian", "sharp-gaussian", "catmull-rom", "blackman-harris",
      "sinc",      "lanczos3", "radial-lanczos3", "nuke-lanczos6", "mitchell", "bspline", "disk",
      "cubic",     "keys",    "simon",    "rifman"};
  return kChoices;
}

std::vector<std::string> inLayoutOrder(const std::vector<std::string>& layout, const graph::ChannelSet& demanded) {
  std::vector<std::string> out;
  for (const auto& c : layout)
    if (demanded.count(c)) out.push_back(c);
  return out;
}

graph::Layout ChannelwiseOp::layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) {
  if (in[0].channels.empty()) ctx.failInput(0, "has no channels");
  // OpenImageIO filters into the input's data window and keeps its display window.
  layout_ = in[0];
  channels_ = in[0].channels;
  return layout_;
}

std::optional<int> ChannelwiseOp::filterRows(int reach) const {
  if (layout_.data.y0 < layout_.display.y0 || layout_.data.y1 > layout_.display.y1) return std::nullopt;
  return reach;
}

std::vector<graph::ChannelSet> ChannelwiseOp::needs(const graph::ChannelSet& demanded,
                                                    const std::vector<graph::Layout>& in) const {
  graph::ChannelSet need;
  for (const auto& c : in[0].channels)
    if (demanded.count(c)) need.insert(c);
  return {need};
}

Image ChannelwiseOp::compute(graph::ComputeContext& ctx, const std::vector<Image>& in,
                             const graph::ChannelSet& demanded) {
  const auto channels = inLayoutOrder(channels_, demanded);
  ctx.counters["channels_filtered"] = double(channels.size());
  if (channels.empty()) return Image(in[0].dataWindow(), in[0].displayWindow());
  Image out = runAlgorithm(ctx, algorithm(), in[0], channels);
  graph::Layout promised = layout_;
  if (ctx.rows) promised.data = in[0].dataWindow();  // a band: filtered into the rows it was given
  checkPromisedWindows(ctx, out, promised);
  return out;
}

std::pair<double, double> sizeParam(graph::NodeContext& ctx, const std::string& param, bool integers, double min,
                                    double max) {
  const auto v = ctx.numbers(param);
  if (v.size() != 1 && v.size() != 2)
    ctx.fail(param, "expected one number or [width, height], got " + std::to_string(v.size()) + " numbers");
  for (double x : v) {
    if (integers && x != std::floor(x))
      ctx.fail(param, "expected whole numbers of pixels, got " + nlohmann::json(x).dump());
    if (x < min || x > max)
      ctx.fail(param, "expected sizes within [" + nlohmann::json(min).dump() + ", " + nlohmann::json(max).dump() +
                          "], got " + nlohmann::json(x).dump());
  }
  return {v[0], v.size() == 2 ? v[1] : v[0]};
}

void checkPromisedWindows(graph::ComputeContext& ctx, const Image& result, const graph::Layout& promised) {
  if (result.dataWindow() == promised.data && result.displayWindow() == promised.display) return;
  ctx.fail("internal error: the result has data window " + describeBox(result.dataWindow()) + " and display window " +
           describeBox(result.displayWindow()) + " where the graph was validated for data window " +
           describeBox(promised.data) + " and display window " + describeBox(promised.display) +
           " (please report this)");
}

}  // namespace prism::nodes
