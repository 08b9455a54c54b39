// cryptomatte: an antialiased matte of named objects or materials, as Nuke's Cryptomatte node
// keys one: per pixel, the coverage of every rank whose id is one of the names, summed. From an id
// pass (Cycles' IndexOB or IndexMA, one channel) it keys ids instead, 1 or 0 per pixel: such a
// pass holds one sample's id, so its edges are not antialiased (docs/cryptomatte.md).
#include "core/cryptomatte.h"
#include "core/plane.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/json_reader.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <set>

namespace prism::nodes {

namespace {

class Cryptomatte : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    names_ = ctx.strings("names");
    const auto& ids = ctx.json("ids");
    if (!ids.is_array()) ctx.fail("ids", "expected an array of pass indices, got " + describeJson(ids));
    for (const auto& v : ids) {
      if (!v.is_number() || v.get<double>() != std::floor(v.get<double>()) || std::fabs(v.get<double>()) > 1e7)
        ctx.fail("ids", "expected whole numbers (pass indices), got " + describeJson(v));
      ids_.insert(v.get<float>());
    }
    if (names_.empty() == ids_.empty())
      ctx.fail("names", "give 'names' (for a Cryptomatte layer group) or 'ids' (for an id pass such as IndexOB), "
                        "one of them");
  }

  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    sameDisplay(ctx, in);
    const graph::Layout& source = in[0];
    ranks_ = cryptomatte::ranks(source.channels);
    const bool idPass = ranks_.empty() && source.channels.size() == 1;
    if (ranks_.empty() && !idPass)
      ctx.failInput(0, "has channels " + describeChannels(source.channels) +
                           ": expected a Cryptomatte layer group (node.ViewLayer.CryptoObject: 00.r 00.g 00.b 00.a ...) "
                           "or a 1-channel id pass (node.ViewLayer.IndexOB)");
    if (idPass && ids_.empty())
      ctx.fail("names", "input 'cryptomatte' is an id pass (" + describeChannels(source.channels) +
                            "), which has no names: give 'ids'");
    if (!idPass && !ids_.empty())
      ctx.fail("ids", "input 'cryptomatte' is a Cryptomatte layer group: give 'names', the manifest's names");
    idChannel_ = idPass ? source.channels[0] : "";
    graph::Layout out{source.data, source.display, {}};
    if (in.size() > 1) {
      image_ = in[1];
      for (const auto& c : image_.channels)
        if (c != "A") out.channels.push_back(c);
      out.data = dataUnion(in);
    }
    out.channels.push_back("A");
    data_ = out.data;
    channels_ = out.channels;
    return out;
  }

  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>& in) const override {
    std::vector<graph::ChannelSet> r(in.size());
    if (demanded.count("A")) {
      if (idChannel_.empty())
        for (const auto& rank : ranks_) r[0].insert({rank.id, rank.coverage});
      else
        r[0].insert(idChannel_);
    }
    if (in.size() > 1)
      for (const auto& c : demanded)
        if (c != "A") r[1].insert(c);
    return r;
  }

  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    Image out(data_, in[0].displayWindow());
    if (in.size() > 1) {
      const Image image = conformTo(in[1], data_);
      out.camera = image.camera;
      out.attributes = image.attributes;
      for (const auto& c : channels_)
        if (c != "A" && demanded.count(c)) out.addChannel(c, image.channel(c).data);
    }
    if (demanded.count("A")) out.addChannel("A", std::move(*matte(ctx, conformTo(in[0], data_))));
    return out;
  }

 private:
  std::shared_ptr<std::vector<float>> matte(graph::ComputeContext& ctx, const Image& source) const {
    const size_t n = size_t(data_.width()) * size_t(data_.height());
    auto plane = newPlane(n);
    float* a = plane->data();
    if (!idChannel_.empty()) {
      const float* id = source.channel(idChannel_).data->data();
      tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) a[i] = ids_.count(id[i]) ? 1.0f : 0.0f;
      });
      return plane;
    }
    const cryptomatte::Manifest m = cryptomatte::findManifest(source.attributes, ctx.where(), "input 'cryptomatte'");
    std::set<uint32_t> keyed;
    for (const auto& name : names_) keyed.insert(cryptomatte::idOfName(m, clipInput(name), ctx.where(), "parameter 'names'"));
    std::vector<std::pair<const float*, const float*>> ranks;
    for (const auto& r : ranks_)
      ranks.emplace_back(source.channel(r.id).data->data(), source.channel(r.coverage).data->data());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& r) {
      for (size_t i = r.begin(); i < r.end(); ++i) {
        float sum = 0.0f;
        for (const auto& [id, coverage] : ranks)
          if (keyed.count(cryptomatte::idBits(id[i])) && std::isfinite(coverage[i])) sum += coverage[i];
        a[i] = sum;
      }
    });
    return plane;
  }

  std::vector<std::string> names_;
  std::set<float> ids_;
  std::vector<cryptomatte::Rank> ranks_;
  std::string idChannel_;
  graph::Layout image_;
  Box data_;
  std::vector<std::string> channels_;
};

}  // namespace

graph::OpSpec cryptomatteOp() {
  return {"cryptomatte",
          "an antialiased matte (A) of named objects or materials from a Cryptomatte layer group, or of ids from an "
          "id pass (docs/cryptomatte.md)",
          {{"cryptomatte", graph::InputArity::One,
            "a Cryptomatte layer group (passes.ViewLayer.CryptoObject: its ranks and its manifest), or a 1-channel id "
            "pass (passes.ViewLayer.IndexOB)"},
           {"image", graph::InputArity::Optional, "passed through, its A replaced by the matte"}},
          {{"names", graph::ParamType::Strings, nlohmann::json::array(),
            "the manifest's names to key (objects or materials, by the group)"},
           {"ids", graph::ParamType::Json, nlohmann::json::array(), "the pass indices to key, for an id pass: [4, ...]"}},
          [] { return std::make_unique<Cryptomatte>(); }};
}

}  // namespace prism::nodes
