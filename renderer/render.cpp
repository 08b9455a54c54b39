#include "renderer/render.h"

#include <pmmintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <xmmintrin.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/constants.hpp>
#include <limits>
#include <numeric>

#include "core/error.h"
#include "core/progress.h"
#include "renderer/embree_scene.h"
#include "renderer/textures.h"

namespace prism {

namespace {

constexpr int kTileSize = 32;

// The colour passes whose values are summed into the beauty, then the other layers.
enum Layer {
  kBeauty,
  kAmbient,
  kDiffuse,
  kSpecular,
  kReflection,
  kIndirect,
  kEmission,
  kBackground,
  kDiffuseUnshadowed,
  kSpecularUnshadowed,
  kLocal,
  kReflected,
  kLastColourPass = kReflected,
  kAlbedo,
  kN,
  kP,
  kDepth,
  kZdepth,
  kMaterial,
  kFixedLayers
};
const char* const kLayerNames[kFixedLayers] = {
    "beauty", "ambient", "diffuse",   "specular", "reflection", "indirect", "emission", "background",
    "diffuse_unshadowed", "specular_unshadowed", "local", "reflected", "albedo", "N", "P", "depth", "zdepth",
    "material"};

std::vector<std::string> layerChannels(int layer) {
  switch (layer) {
    case kBeauty: return {"R", "G", "B", "A"};
    case kN:
    case kP: return {"X", "Y", "Z"};
    case kDepth: return {"Z"};
    case kZdepth: return {"Y"};
    case kMaterial: return {"id"};
    default: return {"R", "G", "B"};
  }
}

std::vector<const Light*> directLights(const Scene& scene) {
  std::vector<const Light*> out;
  for (const auto& l : scene.lights)
    if (l.type != LightType::Ambient) out.push_back(&l);
  return out;
}

// A small, fast hash-based generator; every pixel seeds its own, so the image does not depend on
// which thread renders which tile.
struct Rng {
  uint64_t state;
  explicit Rng(uint64_t seed) : state(seed * 0x9E3779B97F4A7C15ull + 0xD1B54A32D192ED03ull) { next(); }
  uint32_t next() {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    uint32_t x = uint32_t(((state >> 18u) ^ state) >> 27u);
    uint32_t rot = uint32_t(state >> 59u);
    return (x >> rot) | (x << ((32 - rot) & 31));
  }
  float uniform() { return float(next() >> 8) * (1.0f / 16777216.0f); }
};

// How many more bounces of each kind a path may take.
struct Budget {
  int reflection;
  int indirect;
};

// What the demand analysis decided to compute.
struct Plan {
  bool want[kFixedLayers] = {};
  bool perLight = false;  // any diffuse_<light> / specular_<light>
  std::vector<bool> wantLightDiffuse, wantLightSpecular;
  bool shade = false;  // call the models at all
  bool ambientAndEmission = false;
  bool lights = false;      // evaluate direct lights
  bool shadows = false;     // cast shadow rays (some shadowed pass is wanted)
  bool unshadowed = false;
  bool reflection = false;  // trace reflection rays from materials that reflect
  bool indirect = false;    // gather indirect diffuse
  bool background = false;
  bool albedo = false;
  // Bounces below the first hit follow the scene's settings whatever passes are asked for, so a
  // pass does not depend on which other passes a render computes.
  Budget firstHit{0, 0};
};

Plan makePlan(const Scene& scene, const std::vector<std::string>& requested) {
  const auto lights = directLights(scene);
  Plan p;
  p.wantLightDiffuse.assign(lights.size(), false);
  p.wantLightSpecular.assign(lights.size(), false);
  auto all = availablePasses(scene);
  const std::vector<std::string>& names = requested.empty() ? all : requested;
  for (const auto& name : names) {
    bool found = false;
    for (int l = 0; l < kFixedLayers; ++l)
      if (name == kLayerNames[l]) p.want[l] = found = true;
    for (size_t i = 0; i < lights.size() && !found; ++i) {
      if (name == "diffuse_" + lights[i]->name) p.wantLightDiffuse[i] = found = true;
      if (name == "specular_" + lights[i]->name) p.wantLightSpecular[i] = found = true;
    }
    if (!found) {
      std::string list;
      for (const auto& a : all) list += (list.empty() ? "" : ", ") + a;
      throw Error("unknown pass '" + name + "'; this scene has: " + list);
    }
  }
  for (size_t i = 0; i < lights.size(); ++i) p.perLight = p.perLight || p.wantLightDiffuse[i] || p.wantLightSpecular[i];
  const bool* w = p.want;
  bool anyReflects = false;
  for (const auto& m : scene.materials) anyReflects = anyReflects || m.reflection.reflects();
  const bool local = w[kLocal];
  p.ambientAndEmission = w[kBeauty] || w[kAmbient] || w[kEmission] || local;
  p.shadows = w[kBeauty] || w[kDiffuse] || w[kSpecular] || p.perLight || local;
  p.unshadowed = w[kDiffuseUnshadowed] || w[kSpecularUnshadowed];
  p.lights = p.shadows || p.unshadowed;
  p.reflection = anyReflects && scene.settings.reflectionDepth > 0 && (w[kBeauty] || w[kReflection] || w[kReflected]);
  p.indirect = scene.settings.indirectSamples > 0 && scene.settings.indirectDepth > 0 &&
               (w[kBeauty] || w[kIndirect] || local);
  p.shade = p.ambientAndEmission || p.lights || p.reflection || p.indirect;
  p.background = w[kBeauty] || w[kBackground];
  p.albedo = w[kAlbedo] || p.shade;
  p.firstHit = {anyReflects ? scene.settings.reflectionDepth : 0,
                scene.settings.indirectSamples > 0 ? scene.settings.indirectDepth : 0};
  return p;
}

struct Surface {
  glm::vec3 P, N, Ng;  // N and Ng faced toward the viewer
  glm::vec2 uv;
  glm::vec3 T;
};

// The shading geometry at a hit. uv is computed only for textured materials (it costs an atan2
// and an asin on spheres).
Surface surfaceAt(const Object& o, const Hit& hit, const glm::vec3& org, const glm::vec3& dir, bool wantUV) {
  Surface s;
  s.uv = glm::vec2(0.0f);
  s.P = org + hit.t * dir;
  if (o.type == ShapeType::Sphere) {
    s.Ng = glm::normalize(s.P - o.center);
    s.N = s.Ng;
    if (wantUV) {
      // uv from the sphere's own frame: u around its y axis, v from pole to pole.
      const glm::vec3 local = glm::transpose(o.frame) * s.Ng;
      const float phi = std::atan2(local.z, local.x);
      s.uv = {0.5f + phi / (2.0f * glm::pi<float>()),
              0.5f + std::asin(std::clamp(local.y, -1.0f, 1.0f)) / glm::pi<float>()};
    }
    // The direction of increasing u: around the sphere's own y axis.
    s.T = glm::cross(s.Ng, o.frame[1]);
  } else {
    const TriangleMesh& m = o.mesh;
    const uint32_t i0 = m.indices[3 * hit.primitive], i1 = m.indices[3 * hit.primitive + 1],
                   i2 = m.indices[3 * hit.primitive + 2];
    const float w = 1.0f - hit.u - hit.v;
    s.Ng = glm::normalize(hit.Ng);
    s.N = m.normals.empty() ? s.Ng : glm::normalize(w * m.normals[i0] + hit.u * m.normals[i1] + hit.v * m.normals[i2]);
    if (wantUV) s.uv = w * m.uvs[i0] + hit.u * m.uvs[i1] + hit.v * m.uvs[i2];
    const glm::vec3 e = m.positions[i1] - m.positions[i0];
    s.T = glm::normalize(e);
  }
  if (glm::dot(s.Ng, dir) > 0) s.Ng = -s.Ng;
  if (glm::dot(s.N, dir) > 0) s.N = -s.N;
  // Keep the tangent in the shading plane.
  s.T = s.T - glm::dot(s.T, s.N) * s.N;
  const float tl = glm::length(s.T);
  s.T = tl > 1e-6f ? s.T / tl
                   : glm::normalize(glm::cross(std::fabs(s.N.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0), s.N));
  return s;
}

struct Counters {
  uint64_t primary = 0, shadow = 0, shader = 0, reflection = 0, indirect = 0;
};

// The shading of one hit, split the way the passes are. The local parts (emission ... indirect)
// are unweighted; `keep` is what a blended material leaves of them (1 − Kr·F), and `reflection`
// is already weighted as it enters the beauty.
struct Shading {
  glm::vec3 emission{0.0f}, ambient{0.0f}, diffuse{0.0f}, specular{0.0f}, indirect{0.0f};
  glm::vec3 diffuseU{0.0f}, specularU{0.0f};
  glm::vec3 reflected{0.0f}, reflection{0.0f};
  float keep = 1.0f;
  glm::vec3 local() const { return emission + ambient + diffuse + specular + indirect; }
  glm::vec3 beauty() const { return keep * local() + reflection; }
};

// What the first hit needs beyond the beauty of deeper hits.
struct FirstHitDemand {
  bool ambientAndEmission, lights, shadows, unshadowed, reflection, indirect;
  int indirectSamples;
  // The first hit takes every shadow sample of an area light; deeper hits, averaged over many
  // paths anyway, take one.
  bool allShadowSamples;
  // Per light, shadowed and weighted by keep; null when no light group is wanted.
  std::vector<glm::vec3>* lightDiffuse;
  std::vector<glm::vec3>* lightSpecular;
};

glm::vec3 sampleCosineHemisphere(const glm::vec3& N, float u1, float u2) {
  const glm::vec3 a = std::fabs(N.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
  const glm::vec3 t = glm::normalize(glm::cross(a, N));
  const glm::vec3 b = glm::cross(N, t);
  const float r = std::sqrt(u1), phi = 2.0f * glm::pi<float>() * u2;
  return r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(std::max(0.0f, 1.0f - u1)) * N;
}

// Everything a ray needs to find and shade what it sees, shared by the camera rays' first hits
// and by the reflection and indirect rays below them.
class Integrator {
 public:
  Integrator(const Scene& scene, const EmbreeScene& geometry, const Textures& textures,
             const std::vector<const Light*>& lights, const glm::vec3& Ia)
      : scene_(scene), geometry_(geometry), textures_(textures), lights_(lights), Ia_(Ia) {}

  shading::SurfacePoint surfacePoint(const Surface& surf, const Object& obj, const Material& mat,
                                     const glm::vec3& dir) const {
    shading::SurfacePoint sp;
    sp.N = surf.N;
    sp.V = -dir;
    sp.T = surf.T;
    sp.Cs = mat.Cs * textures_.lookup(mat.texture.empty() ? -1 : obj.material, surf.uv);
    return sp;
  }

  // Shades a hit. `demand` says what to evaluate; deeper hits ask for everything the beauty uses.
  Shading shade(const Surface& surf, const shading::SurfacePoint& sp, const Material& mat, const Budget& budget,
                const FirstHitDemand& demand, Rng& rng, Counters& count) const {
    Shading sh;
    const shading::Model& model = *mat.model;
    const float cosView = glm::dot(surf.N, sp.V);
    const float reflectWeight = mat.reflection.reflects() ? mat.reflection.weight(cosView) : 0.0f;
    if (mat.reflection.blend) sh.keep = 1.0f - reflectWeight;
    if (demand.ambientAndEmission) {
      sh.emission = model.emission(sp);
      sh.ambient = model.ambient(sp, Ia_);
      count.shader += 2;
    }
    const float eps = 1e-4f * (1.0f + std::max({std::fabs(surf.P.x), std::fabs(surf.P.y), std::fabs(surf.P.z)}));
    const glm::vec3 offsetOrigin = surf.P + eps * surf.Ng;
    if (demand.lights && model.usesLights()) {
      for (size_t li = 0; li < lights_.size(); ++li) {
        const Light& light = *lights_[li];
        shading::LightSample ls;
        float dist;
        if (!light.illuminate(surf.P, ls, dist)) continue;
        if (!(glm::dot(surf.N, ls.L) > 0.0f)) continue;  // RenderMan's illuminance cone
        const shading::Response r = model.illuminate(sp, ls);
        ++count.shader;
        if (r.diffuse == glm::vec3(0.0f) && r.specular == glm::vec3(0.0f)) continue;
        if (demand.unshadowed) {
          sh.diffuseU += r.diffuse;
          sh.specularU += r.specular;
        }
        if (!demand.shadows) continue;
        const float visible =
            light.castShadows
                ? visibility(light, demand.allShadowSamples ? light.shadowSamples : 1, surf, offsetOrigin, eps, ls, dist,
                             rng, count)
                : 1.0f;
        if (visible == 0.0f) continue;
        sh.diffuse += visible * r.diffuse;
        sh.specular += visible * r.specular;
        if (demand.lightDiffuse) {
          (*demand.lightDiffuse)[li] += sh.keep * visible * r.diffuse;
          (*demand.lightSpecular)[li] += sh.keep * visible * r.specular;
        }
      }
    }
    if (demand.indirect && budget.indirect > 0 && model.usesLights()) {
      const int n = demand.indirectSamples;
      glm::vec3 gathered(0.0f);
      for (int k = 0; k < n; ++k) {
        // Stratified in the cosine-weighted radius, jittered around the normal.
        const glm::vec3 dir = sampleCosineHemisphere(surf.N, (float(k) + rng.uniform()) / float(n), rng.uniform());
        const float cosN = glm::dot(dir, surf.N);
        ++count.indirect;
        // A direction below the true surface (smooth normals) sees the surface's own inside.
        if (!(glm::dot(dir, surf.Ng) > 0.0f) || !(cosN > 1e-6f)) continue;
        const glm::vec3 Li = radiance(offsetOrigin, dir, {budget.reflection, budget.indirect - 1}, rng, count);
        // With directions drawn ∝ cos θ / π the estimator of (1/π)∫ response(ω, Li) dω is
        // response(ω, Li) / cos θ: for Lambert, Kd·Cs·Li.
        gathered += model.illuminate(sp, {dir, Li}).diffuse / cosN;
        ++count.shader;
      }
      sh.indirect = gathered / float(n);
    }
    if (demand.reflection && reflectWeight > 0.0f && budget.reflection > 0) {
      const glm::vec3 R = glm::reflect(-sp.V, surf.N);
      if (glm::dot(R, surf.Ng) > 0.0f) {
        ++count.reflection;
        sh.reflected = radiance(offsetOrigin, R, {budget.reflection - 1, budget.indirect}, rng, count);
      }
      sh.reflection = reflectWeight * mat.reflection.colour * sh.reflected;
    }
    return sh;
  }

  // The beauty seen along a secondary ray.
  glm::vec3 radiance(const glm::vec3& origin, const glm::vec3& dir, const Budget& budget, Rng& rng,
                     Counters& count) const {
    Hit hit;
    if (!geometry_.intersect(origin, dir, 0.0f, std::numeric_limits<float>::infinity(), hit))
      return scene_.background;
    const Object& obj = scene_.objects[hit.object];
    const Material& mat = scene_.materials[obj.material];
    const Surface surf = surfaceAt(obj, hit, origin, dir, !mat.texture.empty());
    const shading::SurfacePoint sp = surfacePoint(surf, obj, mat, dir);
    const FirstHitDemand everything{true, true, true, false, true, true, 1, false, nullptr, nullptr};
    const Shading sh = shade(surf, sp, mat, budget, everything, rng, count);
    return sh.beauty();
  }

 private:
  // The fraction of the light's shadow rays that reach it.
  float visibility(const Light& light, int samples, const Surface& surf, const glm::vec3& origin, float eps,
                   const shading::LightSample& ls, float dist, Rng& rng, Counters& count) const {
    const int n = light.isArea() ? samples : 1;
    int reached = 0;
    for (int k = 0; k < n; ++k) {
      glm::vec3 dir = ls.L;
      float length = dist;
      if (light.isArea()) light.shadowRay(surf.P, ls, dist, (float(k) + rng.uniform()) / float(n), rng.uniform(), dir, length);
      ++count.shadow;
      const float tfar = std::isinf(length) ? length : length * (1.0f - 1e-4f) - eps;
      if (!geometry_.occluded(origin, dir, 0.0f, tfar)) ++reached;
    }
    return float(reached) / float(n);
  }

  const Scene& scene_;
  const EmbreeScene& geometry_;
  const Textures& textures_;
  const std::vector<const Light*>& lights_;
  glm::vec3 Ia_;
};

// A pixel's sums over its samples.
struct PixelSum {
  glm::vec3 beauty{0}, ambient{0}, emission{0}, background{0}, diffuse{0}, specular{0}, reflection{0}, indirect{0};
  glm::vec3 diffuseU{0}, specularU{0}, local{0}, reflected{0}, albedo{0};
  glm::vec3 N{0}, P{0};
  float alpha = 0, depth = 0;
  int hits = 0;
  // The materials the samples hit, with counts, for the majority that labels the pixel.
  int materialIds[8];
  int materialCounts[8];
  int materialsSeen = 0;
  void clear(size_t nLights, std::vector<glm::vec3>& ld, std::vector<glm::vec3>& ls) {
    *this = PixelSum();
    ld.assign(nLights, glm::vec3(0));
    ls.assign(nLights, glm::vec3(0));
  }
  void countMaterial(int id) {
    for (int i = 0; i < materialsSeen; ++i)
      if (materialIds[i] == id) {
        ++materialCounts[i];
        return;
      }
    if (materialsSeen == 8) return;  // a pixel of more than 8 materials keeps the first 8
    materialIds[materialsSeen] = id;
    materialCounts[materialsSeen++] = 1;
  }
  float majorityMaterial() const {
    int best = -1, bestCount = 0;
    for (int i = 0; i < materialsSeen; ++i)
      if (materialCounts[i] > bestCount || (materialCounts[i] == bestCount && materialIds[i] < best)) {
        best = materialIds[i];
        bestCount = materialCounts[i];
      }
    return float(best);
  }
};

}  // namespace

std::vector<std::string> availablePasses(const Scene& scene) {
  std::vector<std::string> out;
  for (int l = 0; l <= kLastColourPass; ++l) out.push_back(kLayerNames[l]);
  for (const Light* l : directLights(scene)) {
    out.push_back("diffuse_" + l->name);
    out.push_back("specular_" + l->name);
  }
  for (int l = kAlbedo; l < kFixedLayers; ++l) out.push_back(kLayerNames[l]);
  return out;
}

std::vector<std::string> passChannels(const Scene& scene) {
  std::vector<std::string> out;
  for (const auto& pass : availablePasses(scene)) {
    int fixed = -1;
    for (int l = 0; l < kFixedLayers; ++l)
      if (pass == kLayerNames[l]) fixed = l;
    for (const auto& c : layerChannels(fixed)) out.push_back(pass == "beauty" ? c : pass + "." + c);
  }
  return out;
}

RenderResult render(const Scene& scene, const RenderOptions& options) {
  Camera cam = scene.camera;
  if (options.width > 0 || options.height > 0) {
    if (options.width <= 0 || options.height <= 0)
      throw Error("render size must be WxH with both positive, got " + std::to_string(options.width) + "x" +
                  std::to_string(options.height));
    cam.width = options.width;
    cam.height = options.height;
  }
  const int spp = options.spp > 0 ? options.spp : scene.settings.spp;
  const Plan plan = makePlan(scene, options.passes);
  const auto lights = directLights(scene);
  const size_t nLights = lights.size();
  glm::vec3 Ia(0.0f);
  for (const auto& l : scene.lights) Ia += l.ambient();

  RenderResult result;
  RenderStats& stats = result.stats;
  stats.width = cam.width;
  stats.height = cam.height;
  stats.spp = spp;

  auto t0 = std::chrono::steady_clock::now();
  EmbreeScene geometry(scene);
  std::vector<std::string> textureFiles;
  for (const auto& m : scene.materials) textureFiles.push_back(m.texture);
  Textures textures(textureFiles);
  auto t1 = std::chrono::steady_clock::now();
  stats.buildSeconds = std::chrono::duration<double>(t1 - t0).count();
  const Integrator integrator(scene, geometry, textures, lights, Ia);

  const size_t npix = size_t(cam.width) * size_t(cam.height);
  // Output planes, allocated only for the layers asked for.
  std::vector<std::vector<float>> planes;
  std::vector<std::pair<std::string, size_t>> planeNames;
  auto allocate = [&](const std::string& layer, const std::vector<std::string>& chans) {
    size_t first = planes.size();
    for (const auto& c : chans) {
      planes.emplace_back(npix, 0.0f);
      planeNames.emplace_back(layer == "beauty" ? c : layer + "." + c, planes.size() - 1);
    }
    return first;
  };
  size_t base[kFixedLayers];
  std::fill(base, base + kFixedLayers, SIZE_MAX);
  std::vector<size_t> baseLD(nLights, SIZE_MAX), baseLS(nLights, SIZE_MAX);
  // File order: availablePasses' order.
  for (int l = 0; l <= kLastColourPass; ++l)
    if (plan.want[l]) base[l] = allocate(kLayerNames[l], layerChannels(l));
  for (size_t i = 0; i < nLights; ++i) {
    if (plan.wantLightDiffuse[i]) baseLD[i] = allocate("diffuse_" + lights[i]->name, {"R", "G", "B"});
    if (plan.wantLightSpecular[i]) baseLS[i] = allocate("specular_" + lights[i]->name, {"R", "G", "B"});
  }
  for (int l = kAlbedo; l < kFixedLayers; ++l)
    if (plan.want[l]) base[l] = allocate(kLayerNames[l], layerChannels(l));

  const int tilesX = (cam.width + kTileSize - 1) / kTileSize, tilesY = (cam.height + kTileSize - 1) / kTileSize;
  const int nTiles = tilesX * tilesY;
  Progress progress("render", size_t(nTiles), options.progress);
  std::atomic<uint64_t> primaryRays{0}, shadowRays{0}, shaderCalls{0}, reflectionRays{0}, indirectRays{0};

  const CameraFrame camFrame = cam.frame();
  const glm::vec3 forward = camFrame.forward;
  const float invSpp = 1.0f / float(spp);

  auto renderTile = [&](int tile) {
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    Counters count;
    const int tx = tile % tilesX, ty = tile / tilesX;
    const int x0 = tx * kTileSize, y0 = ty * kTileSize;
    const int x1 = std::min(cam.width, x0 + kTileSize), y1 = std::min(cam.height, y0 + kTileSize);
    PixelSum sum;
    std::vector<glm::vec3> lightD, lightS;
    const FirstHitDemand demand{plan.ambientAndEmission,
                                plan.lights,
                                plan.shadows,
                                plan.unshadowed,
                                plan.reflection,
                                plan.indirect,
                                scene.settings.indirectSamples,
                                true,
                                plan.perLight ? &lightD : nullptr,
                                plan.perLight ? &lightS : nullptr};
    std::vector<uint32_t> strata(static_cast<size_t>(spp)), lensStrataU, lensStrataV;
    const bool thinLens = camFrame.apertureRadius > 0.0f;
    if (thinLens) {
      lensStrataU.resize(static_cast<size_t>(spp));
      lensStrataV.resize(static_cast<size_t>(spp));
    }
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) {
        const size_t pixel = size_t(y) * size_t(cam.width) + size_t(x);
        sum.clear(nLights, lightD, lightS);
        Rng rng(uint64_t(pixel) ^ (uint64_t(options.seed) << 40));
        // Latin-hypercube stratification: one sample per column stratum and per row stratum.
        std::iota(strata.begin(), strata.end(), 0u);
        for (int i = spp - 1; i > 0; --i) std::swap(strata[i], strata[rng.next() % uint32_t(i + 1)]);
        if (thinLens) {
          // The lens gets its own Latin hypercube, decorrelated from the film position's.
          for (auto* lensStrata : {&lensStrataU, &lensStrataV}) {
            std::iota(lensStrata->begin(), lensStrata->end(), 0u);
            for (int i = spp - 1; i > 0; --i) std::swap((*lensStrata)[i], (*lensStrata)[rng.next() % uint32_t(i + 1)]);
          }
        }
        for (int s0 = 0; s0 < spp; s0 += 8) {
          // A pixel's samples are traced together, eight to an Embree packet.
          const int n = std::min(8, spp - s0);
          glm::vec3 origins[8], dirs[8];
          float tnear[8], tfar[8];
          Hit hits[8];
          bool found[8];
          for (int k = 0; k < n; ++k) {
            float fx = 0.5f, fy = 0.5f;
            if (spp > 1) {
              fx = (float(s0 + k) + rng.uniform()) * invSpp;
              fy = (float(strata[s0 + k]) + rng.uniform()) * invSpp;
            }
            Ray ray;
            if (thinLens) {
              float lu = 0.5f, lv = 0.5f;
              if (spp > 1) {
                lu = (float(lensStrataU[s0 + k]) + rng.uniform()) * invSpp;
                lv = (float(lensStrataV[s0 + k]) + rng.uniform()) * invSpp;
              }
              ray = camFrame.lensRay(float(x) + fx, float(y) + fy, lu, lv);
            } else {
              ray = camFrame.ray(float(x) + fx, float(y) + fy);
            }
            const float cosAxis = glm::dot(ray.direction, forward);
            origins[k] = ray.origin;
            dirs[k] = ray.direction;
            tnear[k] = cam.near / cosAxis;
            tfar[k] = cam.far / cosAxis;
          }
          count.primary += uint64_t(n);
          if (n == 1)
            found[0] = geometry.intersect(origins[0], dirs[0], tnear[0], tfar[0], hits[0]);
          else
            geometry.intersect8(origins, dirs, tnear, tfar, n, hits, found);
          for (int k = 0; k < n; ++k) {
            const Hit& hit = hits[k];
            if (!found[k]) {
              if (plan.background) {
                sum.background += scene.background;
                sum.beauty += scene.background;
              }
              continue;
            }
            const Object& obj = scene.objects[hit.object];
            const Material& mat = scene.materials[obj.material];
            const Surface surf = surfaceAt(obj, hit, origins[k], dirs[k], !mat.texture.empty());
            sum.alpha += 1.0f;
            sum.hits += 1;
            sum.N += surf.N;
            sum.P += surf.P;
            sum.depth += glm::dot(surf.P - cam.position, forward);
            sum.countMaterial(obj.material);
            if (!plan.albedo) continue;
            const shading::SurfacePoint sp = integrator.surfacePoint(surf, obj, mat, dirs[k]);
            sum.albedo += sp.Cs;
            if (!plan.shade) continue;

            const Shading sh = integrator.shade(surf, sp, mat, plan.firstHit, demand, rng, count);
            // Passes as they enter the beauty: a blended material's local parts carry its keep.
            const float keep = sh.keep;
            sum.emission += keep * sh.emission;
            sum.ambient += keep * sh.ambient;
            sum.diffuse += keep * sh.diffuse;
            sum.specular += keep * sh.specular;
            sum.indirect += keep * sh.indirect;
            sum.diffuseU += keep * sh.diffuseU;
            sum.specularU += keep * sh.specularU;
            sum.reflection += sh.reflection;
            sum.reflected += sh.reflected;
            sum.local += sh.local();
            sum.beauty += sh.beauty();
          }
        }

        auto put3 = [&](size_t b, const glm::vec3& v) {
          if (b == SIZE_MAX) return;
          planes[b][pixel] = v.x;
          planes[b + 1][pixel] = v.y;
          planes[b + 2][pixel] = v.z;
        };
        if (base[kBeauty] != SIZE_MAX) {
          put3(base[kBeauty], sum.beauty * invSpp);
          planes[base[kBeauty] + 3][pixel] = sum.alpha * invSpp;
        }
        put3(base[kAmbient], sum.ambient * invSpp);
        put3(base[kDiffuse], sum.diffuse * invSpp);
        put3(base[kSpecular], sum.specular * invSpp);
        put3(base[kReflection], sum.reflection * invSpp);
        put3(base[kIndirect], sum.indirect * invSpp);
        put3(base[kEmission], sum.emission * invSpp);
        put3(base[kBackground], sum.background * invSpp);
        put3(base[kDiffuseUnshadowed], sum.diffuseU * invSpp);
        put3(base[kSpecularUnshadowed], sum.specularU * invSpp);
        put3(base[kLocal], sum.local * invSpp);
        put3(base[kReflected], sum.reflected * invSpp);
        put3(base[kAlbedo], sum.albedo * invSpp);
        for (size_t li = 0; li < nLights; ++li) {
          put3(baseLD[li], lightD[li] * invSpp);
          put3(baseLS[li], lightS[li] * invSpp);
        }
        // Data passes average the samples that hit something: a mean with the background would
        // be a point in mid-air and a normal of no surface.
        const float invHits = sum.hits ? 1.0f / float(sum.hits) : 0.0f;
        // One hit: its normal as shaded, not renormalised, so a relight from N reproduces the
        // render to the last bit (sharp lobes amplify a rounding change of N).
        const float nl = glm::length(sum.N);
        put3(base[kN], sum.hits == 1 ? sum.N : nl > 0 ? sum.N / nl : glm::vec3(0.0f));
        put3(base[kP], sum.P * invHits);
        const float depth = sum.hits ? sum.depth * invHits : cam.far;
        if (base[kDepth] != SIZE_MAX) planes[base[kDepth]][pixel] = depth;
        if (base[kZdepth] != SIZE_MAX)
          planes[base[kZdepth]][pixel] = std::clamp(1.0f - (depth - cam.near) / (cam.far - cam.near), 0.0f, 1.0f);
        if (base[kMaterial] != SIZE_MAX) planes[base[kMaterial]][pixel] = sum.majorityMaterial();
      }
    }
    primaryRays += count.primary;
    shadowRays += count.shadow;
    shaderCalls += count.shader;
    reflectionRays += count.reflection;
    indirectRays += count.indirect;
    progress.advance();
  };

  const int threads = options.threads > 0 ? options.threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int>(0, nTiles, 1), [&](const tbb::blocked_range<int>& r) {
      for (int t = r.begin(); t < r.end(); ++t) renderTile(t);
    });
  });
  progress.finish();
  auto t2 = std::chrono::steady_clock::now();
  stats.renderSeconds = std::chrono::duration<double>(t2 - t1).count();
  stats.primaryRays = primaryRays;
  stats.shadowRays = shadowRays;
  stats.shaderCalls = shaderCalls;
  stats.reflectionRays = reflectionRays;
  stats.indirectRays = indirectRays;

  Image image(cam.width, cam.height);
  for (auto& [name, index] : planeNames) image.addChannel(name, std::move(planes[index]));
  image.camera = cam;
  nlohmann::json materials = nlohmann::json::array();
  for (const auto& m : scene.materials) materials.push_back(m.json);
  image.attributes["prism:materials"] = materials.dump();
  image.attributes["prism:lights"] = scene.lightsJson.is_null() ? "[]" : scene.lightsJson.dump();
  result.image = std::move(image);
  return result;
}

}  // namespace prism
