// constant: an image of one value per channel. Its size comes from width and height, or from the
// optional `like` input (then width and height must be 0), which saves repeating a render's size.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/camera.h"
#include "core/json_reader.h"

#include <set>

namespace prism::nodes {

namespace {

class Constant : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    width_ = ctx.integer("width");
    height_ = ctx.integer("height");
    channels_ = ctx.strings("channels");
    values_ = ctx.numbers("value");
    if (channels_.empty()) ctx.fail("channels", "expected at least one channel name");
    // Checked here, where the message can name the graph and the node: a repeated name used to
    // fail in compute() as "channel 'R' exists already", naming neither.
    std::set<std::string> seen;
    for (const auto& c : channels_) {
      if (c.empty() || c.front() == '.' || c.back() == '.')
        ctx.fail("channels", "expected channel names such as \"R\" or \"layer.R\", got \"" + clipInput(c) + "\"");
      if (!seen.insert(c).second)
        ctx.fail("channels", "expected each channel name once, got \"" + clipInput(c) + "\" twice");
    }
    if (values_.size() != 1 && values_.size() != channels_.size())
      ctx.fail("value", "expected one number or one per channel (" + std::to_string(channels_.size()) + "), got " +
                            std::to_string(values_.size()));
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    if (!in.empty()) {
      if (width_ || height_) ctx.fail("width", "give either width and height or a 'like' input, not both");
      // A constant fills a frame: the like input's display window, whatever its data window.
      frame_ = in[0].display;
      return {frame_, frame_, channels_};
    } else if (width_ <= 0 || height_ <= 0) {
      ctx.fail(width_ <= 0 ? "width" : "height", "expected a positive size (or a 'like' input), got " +
                                                     std::to_string(width_) + "x" + std::to_string(height_));
    }
    frame_ = Box{0, 0, width_, height_};
    return {frame_, frame_, channels_};
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet&, const std::vector<graph::Layout>& in) const override {
    return std::vector<graph::ChannelSet>(in.size());  // only the size of `like` matters
  }
  std::optional<int> rowMargin() const override { return 0; }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>&, const graph::ChannelSet& demanded) override {
    Image out(ctx.rows ? ctx.rows->of(frame_) : frame_, frame_);
    for (size_t c = 0; c < channels_.size(); ++c)
      if (demanded.count(channels_[c]))
        out.addChannel(channels_[c], std::vector<float>(out.pixelCount(), float(values_.size() == 1 ? values_[0] : values_[c])));
    return out;
  }

 private:
  int width_ = 0, height_ = 0;
  Box frame_;
  std::vector<std::string> channels_;
  std::vector<double> values_;
};

}  // namespace

graph::OpSpec constantOp() {
  return {"constant", "one value per channel everywhere",
          {{"like", graph::InputArity::Optional, "optional: take the size of this image"}},
          {{"width", graph::ParamType::Integer, 0, "width in pixels (0 with a 'like' input)", {}, 0,
            kMaxResolution},
           {"height", graph::ParamType::Integer, 0, "height in pixels (0 with a 'like' input)", {}, 0,
            kMaxResolution},
           {"channels", graph::ParamType::Strings, {"R", "G", "B"}, "channel names, layer.channel for a layer"},
           {"value", graph::ParamType::Numbers, 0.0, "one value for all channels or one per channel"}},
          [] { return std::make_unique<Constant>(); },
          "rows"};
}

}  // namespace prism::nodes
