// Reading a relight's lights and materials: a node's parameters, or the materials a render
// wrote into its header.
#include "core/error.h"
#include "core/header_keys.h"
#include "core/json_reader.h"
#include "nodes/relight.h"

#include <algorithm>
#include <cmath>

namespace prism::relight {

std::vector<RelightLight> parseLights(const nlohmann::json& lights, const std::string& where,
                                      const std::string& path) {
  static const std::vector<std::string> kRelightKeys = {"enabled", "solo", "screen_space_shadows", "steps",
                                                        "thickness", "max_distance", "shadow_samples"};
  if (!lights.is_array() && !lights.is_object())
    throw Error(where + ": " + path + ": expected lights as an array [{\"name\": ..., light}] or an object "
                "{\"name\": light} (a scene's light, {\"blender\": {...}} or Blender's own keys), got " +
                describeJson(lights));
  const std::vector<LightEntry> entries = lightEntries(lights, where, path);
  std::vector<RelightLight> out;
  std::vector<bool> soloed;
  for (size_t i = 0; i < entries.size(); ++i) {
    const std::string& at = entries[i].path;
    // parseLight rejects keys it does not know, so the relight's own keys are read here first and
    // taken out of a copy.
    nlohmann::json copy = entries[i].light;
    RelightLight rl;
    bool enabled = true;
    {
      JsonReader r(copy, where, at);
      enabled = r.boolean("enabled", true);
      soloed.push_back(r.boolean("solo", false));
      rl.shadows.enabled = r.boolean("screen_space_shadows", false);
      rl.shadows.steps = r.integer("steps", 32, 1, 4096);
      rl.shadows.thickness = float(r.positive("thickness", 0.5));
      rl.shadows.maxDistance = float(r.nonNegative("max_distance", 0.0));
      const int samples = r.integer("shadow_samples", 1, 1, 16);
      rl.shadows.grid = int(std::lround(std::sqrt(double(samples))));
      if (rl.shadows.grid * rl.shadows.grid != samples)
        throw Error(where + ": " + at + ".shadow_samples: expected 1, 4, 9 or 16 (a square grid over the pixel), got " +
                    std::to_string(samples));
    }
    for (const auto& k : kRelightKeys) copy.erase(k);
    JsonReader r(copy, where, at);
    rl.light = parseLight(r, int(i));
    // A light switched off keeps its place and its passes (diffuse_<name> and specular_<name>, then
    // black), so that turning it off and on changes no layer a viewer or a downstream node reads,
    // and keeps every value it had, so that turning it on again loses nothing.
    if (!enabled) rl.light.intensity = 0.0f;
    for (const auto& other : out)
      if (other.light.name == rl.light.name)
        throw Error(where + ": " + at + ".name: two lights are named \"" + rl.light.name + "\"; names label passes");
    if (rl.shadows.enabled && rl.light.type == LightType::Ambient)
      throw Error(where + ": " + at + ".screen_space_shadows: an ambient light casts no shadow");
    out.push_back(std::move(rl));
  }
  // Solo is a flag of its own, not the others switched off: taking it away brings back each
  // light's own on or off as it was.
  if (std::find(soloed.begin(), soloed.end(), true) != soloed.end())
    for (size_t i = 0; i < out.size(); ++i)
      if (!soloed[i]) out[i].light.intensity = 0.0f;
  return out;
}

MaterialInfo parseMaterial(const nlohmann::json& json, const std::string& where, const std::string& path,
                           bool strict) {
  JsonReader r(json, where, path);
  MaterialInfo m;
  if (r.has("name")) m.name = r.string("name");
  // Scene keys that do not change how a point is lit from N, P and albedo.
  for (const char* k : {"Cs", "texture"})
    if (r.has(k)) r.raw(k);
  if (r.has("reflection")) m.reflection = parseReflection(r.object("reflection"));
  m.model = shading::createModel(r);
  if (strict) r.finish();
  return m;
}

std::string headerMaterials(std::initializer_list<const Image*> images) {
  for (const Image* image : images) {
    if (!image) continue;
    auto it = image->attributes.find(header::kMaterials);
    if (it != image->attributes.end()) return it->second;
  }
  return {};
}

std::vector<MaterialInfo> parseHeaderMaterials(const std::string& text, const std::string& where) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": header attribute " + header::kMaterials + ": not JSON: " + e.what());
  }
  if (!j.is_array()) throw Error(where + ": header attribute " + header::kMaterials + ": expected a JSON array");
  std::vector<MaterialInfo> out;
  for (size_t i = 0; i < j.size(); ++i)
    out.push_back(parseMaterial(j[i], where + ": header attribute " + header::kMaterials, "$[" + std::to_string(i) + "]",
                                false));
  return out;
}

}  // namespace prism::relight
