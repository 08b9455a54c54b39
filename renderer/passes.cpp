#include "renderer/passes.h"

#include "renderer/render.h"

#include <glm/geometric.hpp>

#include <algorithm>

namespace prism::renderer {

namespace {

const std::vector<std::string> kRGB{"R", "G", "B"};

// What the beauty is made of. Not the unshadowed passes: they are no part of it.
constexpr unsigned kBeautyNeeds = kNeedsAmbientAndEmission | kNeedsShadowedLights | kNeedsReflection |
                                  kNeedsIndirect | kNeedsBackground;
constexpr unsigned kLocalNeeds = kNeedsAmbientAndEmission | kNeedsShadowedLights | kNeedsIndirect;

void put3(const glm::vec3& v, float* out) {
  out[0] = v.x;
  out[1] = v.y;
  out[2] = v.z;
}

// Colour passes are box-filtered over the pixel's samples, background samples counting as 0.
void resolveAverage(const PixelSum& sum, size_t self, const ResolveContext& c, float* out) {
  put3(sum.passes[self] * c.invSpp, out);
}

void resolveBeauty(const PixelSum& sum, size_t self, const ResolveContext& c, float* out) {
  resolveAverage(sum, self, c, out);
  out[3] = float(sum.hits) * c.invSpp;  // coverage
}

void resolveAlbedo(const PixelSum& sum, size_t, const ResolveContext& c, float* out) {
  put3(sum.albedo * c.invSpp, out);
}

// Data passes average the samples that hit something: a mean with the background would be a point
// in mid-air and a normal of no surface.
float invHits(const PixelSum& sum) { return sum.hits ? 1.0f / float(sum.hits) : 0.0f; }

void resolveNormal(const PixelSum& sum, size_t, const ResolveContext&, float* out) {
  // One hit: its normal as shaded, not renormalised, so a relight from N reproduces the render to
  // the last bit (sharp lobes amplify a rounding change of N).
  const float nl = glm::length(sum.N);
  put3(sum.hits == 1 ? sum.N : nl > 0 ? sum.N / nl : glm::vec3(0.0f), out);
}

void resolvePosition(const PixelSum& sum, size_t, const ResolveContext&, float* out) {
  put3(sum.P * invHits(sum), out);
}

float pixelDepth(const PixelSum& sum, const ResolveContext& c) { return sum.hits ? sum.depth * invHits(sum) : c.far; }

void resolveDepth(const PixelSum& sum, size_t, const ResolveContext& c, float* out) { out[0] = pixelDepth(sum, c); }

void resolveZdepth(const PixelSum& sum, size_t, const ResolveContext& c, float* out) {
  out[0] = std::clamp(1.0f - (pixelDepth(sum, c) - c.near) / (c.far - c.near), 0.0f, 1.0f);
}

void resolveMaterial(const PixelSum& sum, size_t, const ResolveContext&, float* out) {
  out[0] = sum.majorityMaterial();
}

}  // namespace

const std::vector<FixedPass>& fixedPasses() {
  // The shaded passes' shares are as they enter the beauty: a blended material's local parts carry
  // its keep, the reflection is weighted already; local and reflected are not in the beauty.
  static const std::vector<FixedPass> table = {
      {"beauty", {"R", "G", "B", "A"}, Section::Shaded, kBeautyNeeds,
       [](const Shading& s) { return s.beauty(); }, Miss::Background, resolveBeauty},
      {"ambient", kRGB, Section::Shaded, kNeedsAmbientAndEmission,
       [](const Shading& s) { return s.keep * s.ambient; }, Miss::Nothing, resolveAverage},
      {"diffuse", kRGB, Section::Shaded, kNeedsShadowedLights,
       [](const Shading& s) { return s.keep * s.diffuse; }, Miss::Nothing, resolveAverage},
      {"specular", kRGB, Section::Shaded, kNeedsShadowedLights,
       [](const Shading& s) { return s.keep * s.specular; }, Miss::Nothing, resolveAverage},
      {"reflection", kRGB, Section::Shaded, kNeedsReflection,
       [](const Shading& s) { return s.reflection; }, Miss::Nothing, resolveAverage},
      {"indirect", kRGB, Section::Shaded, kNeedsIndirect,
       [](const Shading& s) { return s.keep * s.indirect; }, Miss::Nothing, resolveAverage},
      {"emission", kRGB, Section::Shaded, kNeedsAmbientAndEmission,
       [](const Shading& s) { return s.keep * s.emission; }, Miss::Nothing, resolveAverage},
      {"background", kRGB, Section::Shaded, kNeedsBackground, nullptr, Miss::Background, resolveAverage},
      {"diffuse_unshadowed", kRGB, Section::Shaded, kNeedsUnshadowedLights,
       [](const Shading& s) { return s.keep * s.diffuseU; }, Miss::Nothing, resolveAverage},
      {"specular_unshadowed", kRGB, Section::Shaded, kNeedsUnshadowedLights,
       [](const Shading& s) { return s.keep * s.specularU; }, Miss::Nothing, resolveAverage},
      {"local", kRGB, Section::Shaded, kLocalNeeds,
       [](const Shading& s) { return s.local(); }, Miss::Nothing, resolveAverage},
      {"reflected", kRGB, Section::Shaded, kNeedsReflection,
       [](const Shading& s) { return s.reflected; }, Miss::Nothing, resolveAverage},
      {"albedo", kRGB, Section::Surface, kNeedsAlbedo, nullptr, Miss::Nothing, resolveAlbedo},
      {"N", {"X", "Y", "Z"}, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveNormal},
      {"P", {"X", "Y", "Z"}, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolvePosition},
      {"depth", {"Z"}, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveDepth},
      {"zdepth", {"Y"}, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveZdepth},
      {"material", {"id"}, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveMaterial},
  };
  return table;
}

const std::vector<LightGroupPass>& lightGroupPasses() {
  static const std::vector<LightGroupPass> table = {
      {"diffuse_", &shading::Response::diffuse},
      {"specular_", &shading::Response::specular},
  };
  return table;
}

const std::vector<std::string>& Layer::channels() const { return group ? kRGB : fixedPasses()[fixed].channels; }

std::vector<const Light*> directLights(const Scene& scene) {
  std::vector<const Light*> out;
  for (const auto& l : scene.lights)
    if (l.type != LightType::Ambient) out.push_back(&l);
  return out;
}

std::vector<Layer> sceneLayers(const Scene& scene) {
  const auto& fixed = fixedPasses();
  std::vector<Layer> out;
  auto addSection = [&](Section section) {
    for (size_t i = 0; i < fixed.size(); ++i)
      if (fixed[i].section == section) out.push_back({fixed[i].name, i});
  };
  addSection(Section::Shaded);
  const auto lights = directLights(scene);
  for (size_t li = 0; li < lights.size(); ++li)
    for (const LightGroupPass& group : lightGroupPasses())
      out.push_back({group.prefix + lights[li]->name, SIZE_MAX, &group, li});
  addSection(Section::Surface);
  return out;
}

std::string channelName(const Layer& layer, const std::string& channel) {
  return layer.name == "beauty" ? channel : layer.name + "." + channel;
}

PixelSum::PixelSum(size_t lightCount) : passes(fixedPasses().size()), lightGroups(lightCount) {}

void PixelSum::clear() {
  std::fill(passes.begin(), passes.end(), glm::vec3(0.0f));
  std::fill(lightGroups.begin(), lightGroups.end(), shading::Response{});
  albedo = N = P = glm::vec3(0.0f);
  depth = 0.0f;
  hits = 0;
  materialsSeen = 0;
}

void PixelSum::addMiss(const glm::vec3& background) {
  const auto& fixed = fixedPasses();
  for (size_t i = 0; i < fixed.size(); ++i)
    if (fixed[i].miss == Miss::Background) passes[i] += background;
}

void PixelSum::addSurface(const Surface& surf, int material, float hitDepth) {
  hits += 1;
  N += surf.N;
  P += surf.P;
  depth += hitDepth;
  for (int i = 0; i < materialsSeen; ++i)
    if (materialIds[i] == material) {
      ++materialCounts[i];
      return;
    }
  if (materialsSeen == 8) return;  // a pixel of more than 8 materials keeps the first 8
  materialIds[materialsSeen] = material;
  materialCounts[materialsSeen++] = 1;
}

void PixelSum::addShading(const Shading& sh) {
  const auto& fixed = fixedPasses();
  for (size_t i = 0; i < fixed.size(); ++i)
    if (fixed[i].shadedShare) passes[i] += fixed[i].shadedShare(sh);
}

// Ties go to the lower id.
float PixelSum::majorityMaterial() const {
  int best = -1, bestCount = 0;
  for (int i = 0; i < materialsSeen; ++i)
    if (materialCounts[i] > bestCount || (materialCounts[i] == bestCount && materialIds[i] < best)) {
      best = materialIds[i];
      bestCount = materialCounts[i];
    }
  return float(best);
}

void resolveLayer(const Layer& layer, const PixelSum& sum, const ResolveContext& context, float* out) {
  if (layer.group) {
    put3(sum.lightGroups[layer.light].*(layer.group->lobe) * context.invSpp, out);
    return;
  }
  fixedPasses()[layer.fixed].resolve(sum, layer.fixed, context, out);
}

}  // namespace prism::renderer

namespace prism {

std::vector<std::string> availablePasses(const Scene& scene) {
  std::vector<std::string> out;
  for (const auto& layer : renderer::sceneLayers(scene)) out.push_back(layer.name);
  return out;
}

std::vector<std::string> passChannels(const Scene& scene) {
  std::vector<std::string> out;
  for (const auto& layer : renderer::sceneLayers(scene))
    for (const auto& c : layer.channels()) out.push_back(renderer::channelName(layer, c));
  return out;
}

}  // namespace prism
