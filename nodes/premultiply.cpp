// premultiply and unpremultiply: each layer's colour channels multiplied by (divided by) that
// layer's alpha, as oiiotool --premult / --unpremult (ImageBufAlgo::premult / unpremult; unpremult
// leaves pixels whose alpha is 0 as they are). The alpha is the channel named by `alpha` in the same
// layer (beauty A, diffuse.A); it and a Z channel are left as they are, as OpenImageIO leaves its
// alpha and depth channels. Layers without that alpha pass through. One file for both ops: they
// differ in the algorithm's name alone.
#include "nodes/algorithm.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/json_reader.h"

namespace prism::nodes {

namespace {

class Premultiply : public graph::Op {
 public:
  explicit Premultiply(std::string algorithm) : algorithm_(std::move(algorithm)) {}
  void configure(graph::NodeContext& ctx) override {
    alpha_ = ctx.string("alpha");
    if (alpha_.empty() || alpha_.find('.') != std::string::npos)
      ctx.fail("alpha", "expected a channel name within a layer such as \"A\", got \"" + clipInput(alpha_) + "\"");
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    layout_ = in[0];
    bool any = false;
    for (const auto& l : layout_.layers()) any = any || layout_.has(joinChannelName(l, alpha_));
    if (!any)
      ctx.fail("alpha", "no layer of " + ctx.inputLabel(0) + " has a channel '" + alpha_ + "' (it has " +
                            describeChannels(layout_.channels) + ")");
    return layout_;
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>&) const override {
    graph::ChannelSet need;
    for (const auto& c : layout_.channels) {
      if (!demanded.count(c)) continue;
      need.insert(c);
      if (scaled(c)) need.insert(alphaOf(c));
    }
    return {need};
  }
  // Pixel by pixel through OpenImageIO: a band is computed over the rows it is given.
  std::optional<int> rowMargin() const override { return 0; }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& src = in[0];
    std::map<std::string, ChannelData> done;
    for (const auto& layer : layout_.layers()) {
      std::vector<std::string> channels;
      for (const auto& c : layout_.channels)
        if (demanded.count(c) && scaled(c) && splitChannelName(c).first == layer) channels.push_back(c);
      if (channels.empty()) continue;
      channels.push_back(joinChannelName(layer, alpha_));
      oiio::Algorithm a;
      a.name = algorithm_;
      Image result = runAlgorithm(ctx, a, src, channels, int(channels.size()) - 1);
      for (size_t k = 0; k + 1 < channels.size(); ++k) done[channels[k]] = result.channel(channels[k]).data;
      ctx.counters["channels_scaled"] += double(channels.size() - 1);
    }
    Image out(src.dataWindow(), src.displayWindow());
    out.camera = src.camera;
    out.attributes = src.attributes;
    for (const auto& c : layout_.channels) {
      if (!demanded.count(c)) continue;
      auto it = done.find(c);
      out.addChannel(c, it != done.end() ? it->second : src.channel(c).data);
    }
    return out;
  }

 private:
  std::string alphaOf(const std::string& channel) const {
    return joinChannelName(splitChannelName(channel).first, alpha_);
  }
  // Whether the channel is one the alpha scales: its layer has the alpha, and it is neither the
  // alpha nor depth.
  bool scaled(const std::string& channel) const {
    const std::string name = splitChannelName(channel).second;
    return name != alpha_ && name != "Z" && layout_.has(alphaOf(channel));
  }

  std::string algorithm_, alpha_;
  graph::Layout layout_;
};

std::vector<graph::ParamSpec> params() {
  return {{"alpha", graph::ParamType::String, "A", "the alpha channel's name within each layer (A: beauty A, diffuse.A)"}};
}

}  // namespace

graph::OpSpec premultiplyOp() {
  return {"premultiply", "each layer's colour times that layer's alpha (as oiiotool --premult)",
          {{"input", graph::InputArity::One, "the image; layers without the alpha pass through"}},
          params(),
          [] { return std::make_unique<Premultiply>("premult"); },
          "rows"};
}

graph::OpSpec unpremultiplyOp() {
  return {"unpremultiply", "each layer's colour divided by that layer's alpha, where it is not 0 (as oiiotool --unpremult)",
          {{"input", graph::InputArity::One, "the image; layers without the alpha pass through"}},
          params(),
          [] { return std::make_unique<Premultiply>("unpremult"); },
          "rows"};
}

}  // namespace prism::nodes
