// shuffle: picks, renames and merges channels and layers without touching pixels (channel buffers
// are shared, never copied). Inputs are merged in order, each under the layer name given in
// `names`; `channels` then picks and renames: "out=in" or "in" to keep a name.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include <map>

namespace prism::nodes {

namespace {

class Shuffle : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    names_ = ctx.strings("names");
    for (const auto& entry : ctx.strings("channels")) {
      const auto eq = entry.find('=');
      std::string out = eq == std::string::npos ? entry : entry.substr(0, eq);
      std::string in = eq == std::string::npos ? entry : entry.substr(eq + 1);
      if (out.empty() || in.empty()) ctx.fail("channels", "expected \"out=in\" or \"in\", got \"" + entry + "\"");
      for (const auto& p : picks_)
        if (p.first == out) ctx.fail("channels", "output channel '" + out + "' is named twice");
      picks_.emplace_back(out, in);
    }
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    if (!names_.empty() && names_.size() != in.size())
      ctx.fail("names", "expected one layer name per input (" + std::to_string(in.size()) + "), got " +
                            std::to_string(names_.size()));
    sameDisplay(ctx, in);
    // Channels of one image share one grid: inputs of other data windows are conformed to the
    // union in compute (0 outside their own), the only copy shuffle ever makes.
    graph::Layout merged{dataUnion(in), in[0].display, {}};
    sources_.clear();
    for (size_t k = 0; k < in.size(); ++k)
      for (const auto& c : in[k].channels) {
        const std::string name = names_.empty() ? c : joinChannelName(names_[k], c);
        if (sources_.count(name))
          ctx.failInput(k, "channel '" + name + "' comes from " + ctx.inputLabel(sources_[name].first) +
                               " already; rename one with 'names'");
        sources_[name] = {k, c};
        merged.channels.push_back(name);
      }
    data_ = merged.data;
    display_ = merged.display;
    order_ = merged.channels;
    if (picks_.empty()) return merged;
    graph::Layout out{merged.data, merged.display, {}};
    std::map<std::string, std::pair<size_t, std::string>> picked;
    for (const auto& [o, i] : picks_) {
      auto it = sources_.find(i);
      if (it == sources_.end())
        ctx.fail("channels", "no channel '" + i + "' in the merged inputs (they have: " +
                                 describeChannels(merged.channels) + ")");
      picked[o] = it->second;
      out.channels.push_back(o);
    }
    sources_ = std::move(picked);
    order_ = out.channels;
    return out;
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded, const std::vector<graph::Layout>& in) const override {
    std::vector<graph::ChannelSet> result(in.size());
    for (const auto& c : demanded) {
      const auto& [k, ch] = sources_.at(c);
      result[k].insert(ch);
    }
    return result;
  }
  std::optional<int> rowMargin() const override { return 0; }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Box window = ctx.rows ? ctx.rows->of(data_) : data_;
    Image out(window, display_);
    std::map<size_t, Image> conformed;  // per input of another data window, its channels read
    for (const auto& name : order_)
      if (demanded.count(name)) {
        const auto& [k, ch] = sources_.at(name);
        const Image* src = &in[k];
        if (src->dataWindow() != window) {
          auto it = conformed.find(k);
          if (it == conformed.end()) it = conformed.emplace(k, conformTo(in[k], window)).first;
          src = &it->second;
        }
        out.addChannel(name, src->channel(ch).data);
        if (!out.camera) out.camera = in[k].camera;
        if (out.attributes.empty()) out.attributes = in[k].attributes;
      }
    return out;
  }

 private:
  Box data_, display_;
  std::vector<std::string> order_;
  std::vector<std::string> names_;
  std::vector<std::pair<std::string, std::string>> picks_;
  std::map<std::string, std::pair<size_t, std::string>> sources_;  // output channel -> (input, channel)
};

}  // namespace

graph::OpSpec shuffleOp() {
  return {"shuffle", "pick, rename and merge channels and layers (no pixel copies)",
          {{"inputs", graph::InputArity::Many, "images of one frame, merged in order"}},
          {{"names", graph::ParamType::Strings, nlohmann::json::array(),
            "layer name per input for its channels (\"\" keeps them as they are); empty: all as they are"},
           {"channels", graph::ParamType::Strings, nlohmann::json::array(),
            "channels to keep, \"out=in\" to rename (\"Y=depth.Z\"); empty: every merged channel"}},
          [] { return std::make_unique<Shuffle>(); },
          "rows"};
}

}  // namespace prism::nodes
