#include "renderer/passes.h"

#include "renderer/render.h"

#include <glm/geometric.hpp>

#include <algorithm>
#include <iterator>
#include <utility>

namespace prism::renderer {

namespace {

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

// The shaded passes' shares are as they enter the beauty: a blended material's local parts carry its
// keep, the reflection is weighted already; local and reflected are not in the beauty.
constexpr FixedPass kFixedPasses[] = {
    {"beauty", Channels::RGBA, Section::Shaded, kBeautyNeeds,
     [](const Shading& s) { return s.beauty(); }, Miss::Background, resolveBeauty},
    {"ambient", Channels::RGB, Section::Shaded, kNeedsAmbientAndEmission,
     [](const Shading& s) { return s.keep * s.ambient; }, Miss::Nothing, resolveAverage},
    {"diffuse", Channels::RGB, Section::Shaded, kNeedsShadowedLights,
     [](const Shading& s) { return s.keep * s.diffuse; }, Miss::Nothing, resolveAverage},
    {"specular", Channels::RGB, Section::Shaded, kNeedsShadowedLights,
     [](const Shading& s) { return s.keep * s.specular; }, Miss::Nothing, resolveAverage},
    {"reflection", Channels::RGB, Section::Shaded, kNeedsReflection,
     [](const Shading& s) { return s.reflection; }, Miss::Nothing, resolveAverage},
    {"indirect", Channels::RGB, Section::Shaded, kNeedsIndirect,
     [](const Shading& s) { return s.keep * s.indirect; }, Miss::Nothing, resolveAverage},
    {"emission", Channels::RGB, Section::Shaded, kNeedsAmbientAndEmission,
     [](const Shading& s) { return s.keep * s.emission; }, Miss::Nothing, resolveAverage},
    {"background", Channels::RGB, Section::Shaded, kNeedsBackground, nullptr, Miss::Background, resolveAverage},
    {"diffuse_unshadowed", Channels::RGB, Section::Shaded, kNeedsUnshadowedLights,
     [](const Shading& s) { return s.keep * s.diffuseU; }, Miss::Nothing, resolveAverage},
    {"specular_unshadowed", Channels::RGB, Section::Shaded, kNeedsUnshadowedLights,
     [](const Shading& s) { return s.keep * s.specularU; }, Miss::Nothing, resolveAverage},
    {"local", Channels::RGB, Section::Shaded, kLocalNeeds,
     [](const Shading& s) { return s.local(); }, Miss::Nothing, resolveAverage},
    {"reflected", Channels::RGB, Section::Shaded, kNeedsReflection,
     [](const Shading& s) { return s.reflected; }, Miss::Nothing, resolveAverage},
    {"albedo", Channels::RGB, Section::Surface, kNeedsAlbedo, nullptr, Miss::Nothing, resolveAlbedo},
    {"N", Channels::XYZ, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveNormal},
    {"P", Channels::XYZ, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolvePosition},
    {"depth", Channels::Z, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveDepth},
    {"zdepth", Channels::Y, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveZdepth},
    {"material", Channels::Id, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, resolveMaterial},
};
constexpr size_t kFixedPassCount = std::size(kFixedPasses);

// The per-light passes, in the order each light's layers follow one another.
constexpr LightGroupPass kLightGroupPasses[] = {
    {"diffuse_", &shading::Response::diffuse},
    {"specular_", &shading::Response::specular},
};

// A sample's shares are added for every row, unrolled at compile time so that each share inlines:
// a call per pass and sample through the table's pointers would cost some 5% of the render.
template <size_t Row>
void addShadedShare(glm::vec3* sums, const Shading& sh) {
  constexpr ShadedShare share = kFixedPasses[Row].shadedShare;
  if constexpr (share != nullptr) sums[Row] += share(sh);
}

template <size_t... Rows>
void addShadedShares(glm::vec3* sums, const Shading& sh, std::index_sequence<Rows...>) {
  (addShadedShare<Rows>(sums, sh), ...);
}

template <size_t Row>
void addMissShare(glm::vec3* sums, const glm::vec3& background) {
  if constexpr (kFixedPasses[Row].miss == Miss::Background) sums[Row] += background;
}

template <size_t... Rows>
void addMissShares(glm::vec3* sums, const glm::vec3& background, std::index_sequence<Rows...>) {
  (addMissShare<Rows>(sums, background), ...);
}

}  // namespace

const std::vector<std::string>& channelNames(Channels channels) {
  static const std::vector<std::string> rgba{"R", "G", "B", "A"}, rgb{"R", "G", "B"}, xyz{"X", "Y", "Z"}, z{"Z"},
      y{"Y"}, id{"id"};
  switch (channels) {
    case Channels::RGBA: return rgba;
    case Channels::RGB: return rgb;
    case Channels::XYZ: return xyz;
    case Channels::Z: return z;
    case Channels::Y: return y;
    case Channels::Id: return id;
  }
  return rgb;
}

std::vector<const Light*> directLights(const Scene& scene) {
  std::vector<const Light*> out;
  for (const auto& l : scene.lights)
    if (l.type != LightType::Ambient) out.push_back(&l);
  return out;
}

std::vector<Layer> sceneLayers(const Scene& scene) {
  std::vector<Layer> out;
  auto addSection = [&](Section section) {
    for (const FixedPass& pass : kFixedPasses)
      if (pass.section == section) out.push_back({pass.name, &channelNames(pass.channels), &pass});
  };
  addSection(Section::Shaded);
  const auto lights = directLights(scene);
  for (size_t li = 0; li < lights.size(); ++li)
    for (const LightGroupPass& group : kLightGroupPasses)
      out.push_back({group.prefix + lights[li]->name, &channelNames(Channels::RGB), nullptr, &group, li});
  addSection(Section::Surface);
  return out;
}

std::string channelName(const Layer& layer, const std::string& channel) {
  return layer.name == "beauty" ? channel : layer.name + "." + channel;
}

PixelSum::PixelSum(size_t lightCount) : passes(kFixedPassCount), lightGroups(lightCount) {}

void PixelSum::clear() {
  std::fill(passes.begin(), passes.end(), glm::vec3(0.0f));
  std::fill(lightGroups.begin(), lightGroups.end(), shading::Response{});
  albedo = N = P = glm::vec3(0.0f);
  depth = 0.0f;
  hits = 0;
  materialsSeen = 0;
}

void PixelSum::addMiss(const glm::vec3& background) {
  addMissShares(passes.data(), background, std::make_index_sequence<kFixedPassCount>());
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
  addShadedShares(passes.data(), sh, std::make_index_sequence<kFixedPassCount>());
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
  layer.fixed->resolve(sum, size_t(layer.fixed - kFixedPasses), context, out);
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
    for (const auto& c : *layer.channels) out.push_back(renderer::channelName(layer, c));
  return out;
}

}  // namespace prism
