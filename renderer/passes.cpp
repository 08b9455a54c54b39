#include "renderer/passes.h"

#include "renderer/render.h"

#include <glm/geometric.hpp>

#include <algorithm>
#include <iterator>
#include <utility>

namespace prism::renderer {

namespace {

// What the beauty is made of. Not the unshadowed passes: they are no part of it.
constexpr unsigned kBeautyNeeds =
    kNeedsAmbientAndEmission | kNeedsShadowedLights | kNeedsReflection | kNeedsIndirect | kNeedsBackground;
constexpr unsigned kLocalNeeds = kNeedsAmbientAndEmission | kNeedsShadowedLights | kNeedsIndirect;

// The shaded passes' shares are as they enter the beauty: a blended material's local parts carry its
// keep, the reflection is weighted already; local and reflected are not in the beauty.
constexpr FixedPass kFixedPasses[] = {
    {"beauty", Channels::RGBA, Section::Shaded, kBeautyNeeds, [](const Shading& s) { return s.beauty(); },
     Miss::Background, Resolve::Beauty},
    {"ambient", Channels::RGB, Section::Shaded, kNeedsAmbientAndEmission,
     [](const Shading& s) { return s.keep * s.ambient; }, Miss::Nothing, Resolve::Average},
    {"diffuse", Channels::RGB, Section::Shaded, kNeedsShadowedLights,
     [](const Shading& s) { return s.keep * s.diffuse; }, Miss::Nothing, Resolve::Average},
    {"specular", Channels::RGB, Section::Shaded, kNeedsShadowedLights,
     [](const Shading& s) { return s.keep * s.specular; }, Miss::Nothing, Resolve::Average},
    {"reflection", Channels::RGB, Section::Shaded, kNeedsReflection, [](const Shading& s) { return s.reflection; },
     Miss::Nothing, Resolve::Average},
    {"indirect", Channels::RGB, Section::Shaded, kNeedsIndirect, [](const Shading& s) { return s.keep * s.indirect; },
     Miss::Nothing, Resolve::Average},
    {"emission", Channels::RGB, Section::Shaded, kNeedsAmbientAndEmission,
     [](const Shading& s) { return s.keep * s.emission; }, Miss::Nothing, Resolve::Average},
    {"background", Channels::RGB, Section::Shaded, kNeedsBackground, nullptr, Miss::Background, Resolve::Average},
    {"diffuse_unshadowed", Channels::RGB, Section::Shaded, kNeedsUnshadowedLights,
     [](const Shading& s) { return s.keep * s.diffuseU; }, Miss::Nothing, Resolve::Average},
    {"specular_unshadowed", Channels::RGB, Section::Shaded, kNeedsUnshadowedLights,
     [](const Shading& s) { return s.keep * s.specularU; }, Miss::Nothing, Resolve::Average},
    {"local", Channels::RGB, Section::Shaded, kLocalNeeds, [](const Shading& s) { return s.local(); }, Miss::Nothing,
     Resolve::Average},
    {"reflected", Channels::RGB, Section::Shaded, kNeedsReflection, [](const Shading& s) { return s.reflected; },
     Miss::Nothing, Resolve::Average},
    {"albedo", Channels::RGB, Section::Surface, kNeedsAlbedo, nullptr, Miss::Nothing, Resolve::Albedo},
    {"N", Channels::XYZ, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, Resolve::Normal},
    {"P", Channels::XYZ, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, Resolve::Position},
    {"depth", Channels::Z, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, Resolve::Depth},
    {"zdepth", Channels::Y, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, Resolve::Zdepth},
    {"material", Channels::Id, Section::Surface, kNeedsNothing, nullptr, Miss::Nothing, Resolve::Material},
    {"motion", Channels::Motion, Section::Surface, kNeedsMotion, nullptr, Miss::Nothing, Resolve::Motion},
};
static_assert(std::size(kFixedPasses) == kFixedPassCount, "kFixedPassCount (passes.h) counts the table's rows");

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
      y{"Y"}, id{"id"}, motion{"u", "v", "bu", "bv"};
  switch (channels) {
    case Channels::RGBA: return rgba;
    case Channels::RGB: return rgb;
    case Channels::XYZ: return xyz;
    case Channels::Z: return z;
    case Channels::Y: return y;
    case Channels::Id: return id;
    case Channels::Motion: return motion;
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

PixelSum::PixelSum(size_t lightCount) : passes{}, lightGroups(lightCount) {}

void PixelSum::clear() {
  passes.fill(glm::vec3(0.0f));
  std::fill(lightGroups.begin(), lightGroups.end(), shading::Response{});
  albedo = N = P = glm::vec3(0.0f);
  depth = 0.0f;
  hits = 0;
  motion = glm::vec2(0.0f);
  motionHits = 0;
  backward = glm::vec2(0.0f);
  backwardHits = 0;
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

LayerWrite layerWrite(const Layer& layer, const PixelSum& sum, float* const* planes) {
  LayerWrite w;
  if (layer.group) {
    w.resolve = Resolve::Average;
    w.sum = &(sum.lightGroups[layer.light].*(layer.group->lobe));
  } else {
    w.resolve = layer.fixed->resolve;
    w.sum = &sum.passes[size_t(layer.fixed - kFixedPasses)];
  }
  std::copy(planes, planes + layer.channels->size(), w.planes);
  return w;
}

namespace {

void put3(const glm::vec3& v, float* const* planes, size_t pixel) {
  planes[0][pixel] = v.x;
  planes[1][pixel] = v.y;
  planes[2][pixel] = v.z;
}

float invHits(const PixelSum& sum) {
  return sum.hits ? 1.0f / float(sum.hits) : 0.0f;
}

float pixelDepth(const PixelSum& sum, const ResolveContext& c) {
  return sum.hits ? sum.depth * invHits(sum) : c.far;
}

}  // namespace

void writePixel(const std::vector<LayerWrite>& layers, const PixelSum& sum, const ResolveContext& c, size_t pixel) {
  for (const LayerWrite& w : layers) {
    switch (w.resolve) {
      case Resolve::Average: put3(*w.sum * c.invSpp, w.planes, pixel); break;
      case Resolve::Beauty:
        put3(*w.sum * c.invSpp, w.planes, pixel);
        w.planes[3][pixel] = float(sum.hits) * c.invSpp;  // coverage
        break;
      case Resolve::Albedo: put3(sum.albedo * c.invSpp, w.planes, pixel); break;
      case Resolve::Normal:
        // The covered samples' mean, not renormalised: shorter than 1 where they saw different
        // normals (a crease), which is what the relight widens its lobes by, as with Cycles'
        // pixel-filtered Normal. One hit is its normal as shaded, to the bit (x / 1 = x), so a
        // relight from N reproduces a 1-spp render exactly (sharp lobes amplify a rounding change).
        put3(sum.N * invHits(sum), w.planes, pixel);
        break;
      case Resolve::Position: put3(sum.P * invHits(sum), w.planes, pixel); break;
      case Resolve::Depth: w.planes[0][pixel] = pixelDepth(sum, c); break;
      case Resolve::Zdepth:
        w.planes[0][pixel] = std::clamp(1.0f - (pixelDepth(sum, c) - c.near) / (c.far - c.near), 0.0f, 1.0f);
        break;
      case Resolve::Material: w.planes[0][pixel] = sum.majorityMaterial(); break;
      case Resolve::Motion: {
        const glm::vec2 m = sum.motionHits ? sum.motion / float(sum.motionHits) : glm::vec2(0.0f);
        const glm::vec2 b = sum.backwardHits ? sum.backward / float(sum.backwardHits) : glm::vec2(0.0f);
        w.planes[0][pixel] = m.x;
        w.planes[1][pixel] = m.y;
        w.planes[2][pixel] = b.x;
        w.planes[3][pixel] = b.y;
        break;
      }
    }
  }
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
