#include "renderer/integrator.h"

#include "core/shading/rules.h"
#include "renderer/photon_map.h"
#include "renderer/shutter.h"

#include <algorithm>
#include <cmath>
#include <glm/geometric.hpp>
#include <glm/gtc/constants.hpp>
#include <glm/matrix.hpp>
#include <limits>

namespace prism::renderer {

glm::vec3 sampleCosineHemisphere(const glm::vec3& N, float u1, float u2) {
  const glm::vec3 t = shading::fallbackTangent(N);
  const glm::vec3 b = glm::cross(N, t);
  const float r = std::sqrt(u1), phi = 2.0f * glm::pi<float>() * u2;
  return r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(std::max(0.0f, 1.0f - u1)) * N;
}

Surface surfaceAt(const Object& o, const Hit& hit, const glm::vec3& org, const glm::vec3& dir, bool wantUV, float time,
                  const std::optional<glm::mat4>& moved) {
  Surface s;
  s.uv = glm::vec2(0.0f);
  s.P = org + hit.t * dir;
  s.time = time;
  if (o.type == ShapeType::Sphere) {
    glm::vec3 center = o.center;
    glm::mat3 frame = o.frame;
    if (moved) {
      center = glm::vec3(*moved * glm::vec4(o.center, 1.0f));
      // Interpolated steps of a turn are a turn and a slight shrink: the frame is kept orthonormal.
      for (int c = 0; c < 3; ++c) frame[c] = glm::normalize(glm::mat3(*moved) * o.frame[c]);
    }
    s.Ng = glm::normalize(s.P - center);
    s.N = s.Ng;
    if (wantUV) {
      // uv from the sphere's own frame: u around its y axis, v from pole to pole.
      const glm::vec3 local = glm::transpose(frame) * s.Ng;
      const float phi = std::atan2(local.z, local.x);
      s.uv = {0.5f + phi / (2.0f * glm::pi<float>()),
              0.5f + std::asin(std::clamp(local.y, -1.0f, 1.0f)) / glm::pi<float>()};
    }
    // The direction of increasing u: around the sphere's own y axis.
    s.T = glm::cross(s.Ng, frame[1]);
  } else {
    const TriangleMesh& m = o.mesh;
    const uint32_t i0 = m.indices[3 * hit.primitive], i1 = m.indices[3 * hit.primitive + 1],
                   i2 = m.indices[3 * hit.primitive + 2];
    const float w = 1.0f - hit.u - hit.v;
    // Embree's Ng is of the triangle where it is at the ray's time; the vertex normals and the edge
    // are the frame's, turned with it.
    s.Ng = glm::normalize(hit.Ng);
    if (m.normals.empty()) {
      s.N = s.Ng;
    } else {
      const glm::vec3 n = w * m.normals[i0] + hit.u * m.normals[i1] + hit.v * m.normals[i2];
      s.N = glm::normalize(moved ? glm::transpose(glm::inverse(glm::mat3(*moved))) * n : n);
    }
    if (wantUV) s.uv = w * m.uvs[i0] + hit.u * m.uvs[i1] + hit.v * m.uvs[i2];
    const glm::vec3 e = m.positions[i1] - m.positions[i0];
    s.T = glm::normalize(moved ? glm::mat3(*moved) * e : e);
  }
  if (glm::dot(s.Ng, dir) > 0) s.Ng = -s.Ng;
  if (glm::dot(s.N, dir) > 0) s.N = -s.N;
  // Keep the tangent in the shading plane.
  s.T = s.T - glm::dot(s.T, s.N) * s.N;
  const float tl = glm::length(s.T);
  s.T = tl > 1e-6f ? s.T / tl : shading::fallbackTangent(s.N);
  return s;
}

bool HitDemand::castsShadows() const {
  return std::find(lights.begin(), lights.end(), LightUse::Shadowed) != lights.end();
}

HitDemand HitDemand::deeperHit(size_t lightCount) {
  HitDemand d;
  d.ambientAndEmission = true;
  d.reflection = true;
  d.indirect = true;
  d.indirectSamples = 1;
  d.lights.assign(lightCount, LightUse::Shadowed);
  return d;
}

bool shadowRaysDrawRandomNumbers(const Light& light) {
  return light.castShadows && light.isArea();
}

Integrator::Integrator(const Scene& scene, const EmbreeScene& geometry, const Textures& textures,
                       const std::vector<const Light*>& lights, const glm::vec3& Ia, const Shutter* shutter)
    : scene_(scene),
      geometry_(geometry),
      textures_(textures),
      lights_(lights),
      Ia_(Ia),
      deeperHit_(HitDemand::deeperHit(lights.size())),
      shutter_(shutter) {}

float Integrator::stillTime() const {
  return shutter_ ? shutter_->frameTau() : 0.0f;
}

Surface Integrator::surfaceOf(const Hit& hit, const glm::vec3& origin, const glm::vec3& dir, float time,
                              bool wantUV) const {
  const Object& obj = scene_.objects[hit.object];
  return surfaceAt(obj, hit, origin, dir, wantUV, time,
                   shutter_ ? shutter_->moveAt(hit.object, time) : std::optional<glm::mat4>());
}

Shading Integrator::shade(const Surface& surf, const shading::SurfacePoint& sp, const Material& mat,
                          const Budget& budget, const HitDemand& demand, Sampler& rng, Counters& count) const {
  Shading sh;
  const shading::Model& model = *mat.model;
  const float cosView = glm::dot(surf.N, sp.V);
  const float reflectWeight = mat.reflection.reflects() ? mat.reflection.weight(cosView) : 0.0f;
  if (mat.reflection.blend) sh.keep = shading::keepBeside(reflectWeight);
  if (demand.ambientAndEmission) {
    sh.emission = model.emission(sp);
    sh.ambient = model.ambient(sp, Ia_);
    count.shader += 2;
  }
  const float eps = 1e-4f * (1.0f + std::max({std::fabs(surf.P.x), std::fabs(surf.P.y), std::fabs(surf.P.z)}));
  const RayStart start{eps, surf.P + eps * surf.Ng};
  if (model.usesLights()) addDirectLight(surf, sp, model, demand, start, sh, rng, count);
  if (demand.indirect && budget.indirect > 0 && model.usesLights())
    sh.indirect = indirect(surf, sp, model, budget, demand.indirectSamples, start, rng, count);
  if (demand.reflection && reflectWeight > 0.0f && budget.reflection > 0) {
    sh.reflected = traceReflection(surf, sp, budget, start, rng, count);
    sh.reflection = reflectWeight * mat.reflection.colour * sh.reflected;
  }
  return sh;
}

// Forced into shade(), its one caller, and visibility() into it: left to itself GCC keeps them
// calls, which cost some 2-3% of the renderer's instructions (a call per hit, and per light).
[[gnu::always_inline]] inline void Integrator::addDirectLight(const Surface& surf, const shading::SurfacePoint& sp,
                                                              const shading::Model& model, const HitDemand& demand,
                                                              const RayStart& start, Shading& sh, Sampler& rng,
                                                              Counters& count) const {
  for (size_t li = 0; li < demand.lights.size(); ++li) {
    const LightUse use = demand.lights[li];
    if (use == LightUse::Skip) continue;
    const Light& light = *lights_[li];
    shading::LightSample ls;
    float dist;
    if (!light.illuminate(surf.P, ls, dist)) continue;
    if (!shading::aboveHorizon(surf.N, ls.L)) continue;
    const shading::Response r = model.illuminate(sp, ls);
    ++count.shader;
    if (r.diffuse == glm::vec3(0.0f) && r.specular == glm::vec3(0.0f)) continue;
    if (demand.unshadowed) {
      sh.diffuseU += r.diffuse;
      sh.specularU += r.specular;
    }
    const int samples = demand.allShadowSamples ? light.shadowSamples : 1;
    if (use == LightUse::ShadeOnly) {
      if (demand.castsShadows()) drawShadowSamples(light, rng);
      continue;
    }
    const float visible =
        light.castShadows ? visibility(light, samples, surf, start.origin, start.eps, ls, dist, rng, count) : 1.0f;
    if (visible == 0.0f) continue;
    sh.diffuse += visible * r.diffuse;
    sh.specular += visible * r.specular;
    if (demand.lightGroups) {
      (*demand.lightGroups)[li].diffuse += sh.keep * visible * r.diffuse;
      (*demand.lightGroups)[li].specular += sh.keep * visible * r.specular;
    }
  }
}

glm::vec3 Integrator::indirect(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                               const Budget& budget, int n, const RayStart& start, Sampler& rng,
                               Counters& count) const {
  switch (scene_.settings.indirectMethod) {
    case IndirectMethod::Gather: break;
    case IndirectMethod::Path: return pathIndirect(surf, sp, model, budget, start, rng, count);
    case IndirectMethod::Photon:
      if (budget.lookup || !scene_.settings.photonFinalGather)
        return photons_ ? photons_->estimate(surf, sp, model) : glm::vec3(0.0f);
      return gatherIndirect(surf, sp, model, {budget.reflection, budget.indirect, true}, n, start, rng, count);
  }
  return gatherIndirect(surf, sp, model, budget, n, start, rng, count);
}

glm::vec3 Integrator::pathIndirect(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                                   const Budget& budget, const RayStart& start, Sampler& rng, Counters& count) const {
  const glm::vec3 dir = sampleCosineHemisphere(surf.N, rng.uniform(), rng.uniform());
  const float cosN = glm::dot(dir, surf.N);
  ++count.indirect;
  if (!(glm::dot(dir, surf.Ng) > 0.0f) || !(cosN > 1e-6f)) return glm::vec3(0.0f);
  // Past roulette_depth bounces a path goes on with the probability of what it would carry (the
  // model's response to a unit Li, its albedo for Lambert), and what it brings back is divided by
  // that probability: unbiased, and the dim paths stop early.
  float q = 1.0f;
  if (scene_.settings.indirectDepth - budget.indirect >= scene_.settings.rouletteDepth) {
    const glm::vec3 f = model.illuminate(sp, {dir, glm::vec3(1.0f)}).diffuse / cosN;
    ++count.shader;
    q = std::min(1.0f, std::max({f.x, f.y, f.z}));
    if (!(q > 0.0f) || rng.uniform() >= q) return glm::vec3(0.0f);
  }
  const glm::vec3 Li =
      radiance(start.origin, dir, surf.time, {budget.reflection, budget.indirect - 1, budget.lookup}, rng, count);
  ++count.shader;
  return model.illuminate(sp, {dir, Li}).diffuse / cosN / q;
}

glm::vec3 Integrator::gatherIndirect(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                                     const Budget& budget, int n, const RayStart& start, Sampler& rng,
                                     Counters& count) const {
  glm::vec3 gathered(0.0f);
  const uint32_t pair = rng.reserve();
  for (int k = 0; k < n; ++k) {
    float u1, u2;
    rng.split(pair, uint32_t(n), uint32_t(k), u1, u2);
    const glm::vec3 dir = sampleCosineHemisphere(surf.N, u1, u2);
    const float cosN = glm::dot(dir, surf.N);
    ++count.indirect;
    // A direction below the true surface (smooth normals) sees the surface's own inside.
    if (!(glm::dot(dir, surf.Ng) > 0.0f) || !(cosN > 1e-6f)) continue;
    const glm::vec3 Li =
        radiance(start.origin, dir, surf.time, {budget.reflection, budget.indirect - 1, budget.lookup}, rng, count);
    // With directions drawn ∝ cos θ / π the estimator of (1/π)∫ response(ω, Li) dω is
    // response(ω, Li) / cos θ: for Lambert, Kd·Cs·Li.
    gathered += model.illuminate(sp, {dir, Li}).diffuse / cosN;
    ++count.shader;
  }
  return gathered / float(n);
}

// Black where the mirror direction points below the true surface (smooth normals).
glm::vec3 Integrator::traceReflection(const Surface& surf, const shading::SurfacePoint& sp, const Budget& budget,
                                      const RayStart& start, Sampler& rng, Counters& count) const {
  const glm::vec3 R = glm::reflect(-sp.V, surf.N);
  if (!(glm::dot(R, surf.Ng) > 0.0f)) return glm::vec3(0.0f);
  ++count.reflection;
  return radiance(start.origin, R, surf.time, {budget.reflection - 1, budget.indirect, budget.lookup}, rng, count);
}

glm::vec3 Integrator::radiance(const glm::vec3& origin, const glm::vec3& dir, float time, const Budget& budget,
                               Sampler& rng, Counters& count) const {
  Hit hit;
  if (!geometry_.intersect(origin, dir, 0.0f, std::numeric_limits<float>::infinity(), time, hit))
    return scene_.background;
  const Object& obj = scene_.objects[hit.object];
  const Material& mat = scene_.materials[obj.material];
  const Surface surf = surfaceOf(hit, origin, dir, time, !mat.texture.empty());
  const shading::SurfacePoint sp = surfacePoint(surf, obj, mat, dir);
  return shade(surf, sp, mat, budget, deeperHit_, rng, count).beauty();
}

inline float Integrator::visibility(const Light& light, int samples, const Surface& surf, const glm::vec3& origin,
                                    float eps, const shading::LightSample& ls, float dist, Sampler& rng,
                                    Counters& count) const {
  const int n = light.isArea() ? samples : 1;
  const uint32_t pair = light.isArea() ? rng.reserve() : 0;
  int reached = 0;
  for (int k = 0; k < n; ++k) {
    glm::vec3 dir = ls.L;
    float length = dist;
    if (light.isArea()) {
      float u1, u2;
      rng.split(pair, uint32_t(n), uint32_t(k), u1, u2);
      light.shadowRay(surf.P, ls, dist, u1, u2, dir, length);
    }
    ++count.shadow;
    const float tfar = std::isinf(length) ? length : length * (1.0f - 1e-4f) - eps;
    if (!geometry_.occluded(origin, dir, 0.0f, tfar, surf.time)) ++reached;
  }
  return float(reached) / float(n);
}

void Integrator::drawShadowSamples(const Light& light, Sampler& rng) {
  if (!shadowRaysDrawRandomNumbers(light)) return;
  // The pair visibility() would take for the rays' points on the light, whatever their number.
  rng.reserve();
}

}  // namespace prism::renderer
