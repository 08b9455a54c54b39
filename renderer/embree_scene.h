#pragma once
// The scene's geometry in Embree: analytic spheres as Embree's sphere primitive, everything else
// as triangles. Built and committed once per render.
#include "renderer/scene.h"

#include <embree3/rtcore.h>

namespace prism {

struct Hit {
  float t;
  int object;
  unsigned primitive;
  float u, v;        // Embree's barycentrics (triangles)
  glm::vec3 Ng;      // geometric normal, unnormalised, as Embree reports it
};

class EmbreeScene {
 public:
  explicit EmbreeScene(const Scene& scene);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  bool intersect(const glm::vec3& origin, const glm::vec3& dir, float tnear, float tfar, Hit& hit) const;
  // Up to 8 rays at once as one Embree packet: a pixel's samples are coherent enough for the
  // packet traversal to beat eight single rays. found[i] says whether ray i hit.
  void intersect8(const glm::vec3* origins, const glm::vec3* dirs, const float* tnear, const float* tfar, int count,
                  Hit* hits, bool* found) const;
  bool occluded(const glm::vec3& origin, const glm::vec3& dir, float tnear, float tfar) const;
  // The box around every object; false for a scene with none.
  bool bounds(glm::vec3& lower, glm::vec3& upper) const;

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  std::vector<int> objectOfGeometry_;
};

}  // namespace prism
