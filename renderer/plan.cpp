#include "renderer/plan.h"

#include "core/error.h"

#include <algorithm>

namespace prism::renderer {

namespace {

// Which of `layers` the names ask for.
std::vector<bool> wantedLayers(const std::vector<Layer>& layers, const std::vector<std::string>& requested) {
  std::vector<bool> wanted(layers.size(), requested.empty());
  for (const auto& name : requested) {
    const auto it = std::find_if(layers.begin(), layers.end(), [&](const Layer& l) { return l.name == name; });
    if (it == layers.end()) {
      std::string list;
      for (const auto& l : layers) list += (list.empty() ? "" : ", ") + l.name;
      throw Error("unknown pass '" + name + "'; this scene has: " + list);
    }
    wanted[size_t(it - layers.begin())] = true;
  }
  return wanted;
}

// Per direct light, what the first hit does with it. A light-group pass needs its own light only;
// the beauty, diffuse, specular and local need every light, and so do the unshadowed passes
// (without shadows). A light no pass needs is still shaded when its shadow rays would have drawn
// random numbers in a render of every light: the wanted lights' soft shadows, and the samples
// after it, then read the same numbers and their passes keep their bits.
std::vector<LightUse> lightUses(const std::vector<const Light*>& lights, unsigned needs,
                                const std::vector<bool>& groupWanted) {
  const bool everyShadowed = needs & kNeedsShadowedLights;
  const bool castsShadows =
      everyShadowed || std::find(groupWanted.begin(), groupWanted.end(), true) != groupWanted.end();
  std::vector<LightUse> uses(lights.size(), LightUse::Skip);
  for (size_t i = 0; i < lights.size(); ++i) {
    if (everyShadowed || groupWanted[i])
      uses[i] = LightUse::Shadowed;
    else if ((needs & kNeedsUnshadowedLights) || (castsShadows && shadowRaysDrawRandomNumbers(*lights[i])))
      uses[i] = LightUse::ShadeOnly;
  }
  return uses;
}

bool anyMaterialReflects(const Scene& scene) {
  return std::any_of(scene.materials.begin(), scene.materials.end(),
                     [](const Material& m) { return m.reflection.reflects(); });
}

HitDemand firstHitDemand(const Scene& scene, unsigned needs, const std::vector<bool>& groupWanted) {
  const RenderSettings& settings = scene.settings;
  HitDemand d;
  d.ambientAndEmission = needs & kNeedsAmbientAndEmission;
  d.unshadowed = needs & kNeedsUnshadowedLights;
  d.reflection = anyMaterialReflects(scene) && settings.reflectionDepth > 0 && (needs & kNeedsReflection);
  d.indirect = indirectOn(settings) && (needs & kNeedsIndirect);
  d.indirectSamples = settings.indirectSamples;
  // A path takes one sample of everything per camera sample, the first hit's lights included.
  d.allShadowSamples = settings.indirectMethod != IndirectMethod::Path;
  d.lights = lightUses(directLights(scene), needs, groupWanted);
  return d;
}

}  // namespace

Plan makePlan(const Scene& scene, const std::vector<std::string>& requested) {
  const std::vector<Layer> all = sceneLayers(scene);
  std::vector<bool> wanted = wantedLayers(all, requested);
  // A full render of a scene without curves leaves the motion pass out: in a still it is two
  // planes of zeros. Asked for by name (a comp that reads motion on every shot), it is written.
  if (requested.empty() && !scene.animated)
    for (size_t i = 0; i < all.size(); ++i)
      if (all[i].fixed && (all[i].fixed->needs & kNeedsMotion)) wanted[i] = false;
  Plan p;
  unsigned needs = kNeedsNothing;
  std::vector<bool> groupWanted(directLights(scene).size(), false);
  for (size_t i = 0; i < all.size(); ++i) {
    if (!wanted[i]) continue;
    p.layers.push_back(all[i]);
    if (all[i].group)
      groupWanted[all[i].light] = p.lightGroups = true;
    else
      needs |= all[i].fixed->needs;
  }
  p.firstHit = firstHitDemand(scene, needs, groupWanted);
  const bool lights = (needs & (kNeedsShadowedLights | kNeedsUnshadowedLights)) || p.lightGroups;
  p.shade = p.firstHit.ambientAndEmission || lights || p.firstHit.reflection || p.firstHit.indirect;
  p.background = needs & kNeedsBackground;
  p.motion = needs & kNeedsMotion;
  p.albedo = (needs & kNeedsAlbedo) || p.shade;
  const RenderSettings& settings = scene.settings;
  p.firstHitBudget = {anyMaterialReflects(scene) ? settings.reflectionDepth : 0,
                      indirectOn(settings) ? settings.indirectDepth : 0};
  return p;
}

}  // namespace prism::renderer
