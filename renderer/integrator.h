#pragma once
// The shading of a ray's hit, shared by the camera rays' first hits and by the reflection and
// indirect rays below them. What a first hit evaluates is the plan's choice (HitDemand); a deeper
// hit evaluates everything the beauty uses.
#include "core/shading/model.h"
#include "renderer/embree_scene.h"
#include "renderer/sampler.h"
#include "renderer/scene.h"
#include "renderer/textures.h"

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <cstdint>
#include <optional>
#include <vector>

namespace prism::renderer {

class PhotonMap;
class Shutter;

// How many more bounces of each kind a path may take, and (photon map) whether this hit is one a
// final gather's ray reached, where the map is looked up instead of gathering again.
struct Budget {
  int reflection;
  int indirect;
  bool lookup = false;
};

// A direction about unit N drawn with density cos θ / π from (u1, u2) in [0,1)².
glm::vec3 sampleCosineHemisphere(const glm::vec3& N, float u1, float u2);

struct Surface {
  glm::vec3 P, N, Ng;  // N and Ng faced toward the viewer
  glm::vec2 uv;
  glm::vec3 T;
  float time = 0.0f;  // the shutter time of the ray that met it, which its own rays keep
};

// The shading geometry at a hit of a ray at shutter time `time`. uv is computed only for textured
// materials (it costs an atan2 and an asin on spheres). `moved`: the object's transform at that
// time from its frame placement (Shutter::moveAt), none where it holds still; the object's own
// normals, centre and frame are the frame's, so it turns them.
Surface surfaceAt(const Object& o, const Hit& hit, const glm::vec3& org, const glm::vec3& dir, bool wantUV,
                  float time = 0.0f, const std::optional<glm::mat4>& moved = std::nullopt);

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

// What a hit does with one direct light.
enum class LightUse : uint8_t {
  // Not looked at: nothing asked for needs it, and either the hit casts no shadow ray or this
  // light's would draw no random number.
  Skip,
  // Its model response is evaluated (for the unshadowed sums) but its shadow rays are not traced.
  // When the hit casts shadow rays for other lights, the random numbers this light's rays would
  // have drawn are drawn all the same, so the lights and samples after it read the numbers a
  // render of every light gives them and their passes keep their bits.
  ShadeOnly,
  // Evaluated and shadow-tested: it enters the shadowed sums and its light group.
  Shadowed,
};

// What shade() evaluates at a hit; set by name, everything off by default.
struct HitDemand {
  bool ambientAndEmission = false;
  bool unshadowed = false;  // sum the lights' responses without shadows (diffuseU, specularU)
  bool reflection = false;  // trace the mirror reflection of materials that reflect
  bool indirect = false;    // gather indirect diffuse
  int indirectSamples = 1;
  // The first hit takes every shadow sample of an area light; deeper hits, averaged over many
  // paths anyway, take one.
  bool allShadowSamples = false;
  // Per direct light (Integrator's order); empty: no light is looked at.
  std::vector<LightUse> lights;
  // Per direct light, shadowed and weighted by keep (its light-group passes); null when none is wanted.
  std::vector<shading::Response>* lightGroups = nullptr;

  // Whether any light is shadow-tested: then every light looked at draws its shadow rays' numbers.
  bool castsShadows() const;
  // What the beauty of a hit below the first one uses: every light shadowed with one ray, its own
  // reflection and one indirect sample within the path's budget.
  static HitDemand deeperHit(size_t lightCount);
};

// Whether a light's shadow rays take random numbers: only soft shadows sample points of a light.
bool shadowRaysDrawRandomNumbers(const Light& light);

// Everything a ray needs to find and shade what it sees.
class Integrator {
 public:
  // `shutter`: null without motion blur, or where nothing moves within it.
  Integrator(const Scene& scene, const EmbreeScene& geometry, const Textures& textures,
             const std::vector<const Light*>& lights, const glm::vec3& Ia, const Shutter* shutter = nullptr);

  size_t lightCount() const { return lights_.size(); }
  // The photon mode's map; null until set, and for the other methods.
  void setPhotonMap(const PhotonMap* photons) { photons_ = photons; }
  // Here, not in integrator.cpp, so that the camera samples' call inlines.
  shading::SurfacePoint surfacePoint(const Surface& surf, const Object& obj, const Material& mat,
                                     const glm::vec3& dir) const {
    shading::SurfacePoint sp;
    sp.N = surf.N;
    sp.V = -dir;
    sp.T = surf.T;
    sp.Cs = mat.Cs * textures_.lookup(mat.texture.empty() ? -1 : obj.material, surf.uv);
    return sp;
  }
  // Shades a hit with what `demand` asks for.
  Shading shade(const Surface& surf, const shading::SurfacePoint& sp, const Material& mat, const Budget& budget,
                const HitDemand& demand, Sampler& rng, Counters& count) const;
  // The beauty seen along a secondary ray at shutter time `time`.
  glm::vec3 radiance(const glm::vec3& origin, const glm::vec3& dir, float time, const Budget& budget, Sampler& rng,
                     Counters& count) const;
  // The shutter time of what is computed once for all times (the photon map): the frame's, or the
  // shutter's end nearest it; 0 without a shutter.
  float stillTime() const;
  // The shading geometry of a hit of a ray at shutter time `time`, moved as the shutter moves it.
  Surface surfaceOf(const Hit& hit, const glm::vec3& origin, const glm::vec3& dir, float time, bool wantUV) const;

 private:
  // Where a hit's secondary and shadow rays start: off the surface by a margin that grows with
  // the distance from the origin, as float spacing does.
  struct RayStart {
    float eps;
    glm::vec3 origin;
  };
  void addDirectLight(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                      const HitDemand& demand, const RayStart& start, Shading& sh, Sampler& rng, Counters& count) const;
  glm::vec3 indirect(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                     const Budget& budget, int samples, const RayStart& start, Sampler& rng, Counters& count) const;
  glm::vec3 gatherIndirect(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                           const Budget& budget, int samples, const RayStart& start, Sampler& rng,
                           Counters& count) const;
  glm::vec3 pathIndirect(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model,
                         const Budget& budget, const RayStart& start, Sampler& rng, Counters& count) const;
  glm::vec3 traceReflection(const Surface& surf, const shading::SurfacePoint& sp, const Budget& budget,
                            const RayStart& start, Sampler& rng, Counters& count) const;
  // The fraction of the light's shadow rays that reach it.
  float visibility(const Light& light, int samples, const Surface& surf, const glm::vec3& origin, float eps,
                   const shading::LightSample& ls, float dist, Sampler& rng, Counters& count) const;
  // Draws the random numbers visibility() would for these shadow rays, and traces none of them.
  static void drawShadowSamples(const Light& light, Sampler& rng);

  const Scene& scene_;
  const EmbreeScene& geometry_;
  const Textures& textures_;
  const std::vector<const Light*>& lights_;
  glm::vec3 Ia_;
  HitDemand deeperHit_;
  const PhotonMap* photons_ = nullptr;
  const Shutter* shutter_;
};

}  // namespace prism::renderer
