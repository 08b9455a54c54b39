#pragma once
// The lecture's photon map (Jensen): photons shot from the lights (and from the sky, where the
// background is not black), bounced diffusely by the surfaces' own models, and stored where they
// land after at least one diffuse bounce, in a kd-tree (nanoflann). The indirect diffuse light at
// a point is then a density estimate over the photons near it (docs/scene-format.md says where
// the estimate breaks: blotches, corner leaks, the radius's bias).
//
// Units are the renderer's: a photon's power p is such that the sum of p over an area A, divided
// by A, is what a light's Cl·cos θ is to a surface, so the estimate feeds the model's
// illuminate() as a light would.
#include "core/shading/model.h"
#include "renderer/embree_scene.h"
#include "renderer/scene.h"

#include <glm/vec3.hpp>

#include <memory>
#include <vector>

namespace prism::renderer {

class Integrator;
struct Surface;

struct Photon {
  glm::vec3 P;      // where it landed
  glm::vec3 power;  // see above
  glm::vec3 wi;     // toward where it came from
  glm::vec3 N;      // the shading normal there, faced toward where it came from
};

struct PhotonSettings {
  int count = 200000;  // photons shot over every emitter
  // Photons are kept that took 1..maxLevel indirect steps (a diffuse bounce, or the sky's ray):
  // indirect_depth for an estimate at the first hit, one less below a final gather.
  int maxLevel = 1;
  float radius = 0.0f;  // > 0: every photon within it; 0: the `nearest` closest
  int nearest = 50;
  uint64_t seed = 0;
  // Christensen's precomputed irradiance: the estimate computed once at every 4th photon, and a
  // lookup the nearest of those facing the same way (for a final gather, whose many lookups would
  // otherwise each search and shade `nearest` photons). It treats the light as arriving along the
  // normal: exact for Lambert, an approximation for the other models.
  bool precompute = false;
};

class PhotonMap {
 public:
  // Shoots and stores the photons, in parallel in the calling task arena; the map is the same for
  // any thread count (photon i's path depends only on i and the seed, and the photons are kept in
  // photon order).
  PhotonMap(const Scene& scene, const EmbreeScene& geometry, const Integrator& integrator,
            const std::vector<const Light*>& lights, const PhotonSettings& settings);
  // A map of the photons given, as if shot: what tests of the density estimate alone build.
  PhotonMap(std::vector<Photon> photons, const PhotonSettings& settings);
  ~PhotonMap();
  PhotonMap(const PhotonMap&) = delete;
  PhotonMap& operator=(const PhotonMap&) = delete;

  size_t size() const { return photons_.size(); }
  size_t shot() const { return shot_; }
  const std::vector<Photon>& photons() const { return photons_; }
  // The indirect diffuse light the photons near surf.P give the model there.
  glm::vec3 estimate(const Surface& surf, const shading::SurfacePoint& sp, const shading::Model& model) const;
  // The irradiance the photons near P on a surface of normal N give, Σ p / (π r²) over those
  // facing it: the density estimate itself, without a model.
  glm::vec3 irradiance(const glm::vec3& P, const glm::vec3& N) const;

 private:
  template <class T>
  struct Tree;
  struct Irradiance {
    glm::vec3 P, N, E;  // E: Σ p / (π r²), the photons' Cl·cos θ
  };
  // The photons that make the estimate at P on a surface of normal N, and the disc's area.
  size_t gather(const glm::vec3& P, const uint32_t*& ids, float& r2) const;
  void buildIndex();  // the kd-tree over photons_, and the precomputed irradiance where asked

  std::vector<Photon> photons_;
  size_t shot_ = 0;
  PhotonSettings settings_;
  std::unique_ptr<Tree<Photon>> tree_;
  std::vector<Irradiance> irradiance_;
  std::unique_ptr<Tree<Irradiance>> irradianceTree_;
};

}  // namespace prism::renderer
