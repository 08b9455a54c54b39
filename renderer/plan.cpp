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

bool anyMaterialReflects(const Scene& scene) {
  return std::any_of(scene.materials.begin(), scene.materials.end(),
                     [](const Material& m) { return m.reflection.reflects(); });
}

HitDemand firstHitDemand(const Scene& scene, unsigned needs, bool anyGroupWanted) {
  const RenderSettings& settings = scene.settings;
  HitDemand d;
  d.ambientAndEmission = needs & kNeedsAmbientAndEmission;
  d.shadows = (needs & kNeedsShadowedLights) || anyGroupWanted;
  d.unshadowed = needs & kNeedsUnshadowedLights;
  d.lights = d.shadows || d.unshadowed;
  d.reflection = anyMaterialReflects(scene) && settings.reflectionDepth > 0 && (needs & kNeedsReflection);
  d.indirect = settings.indirectSamples > 0 && settings.indirectDepth > 0 && (needs & kNeedsIndirect);
  d.indirectSamples = settings.indirectSamples;
  d.allShadowSamples = true;
  return d;
}

}  // namespace

Plan makePlan(const Scene& scene, const std::vector<std::string>& requested) {
  const std::vector<Layer> all = sceneLayers(scene);
  const std::vector<bool> wanted = wantedLayers(all, requested);
  Plan p;
  unsigned needs = kNeedsNothing;
  for (size_t i = 0; i < all.size(); ++i) {
    if (!wanted[i]) continue;
    p.layers.push_back(all[i]);
    if (all[i].group)
      p.lightGroups = true;
    else
      needs |= fixedPasses()[all[i].fixed].needs;
  }
  p.firstHit = firstHitDemand(scene, needs, p.lightGroups);
  p.shade = p.firstHit.ambientAndEmission || p.firstHit.lights || p.firstHit.reflection || p.firstHit.indirect;
  p.background = needs & kNeedsBackground;
  p.albedo = (needs & kNeedsAlbedo) || p.shade;
  const RenderSettings& settings = scene.settings;
  p.firstHitBudget = {anyMaterialReflects(scene) ? settings.reflectionDepth : 0,
                      settings.indirectSamples > 0 ? settings.indirectDepth : 0};
  return p;
}

}  // namespace prism::renderer
