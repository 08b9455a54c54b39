#include "renderer/photon_map.h"

#include "core/shading/rules.h"
#include "renderer/integrator.h"
#include "renderer/sampler.h"

#include <nanoflann.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/constants.hpp>
#include <limits>

namespace prism::renderer {

template <class T>
struct PhotonMap::Tree {
  struct Cloud {
    const std::vector<T>& photons;
    size_t kdtree_get_point_count() const { return photons.size(); }
    float kdtree_get_pt(uint32_t i, size_t d) const { return photons[i].P[int(d)]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  };
  using Index = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Cloud>, Cloud, 3, uint32_t>;
  Cloud cloud;
  Index index;
  explicit Tree(const std::vector<T>& photons)
      : cloud{photons}, index(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10)) {}
};

namespace {

constexpr float kPi = glm::pi<float>();

glm::vec3 uniformSphere(float u1, float u2) {
  const float z = 1.0f - 2.0f * u1, s = std::sqrt(std::max(0.0f, 1.0f - z * z)), phi = 2.0f * kPi * u2;
  return {s * std::cos(phi), s * std::sin(phi), z};
}

// Uniform in the cone of half angle acos(cosMax) around unit w.
glm::vec3 uniformCone(const glm::vec3& w, float cosMax, float u1, float u2) {
  const float c = 1.0f - u1 * (1.0f - cosMax), s = std::sqrt(std::max(0.0f, 1.0f - c * c)), phi = 2.0f * kPi * u2;
  const glm::vec3 t = shading::fallbackTangent(w), b = glm::cross(w, t);
  return glm::normalize(c * w + s * (std::cos(phi) * t + std::sin(phi) * b));
}

// Where photons come from: a light, or the sky (light == nullptr).
struct Emitter {
  const Light* light;
};

// A photon leaving an emitter: where from, which way, and (sky only) its power; a light's photon
// gets its power at its first hit, from the light's own illuminate().
struct Emission {
  glm::vec3 origin, dir, power{0.0f};
  float solidAngle = 0.0f;  // point and spot lights: the solid angle the photons fill
  float discArea = 0.0f;    // distant light: the disc the photons cross
};

struct Bounds {
  glm::vec3 centre{0.0f};
  float radius = 1.0f;
};

Emission emit(const Emitter& e, const Bounds& world, const glm::vec3& sky, Sampler& s) {
  Emission out;
  const float u1 = s.uniform(), u2 = s.uniform();
  // A distant light's and the sky's photons cross a disc as wide as the scene's bounding sphere,
  // facing their direction, from outside the sphere.
  const auto fromDisc = [&](const glm::vec3& w) {
    const glm::vec3 t = shading::fallbackTangent(w), b = glm::cross(w, t);
    const float v1 = s.uniform(), v2 = s.uniform();
    const float r = world.radius * std::sqrt(v1), phi = 2.0f * kPi * v2;
    out.origin = world.centre - 2.0f * world.radius * w + r * (std::cos(phi) * t + std::sin(phi) * b);
    out.dir = w;
    out.discArea = kPi * world.radius * world.radius;
  };
  if (!e.light) {
    fromDisc(uniformSphere(u1, u2));
    // Uniform radiance B from every direction: B·πR²·4π of flux, over π (see photon_map.h).
    out.power = 4.0f * kPi * world.radius * world.radius * sky;
    return out;
  }
  const Light& l = *e.light;
  switch (l.type) {
    case LightType::Distant: fromDisc(glm::normalize(l.to - l.from)); break;
    case LightType::Spot:
      out.origin = l.from;
      out.dir = uniformCone(glm::normalize(l.to - l.from), l.cosOutside, u1, u2);
      out.solidAngle = 2.0f * kPi * (1.0f - l.cosOutside);
      break;
    default:
      out.origin = l.from;
      out.dir = uniformSphere(u1, u2);
      out.solidAngle = 4.0f * kPi;
      break;
  }
  return out;
}

struct ShootContext {
  const Scene& scene;
  const EmbreeScene& geometry;
  const Integrator& integrator;
  Bounds world;
  int maxLevel;
  float perPhoton;  // 1 / photons per emitter
};

// One photon's path; what it leaves behind goes to `out`.
void trace(const ShootContext& c, const Emitter& e, Sampler& s, std::vector<Photon>& out) {
  Emission em = emit(e, c.world, c.scene.background, s);
  glm::vec3 origin = em.origin, dir = em.dir, power = em.power * c.perPhoton;
  int level = e.light ? 0 : 1;
  for (;;) {
    Hit hit;
    // Photons are shot once for the whole shutter, at the frame's time (Integrator::stillTime).
    const float time = c.integrator.stillTime();
    if (!c.geometry.intersect(origin, dir, 0.0f, std::numeric_limits<float>::infinity(), time, hit)) return;
    const Object& obj = c.scene.objects[hit.object];
    const Material& mat = c.scene.materials[obj.material];
    const shading::Model& model = *mat.model;
    if (!model.usesLights()) return;
    const Surface surf = c.integrator.surfaceOf(hit, origin, dir, time, !mat.texture.empty());
    shading::SurfacePoint sp = c.integrator.surfacePoint(surf, obj, mat, dir);
    glm::vec3 wi = -dir;
    if (level == 0) {
      // The light's own falloff and cone, as its direct light gives this point: a photon's power
      // is Cl·d² per unit solid angle (Cl per unit area of the disc, for a distant light).
      shading::LightSample ls;
      float d;
      if (!e.light->illuminate(surf.P, ls, d)) return;
      power = (em.solidAngle > 0.0f ? em.solidAngle * d * d : em.discArea) * c.perPhoton * ls.Cl;
      wi = ls.L;
    } else {
      out.push_back({surf.P, power, wi, surf.N});
    }
    if (level >= c.maxLevel) return;
    const float cosIn = glm::dot(surf.N, wi);
    if (!(cosIn > 1e-6f)) return;
    const glm::vec3 wo = sampleCosineHemisphere(surf.N, s.uniform(), s.uniform());
    if (!(glm::dot(wo, surf.Ng) > 0.0f)) return;
    // Drawn ∝ cos θ_o / π, the photon carries the model's response to a unit Cl·cos θ_i: for
    // Lambert, its albedo Kd·Cs.
    sp.V = wo;
    glm::vec3 f = model.illuminate(sp, {wi, glm::vec3(1.0f / cosIn)}).diffuse;
    if (mat.reflection.blend && mat.reflection.reflects())
      f *= shading::keepBeside(mat.reflection.weight(glm::dot(surf.N, wo)));
    power *= f;
    const float q = std::min(1.0f, std::max({f.x, f.y, f.z}));
    if (!(q > 0.0f)) return;
    if (q < 1.0f) {
      if (s.uniform() >= q) return;
      power /= q;
    }
    const float eps = 1e-4f * (1.0f + std::max({std::fabs(surf.P.x), std::fabs(surf.P.y), std::fabs(surf.P.z)}));
    origin = surf.P + eps * surf.Ng;
    dir = wo;
    ++level;
  }
}

}  // namespace

PhotonMap::PhotonMap(const Scene& scene, const EmbreeScene& geometry, const Integrator& integrator,
                     const std::vector<const Light*>& lights, const PhotonSettings& settings)
    : settings_(settings) {
  std::vector<Emitter> emitters;
  for (const Light* l : lights)
    if (l->type != LightType::Ambient && l->intensity > 0.0f && l->colour != glm::vec3(0.0f)) emitters.push_back({l});
  if (scene.background != glm::vec3(0.0f)) emitters.push_back({nullptr});
  glm::vec3 lo, hi;
  if (emitters.empty() || settings.maxLevel < 1 || !geometry.bounds(lo, hi)) return;
  Bounds world{0.5f * (lo + hi), std::max(0.5f * glm::length(hi - lo), 1e-3f)};
  const size_t perEmitter = std::max<size_t>(1, size_t(settings.count) / emitters.size());
  const ShootContext context{scene, geometry, integrator, world, settings.maxLevel, 1.0f / float(perEmitter)};
  shot_ = perEmitter * emitters.size();
  constexpr size_t kChunk = 2048;
  const size_t chunks = (shot_ + kChunk - 1) / kChunk;
  std::vector<std::vector<Photon>> stored(chunks);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, chunks, 1), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t chunk = r.begin(); chunk < r.end(); ++chunk)
      for (size_t i = chunk * kChunk; i < std::min(shot_, (chunk + 1) * kChunk); ++i) {
        const size_t e = i / perEmitter;
        // Each emitter's photons are one Sobol sequence: its directions and disc points stratified.
        Sampler s(sobol::mix64(settings.seed) ^ (0xF07005ull << 32) ^ e, uint32_t(i % perEmitter));
        trace(context, emitters[e], s, stored[chunk]);
      }
  });
  size_t total = 0;
  for (const auto& v : stored) total += v.size();
  photons_.reserve(total);
  for (const auto& v : stored) photons_.insert(photons_.end(), v.begin(), v.end());
  buildIndex();
}

PhotonMap::PhotonMap(std::vector<Photon> photons, const PhotonSettings& settings)
    : photons_(std::move(photons)), shot_(photons_.size()), settings_(settings) {
  buildIndex();
}

void PhotonMap::buildIndex() {
  if (photons_.empty()) return;
  tree_ = std::make_unique<Tree<Photon>>(photons_);
  if (!settings_.precompute) return;
  irradiance_.resize((photons_.size() + 3) / 4);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, irradiance_.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const Photon& p = photons_[4 * i];
      irradiance_[i] = {p.P, p.N, irradiance(p.P, p.N)};
    }
  });
  irradianceTree_ = std::make_unique<Tree<Irradiance>>(irradiance_);
}

PhotonMap::~PhotonMap() = default;

size_t PhotonMap::gather(const glm::vec3& P, const uint32_t*& ids, float& r2) const {
  thread_local std::vector<std::pair<uint32_t, float>> found;
  thread_local std::vector<uint32_t> index;
  thread_local std::vector<float> dist2;
  const float query[3] = {P.x, P.y, P.z};
  if (settings_.radius > 0.0f) {
    found.clear();
    r2 = settings_.radius * settings_.radius;
    tree_->index.radiusSearch(query, r2, found, nanoflann::SearchParams(32, 0.0f, false));
    // In index order, so the sum's rounding does not depend on the tree's traversal.
    std::sort(found.begin(), found.end());
    index.resize(found.size());
    for (size_t i = 0; i < found.size(); ++i) index[i] = found[i].first;
    ids = index.data();
    return index.size();
  }
  const size_t k = size_t(settings_.nearest);
  index.resize(k);
  dist2.resize(k);
  const size_t n = tree_->index.knnSearch(query, k, index.data(), dist2.data());
  ids = index.data();
  if (n < 2) return 0;
  // The k−1 photons inside the sphere through the k-th: for photons of a uniform density ρ,
  // E[(k−1)/(π r_k²)] = ρ, where the k photons over π r_k² would be k/(k−1) too bright.
  r2 = dist2[n - 1];
  return n - 1;
}

glm::vec3 PhotonMap::irradiance(const glm::vec3& P, const glm::vec3& N) const {
  const uint32_t* ids;
  float r2 = 0.0f;
  const size_t n = gather(P, ids, r2);
  if (!(r2 > 0.0f)) return glm::vec3(0.0f);
  glm::vec3 sum(0.0f);
  for (size_t i = 0; i < n; ++i) {
    const Photon& p = photons_[ids[i]];
    if (glm::dot(p.N, N) >= 0.5f && glm::dot(N, p.wi) > 1e-6f) sum += p.power;
  }
  return sum / (kPi * r2);
}

glm::vec3 PhotonMap::estimate(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model) const {
  if (!tree_) return glm::vec3(0.0f);
  if (irradianceTree_) {
    constexpr size_t kCandidates = 8;
    uint32_t index[kCandidates];
    float dist2[kCandidates];
    const float query[3] = {surf.P.x, surf.P.y, surf.P.z};
    const size_t n = irradianceTree_->index.knnSearch(query, kCandidates, index, dist2);
    for (size_t i = 0; i < n; ++i) {
      const Irradiance& e = irradiance_[index[i]];
      if (glm::dot(e.N, surf.N) < 0.5f) continue;
      return model.illuminate(sp, {surf.N, e.E}).diffuse;
    }
    return glm::vec3(0.0f);
  }
  const uint32_t* ids;
  float r2 = 0.0f;
  const size_t use = gather(surf.P, ids, r2);
  if (!(r2 > 0.0f)) return glm::vec3(0.0f);
  const float invArea = 1.0f / (kPi * r2);
  glm::vec3 sum(0.0f);
  for (size_t i = 0; i < use; ++i) {
    const Photon& p = photons_[ids[i]];
    // Photons of another surface orientation (the other side of a thin wall, the wall at a
    // corner) are not this surface's light.
    if (glm::dot(p.N, surf.N) < 0.5f) continue;
    const float cosIn = glm::dot(surf.N, p.wi);
    if (!(cosIn > 1e-6f)) continue;
    sum += model.illuminate(sp, {p.wi, p.power * (invArea / cosIn)}).diffuse;
  }
  return sum;
}

}  // namespace prism::renderer
