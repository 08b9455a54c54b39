// light_mix: rebalances a render's light groups. Each diffuse_<light> / specular_<light> pass is
// what that light alone delivered, shadows included, and a light's contribution is linear in its
// intensity and colour: scaling the passes is exactly a re-render with the scaled light. One node
// with {"lights": {"key": {"intensity": 2, "color": [1, 0.8, 0.6]}}} rather than a graph of
// multiply and add nodes: the artist names lights, not layers, and the totals and the beauty stay
// consistent without wiring (see docs/relight.md).
#include "core/error.h"
#include "core/json_reader.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include <map>

namespace prism::nodes {

namespace {

struct Gain {
  glm::vec3 rgb{1.0f};
};

class LightMix : public PixelOp {
 public:
  void configure(graph::NodeContext& ctx) override {
    const auto& lights = ctx.json("lights");
    if (!lights.is_object())
      ctx.fail("lights", "expected {\"light name\": {\"intensity\": k, \"color\": [r, g, b]}, ...}, got " +
                             describeJson(lights));
    for (auto it = lights.begin(); it != lights.end(); ++it) {
      JsonReader r(it.value(), ctx.where(), "parameter 'lights'." + it.key());
      const float k = float(r.nonNegative("intensity", 1.0));
      glm::vec3 c = r.colour("color", glm::vec3(1.0f));
      if (c.x < 0 || c.y < 0 || c.z < 0) r.fail("color", "expected non-negative components");
      r.finish();
      gains_[it.key()].rgb = k * c;
    }
  }

  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    const graph::Layout& src = in[0];
    auto has = [&](const std::string& c) { return src.has(c); };
    // A light is any diffuse_<name> or specular_<name> layer; the unshadowed passes are not lights.
    names_.clear();
    for (const auto& layer : src.layers())
      for (const char* prefix : {"diffuse_", "specular_"}) {
        const std::string p = prefix;
        if (layer.rfind(p, 0) != 0) continue;
        const std::string name = layer.substr(p.size());
        if (name.empty() || name == "unshadowed") continue;
        if (std::find(names_.begin(), names_.end(), name) == names_.end()) names_.push_back(name);
      }
    if (names_.empty())
      ctx.failInput(0, "has no per-light passes (diffuse_<light>, specular_<light>); its layers: " +
                           describeChannels(src.layers()) + ". Give the whole render (\"passes\"), not one layer");
    for (const auto& [name, gain] : gains_)
      if (std::find(names_.begin(), names_.end(), name) == names_.end()) {
        std::string list;
        for (const auto& n : names_) list += (list.empty() ? "" : ", ") + n;
        ctx.fail("lights", "no light '" + name + "' in the passes (they have: " + list + ")");
      }
    // Output channel -> terms (input channel, weight). Built once here; plan() only selects.
    terms_.clear();
    std::vector<std::string> order;
    auto term = [&](const std::string& out, const std::string& inCh, float w) {
      if (!terms_.count(out)) order.push_back(out);
      terms_[out];
      if (w != 0.0f) terms_[out].push_back({inCh, w});
    };
    const char* rgb[] = {"R", "G", "B"};
    const bool beauty = has("R") && has("G") && has("B");
    for (int c = 0; c < 3; ++c)
      if (beauty) term(rgb[c], rgb[c], 1.0f);
    if (beauty && has("A")) term("A", "A", 1.0f);
    for (const char* kind : {"diffuse", "specular"})
      for (int c = 0; c < 3; ++c) {
        bool any = false;
        for (const auto& n : names_) any = any || has(std::string(kind) + "_" + n + "." + rgb[c]);
        if (!any) continue;
        const std::string total = std::string(kind) + "." + rgb[c];
        for (const auto& n : names_) {
          const std::string ch = std::string(kind) + "_" + n + "." + rgb[c];
          if (!has(ch)) continue;
          const float w = gain(n)[c];
          term(total, ch, w);
          if (beauty) term(rgb[c], ch, w - 1.0f);
        }
      }
    for (const auto& n : names_)
      for (const char* kind : {"diffuse", "specular"})
        for (int c = 0; c < 3; ++c) {
          const std::string ch = std::string(kind) + "_" + n + "." + rgb[c];
          if (has(ch)) term(ch, ch, gain(n)[c]);
        }
    // Layout order: beauty, diffuse, specular, then the per-light layers.
    graph::Layout out{src.data, src.display, order};
    return out;
  }

  graph::PixelPlan plan(const std::vector<graph::Layout>&, const std::vector<std::string>& out) const override {
    graph::PixelPlan p;
    std::vector<std::string> reads;
    std::map<std::string, size_t> index;
    std::vector<std::vector<std::pair<size_t, float>>> terms;
    for (const auto& o : out) {
      std::vector<std::pair<size_t, float>> t;
      for (const auto& [ch, w] : terms_.at(o)) {
        auto it = index.find(ch);
        if (it == index.end()) {
          it = index.emplace(ch, reads.size()).first;
          reads.push_back(ch);
        }
        t.emplace_back(it->second, w);
      }
      terms.push_back(std::move(t));
    }
    p.reads = {reads};
    p.kernel = [terms](const float* const* in, float* const* o, size_t n) {
      for (size_t c = 0; c < terms.size(); ++c) {
        float* d = o[c];
        const auto& t = terms[c];
        if (t.empty()) {
          std::fill(d, d + n, 0.0f);
          continue;
        }
        const float* s0 = in[t[0].first];
        const float w0 = t[0].second;
        if (w0 == 1.0f) std::copy(s0, s0 + n, d);
        else
          for (size_t i = 0; i < n; ++i) d[i] = w0 * s0[i];
        for (size_t k = 1; k < t.size(); ++k) {
          const float* s = in[t[k].first];
          const float w = t[k].second;
          for (size_t i = 0; i < n; ++i) d[i] += w * s[i];
        }
      }
    };
    return p;
  }

 private:
  glm::vec3 gain(const std::string& name) const {
    auto it = gains_.find(name);
    return it == gains_.end() ? glm::vec3(1.0f) : it->second.rgb;
  }
  std::map<std::string, Gain> gains_;
  std::vector<std::string> names_;
  std::map<std::string, std::vector<std::pair<std::string, float>>> terms_;
};

}  // namespace

graph::OpSpec lightMixOp() {
  return {"light_mix", "rebalances per-light passes: intensity and colour per light, exact, shadows included",
          {{"passes", graph::InputArity::One,
            "a render with diffuse_<light> / specular_<light> layers (and optionally its beauty)"}},
          {{"lights", graph::ParamType::Json, nlohmann::json::object(),
            "{\"light\": {\"intensity\": k, \"color\": [r, g, b]}}: multipliers; lights not named keep 1"}},
          [] { return std::make_unique<LightMix>(); }};
}

}  // namespace prism::nodes
