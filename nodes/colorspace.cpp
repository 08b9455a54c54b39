// colorspace: R G B of every layer from one OpenColorIO colour space to another (names from the
// config in use, $OCIO or the shipped one). A conversion mixes R, G and B, so a layer is converted
// whole even when only one of its channels is read downstream.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/color.h"
#include "core/error.h"

#include <map>

namespace prism::nodes {

namespace {

class Colorspace : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    from_ = ctx.string("from");
    to_ = ctx.string("to");
    for (const char* p : {"from", "to"}) {
      float probe[3] = {0.18f, 0.18f, 0.18f};
      try {
        const std::string& name = p == std::string("from") ? from_ : to_;
        convertColorSpace(probe, 1, name, name);
      } catch (const Error& e) {
        ctx.fail(p, e.what());
      }
    }
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    for (const auto& layer : in[0].layers())
      for (const char* c : {"R", "G", "B"})
        if (!in[0].has(joinChannelName(layer, c)))
          ctx.failInput(0, "layer '" + (layer.empty() ? std::string("beauty") : layer) +
                               "' has no channel " + c + "; colorspace converts R G B triples");
    return in[0];
  }
  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    // For each output channel: the layer's triple it comes from and which of R G B it is;
    // non-colour channels (A) are copied.
    std::vector<std::string> reads;
    std::map<std::string, size_t> tripleOf;
    struct Slot { long triple; int component; size_t source; };
    std::vector<Slot> slots;
    for (const auto& c : out) {
      auto [layer, ch] = splitChannelName(c);
      const int k = ch == "R" ? 0 : ch == "G" ? 1 : ch == "B" ? 2 : -1;
      if (k < 0) {
        slots.push_back({-1, -1, reads.size()});
        reads.push_back(c);
        continue;
      }
      auto it = tripleOf.find(layer);
      if (it == tripleOf.end()) {
        it = tripleOf.emplace(layer, reads.size()).first;
        for (const char* x : {"R", "G", "B"}) reads.push_back(joinChannelName(layer, x));
      }
      slots.push_back({long(it->second), k, 0});
    }
    graph::PixelPlan p;
    p.reads = {reads};
    std::vector<size_t> triples;
    for (const auto& [l, t] : tripleOf) triples.push_back(t);
    p.kernel = [slots, triples, from = from_, to = to_](const float* const* in, float* const* o, size_t n) {
      std::vector<float> rgb(n * 3);
      for (size_t t : triples) {
        for (size_t i = 0; i < n; ++i)
          for (int k = 0; k < 3; ++k) rgb[i * 3 + k] = in[t + k][i];
        convertColorSpace(rgb.data(), n, from, to);
        for (size_t s = 0; s < slots.size(); ++s)
          if (slots[s].triple == long(t))
            for (size_t i = 0; i < n; ++i) o[s][i] = rgb[i * 3 + slots[s].component];
      }
      for (size_t s = 0; s < slots.size(); ++s)
        if (slots[s].triple < 0)
          for (size_t i = 0; i < n; ++i) o[s][i] = in[slots[s].source][i];
    };
    return p;
  }

 private:
  std::string from_, to_;
};

}  // namespace

graph::OpSpec colorspaceOp() {
  return {"colorspace", "R G B of every layer converted between two OpenColorIO colour spaces",
          {{"input", graph::InputArity::One, "the image; every layer needs R G B"}},
          {{"from", graph::ParamType::String, nullptr, "source colour space name in the OCIO config"},
           {"to", graph::ParamType::String, nullptr, "destination colour space name"}},
          [] { return std::make_unique<Colorspace>(); }};
}

}  // namespace prism::nodes
