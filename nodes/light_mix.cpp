// light_mix: rebalances a render's light groups. Each diffuse_<light> / specular_<light> pass is
// what that light alone delivered, shadows included, and a light's contribution is linear in its
// intensity and colour: scaling the passes is exactly a re-render with the scaled light. One node
// with {"lights": {"key": {"intensity": 2, "color": [1, 0.8, 0.6]}}} rather than a graph of
// multiply and add nodes: the artist names lights, not layers, and the totals and the beauty stay
// consistent without wiring (see docs/relight.md).
#include "core/error.h"
#include "core/json_reader.h"
#include "core/lights.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <map>

namespace prism::nodes {

namespace {

struct Gain {
  glm::vec3 rgb{1.0f};
};

// A Blender AREA light as a remix needs it: its power and colour, which its group scales with,
// and the geometry that must not have changed (a moved or reshaped area light is a relight). prism
// does not shade area lights yet (issue 27), but a group's pixels are linear in the light's power
// and colour whatever its shape, so a remix of one is exact.
struct AreaLight {
  double energy = 0;
  glm::vec3 colour{1.0f};
  std::vector<double> geometry;  // location, rotation, size, size_y, spread: compared, not used
  std::string shape;
};

bool isBlenderArea(const nlohmann::json& light) {
  const auto b = light.find("blender");
  return b != light.end() && b->is_object() && b->value("type", std::string()) == "AREA";
}

AreaLight parseBlenderArea(JsonReader r) {
  AreaLight a;
  r.choice("type", {"AREA"});
  const glm::vec3 location = r.point("location"), rotation = r.vec3("rotation_euler_deg", glm::vec3(0.0f));
  a.geometry = {location.x, location.y, location.z, rotation.x, rotation.y, rotation.z};
  a.shape = r.choice("shape", {"SQUARE", "RECTANGLE", "DISK", "ELLIPSE"}, "SQUARE");
  const double size = r.number("size", 0.25, 0.0, 1e6, "a size in metres above 0");
  if (!(size > 0)) r.fail("size", "expected a size in metres above 0, got 0 (a light of no area emits nothing)");
  a.geometry.push_back(size);
  // SQUARE and DISK are one size across; Blender keeps size_y for them too, unused.
  const double sizeY = r.number("size_y", size, 0.0, 1e6, "a size in metres above 0");
  if ((a.shape == "RECTANGLE" || a.shape == "ELLIPSE") && !(sizeY > 0))
    r.fail("size_y", "expected a size in metres above 0 for a " + a.shape + ", got 0");
  a.geometry.push_back(a.shape == "RECTANGLE" || a.shape == "ELLIPSE" ? sizeY : size);
  // Blender keeps the spread in radians as a float: 180 degrees comes back as 180.000005.
  const double spread = r.number("spread_deg", 180.0, 0.0, 180.001, "a spread in (0, 180] degrees");
  if (!(spread > 0)) r.fail("spread_deg", "expected a spread in (0, 180] degrees, got 0");
  a.geometry.push_back(std::min(spread, 180.0));
  a.colour = r.colour("color", glm::vec3(1.0f));
  a.energy = r.nonNegative("energy");
  // What Blender records beside them, read and unused here.
  for (const char* key : {"direction", "light_to_world", "shadow_soft_size"})
    if (r.has(key)) r.raw(key);
  r.finish();
  return a;
}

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
    const nlohmann::json before = byName(ctx, "lights_before"), after = byName(ctx, "lights_after");
    if (before.empty() && after.empty()) return;
    if (!lights.empty())
      ctx.fail("lights", "give either 'lights' (multipliers) or 'lights_before' and 'lights_after', not both");
    gainsParam_ = "lights_before";
    gainsFromLights(ctx, before, after);
  }

  // A lights parameter in either form every op takes, as {"name": light} with each light's name
  // filled in and Blender's own keys wrapped (core/lights.h): relight's array pastes here unchanged.
  static nlohmann::json byName(graph::NodeContext& ctx, const char* param) {
    const auto& given = ctx.json(param);
    if (!given.is_array() && !given.is_object())
      ctx.fail(param, "expected {\"light name\": light, ...} or [{\"name\": ..., light}, ...] (a light as a scene "
                      "gives it, {\"blender\": {...}}, or Blender's own keys), got " + describeJson(given));
    nlohmann::json out = nlohmann::json::object();
    const std::string path = std::string("parameter '") + param + "'";
    for (auto& e : lightEntries(given, ctx.where(), path)) {
      const auto name = e.light.find("name");
      if (name == e.light.end() || !name->is_string())
        ctx.fail(param, e.path.substr(path.size()) + ": expected a \"name\" (the light group's), got " +
                            (name == e.light.end() ? std::string("none") : describeJson(*name)));
      const std::string n = name->get<std::string>();
      if (out.contains(n)) ctx.fail(param, "two lights are named \"" + clipInput(n) + "\"");
      out[n] = std::move(e.light);
    }
    return out;
  }

  // The gains that turn the lights as they were rendered into the lights as they should be, each
  // given as a scene or relight node gives lights ({"blender": {...}} pasted from Blender too).
  // A light group scales only with its light's power and colour: a light that moved or changed
  // its cone is refused, since that is a relight, not a remix.
  void gainsFromLights(graph::NodeContext& ctx, const nlohmann::json& before, const nlohmann::json& after) {
    for (const auto& [param, v] : {std::pair{"lights_before", &before}, std::pair{"lights_after", &after}})
      if (!v->is_object() || v->empty())
        ctx.fail(param, "expected {\"light name\": light, ...} (a light as a scene gives it, or {\"blender\": {...}}), got " +
                            describeJson(*v));
    const auto parse = [&](const nlohmann::json& set, const char* param, const std::string& name) {
      JsonReader r(set.at(name), ctx.where(), std::string("parameter '") + param + "'." + name);
      return parseLight(r, 0);
    };
    for (auto it = after.begin(); it != after.end(); ++it)
      if (!before.contains(it.key()))
        ctx.fail("lights_after", "light '" + it.key() + "' is not in lights_before (a remix rescales the lights that were rendered)");
    for (auto it = before.begin(); it != before.end(); ++it) {
      const std::string& name = it.key();
      if (!after.contains(name)) ctx.fail("lights_after", "light '" + name + "' of lights_before is missing");
      if (isBlenderArea(before.at(name)) || isBlenderArea(after.at(name))) {
        gainsFromAreaLights(ctx, before, after, name);
        continue;
      }
      const Light was = parse(before, "lights_before", name), now = parse(after, "lights_after", name);
      const auto moved = [](const glm::vec3& a, const glm::vec3& b) {
        return glm::length(a - b) > 1e-5f * std::max(1.0f, glm::length(a));
      };
      std::string changed;
      if (was.type != now.type) changed = "its type";
      else if (moved(was.from, now.from)) changed = "its position";
      else if (was.type != LightType::Point && was.type != LightType::Ambient &&
               moved(glm::normalize(was.to - was.from), glm::normalize(now.to - now.from)))
        changed = "its direction";
      else if (was.type == LightType::Spot &&
               (std::fabs(was.cosOutside - now.cosOutside) > 1e-6f || std::fabs(was.cosInside - now.cosInside) > 1e-6f))
        changed = "its cone";
      else if (std::fabs(was.radius - now.radius) > 1e-6f || std::fabs(was.angularRadius - now.angularRadius) > 1e-6f)
        changed = "its size";
      else if (was.radius > 0 && was.shape != now.shape)  // a disc lights by d²/(d²+r²) of a sphere
        changed = "its shape";
      if (!changed.empty())
        ctx.fail("lights_after", "light '" + name + "' changed " + changed +
                                     ": light_mix only rescales a light's power and color; moving or reshaping it is a relight");
      glm::vec3 gain;
      for (int c = 0; c < 3; ++c) {
        const float a = was.intensity * was.colour[c], b = now.intensity * now.colour[c];
        if (a > 0) gain[c] = b / a;
        else if (b > 0)
          ctx.fail("lights_after", "light '" + name + "' was rendered black in a channel it now lights: its group " +
                                       "holds nothing to scale there");
        else gain[c] = 0;
      }
      gains_[name].rgb = gain;
    }
  }

  void gainsFromAreaLights(graph::NodeContext& ctx, const nlohmann::json& before, const nlohmann::json& after,
                           const std::string& name) {
    const auto parse = [&](const nlohmann::json& set, const char* param) {
      if (!isBlenderArea(set.at(name)))
        ctx.fail("lights_after", "light '" + name + "' changed its type: light_mix only rescales a light's power and color");
      JsonReader r(set.at(name).at("blender"), ctx.where(), std::string("parameter '") + param + "'." + name + ".blender");
      return parseBlenderArea(r);
    };
    const AreaLight was = parse(before, "lights_before"), now = parse(after, "lights_after");
    bool same = was.shape == now.shape;
    for (size_t i = 0; i < was.geometry.size(); ++i)
      same = same && std::fabs(was.geometry[i] - now.geometry[i]) <= 1e-5 * std::max(1.0, std::fabs(was.geometry[i]));
    if (!same)
      ctx.fail("lights_after", "light '" + name + "' moved or changed its shape, size or spread: light_mix only "
                               "rescales a light's power and color; moving or reshaping it is a relight");
    glm::vec3 gain;
    for (int c = 0; c < 3; ++c) {
      const double a = was.energy * was.colour[c], b = now.energy * now.colour[c];
      if (a > 0) gain[c] = float(b / a);
      else if (b > 0)
        ctx.fail("lights_after", "light '" + name + "' was rendered black in a channel it now lights: its group " +
                                     "holds nothing to scale there");
      else gain[c] = 0;
    }
    gains_[name].rgb = gain;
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
    if (names_.empty()) return cyclesLayout(ctx, src);
    checkNamedLightsExist(ctx);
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
  void checkNamedLightsExist(const graph::NodeContext& ctx) const {
    for (const auto& [name, gain] : gains_)
      if (std::find(names_.begin(), names_.end(), name) == names_.end()) {
        std::string list;
        for (const auto& n : names_) list += (list.empty() ? "" : ", ") + n;
        ctx.fail(gainsParam_, "no light '" + name + "' in the passes (they have: " + list + ")");
      }
  }

  // Cycles' light groups: <view layer>.Combined_<group> is all a group's lights delivered, direct
  // and indirect, so Combined + sum (w - 1) Combined_<group> is the render with the groups
  // rescaled; what no group holds (the world, emission) is kept as it is.
  graph::Layout cyclesLayout(const graph::NodeContext& ctx, const graph::Layout& src) {
    std::string combined;
    for (const auto& layer : src.layers()) {
      const size_t at = layer.rfind("Combined_");
      if (at == std::string::npos || (at > 0 && layer[at - 1] != '.')) continue;
      const std::string prefix = layer.substr(0, at), name = layer.substr(at + 9);
      if (name.empty()) continue;
      if (!combined.empty() && combined != prefix + "Combined")
        ctx.failInput(0, "holds light groups of two view layers ('" + combined + "' and '" + prefix +
                             "Combined'); give one with a reference such as passes.ViewLayer");
      combined = prefix + "Combined";
      names_.push_back(name);
    }
    if (names_.empty())
      ctx.failInput(0, "has no per-light passes (diffuse_<light> and specular_<light>, or Cycles' Combined_<group>); "
                       "its layers: " + describeChannels(src.layers()) + ". Give the whole render (\"passes\"), not one layer");
    checkNamedLightsExist(ctx);
    terms_.clear();
    std::vector<std::string> order;
    const char* rgb[] = {"R", "G", "B"};
    const bool total = src.has(combined + ".R") && src.has(combined + ".G") && src.has(combined + ".B");
    for (int c = 0; c < 3; ++c) {
      if (!total) break;
      const std::string out = combined + "." + rgb[c];
      order.push_back(out);
      terms_[out].push_back({out, 1.0f});
      for (const auto& n : names_) {
        const std::string ch = combined + "_" + n + "." + rgb[c];
        if (src.has(ch) && gain(n)[c] != 1.0f) terms_[out].push_back({ch, gain(n)[c] - 1.0f});
      }
    }
    if (total && src.has(combined + ".A")) {
      order.push_back(combined + ".A");
      terms_[combined + ".A"].push_back({combined + ".A", 1.0f});
    }
    for (const auto& n : names_)
      for (int c = 0; c < 3; ++c) {
        const std::string ch = combined + "_" + n + "." + rgb[c];
        if (!src.has(ch)) continue;
        order.push_back(ch);
        if (gain(n)[c] != 0.0f) terms_[ch].push_back({ch, gain(n)[c]});
        else terms_[ch];
      }
    return {src.data, src.display, order};
  }

  glm::vec3 gain(const std::string& name) const {
    auto it = gains_.find(name);
    return it == gains_.end() ? glm::vec3(1.0f) : it->second.rgb;
  }
  std::map<std::string, Gain> gains_;
  std::string gainsParam_ = "lights";  // the parameter the gains came from, for messages
  std::vector<std::string> names_;
  std::map<std::string, std::vector<std::pair<std::string, float>>> terms_;
};

}  // namespace

graph::OpSpec lightMixOp() {
  return {"light_mix", "rebalances per-light passes: intensity and colour per light, exact, shadows included",
          {{"passes", graph::InputArity::One,
            "a render with diffuse_<light> / specular_<light> layers (and optionally its beauty), or Cycles' "
            "<layer>.Combined_<group> light groups with <layer>.Combined"}},
          {{"lights", graph::ParamType::Json, nlohmann::json::object(),
            "{\"light\": {\"intensity\": k, \"color\": [r, g, b]}}: multipliers; lights not named keep 1"},
           {"lights_before", graph::ParamType::Json, nlohmann::json::object(),
            "instead of multipliers: the lights as rendered, {\"light\": light} or [{\"name\": ..., light}] (a "
            "scene's light, {\"blender\": {...}} or Blender's own keys)"},
           {"lights_after", graph::ParamType::Json, nlohmann::json::object(),
            "with lights_before: the same lights with new power and color; gain = after / before per channel"}},
          [] { return std::make_unique<LightMix>(); }};
}

}  // namespace prism::nodes
