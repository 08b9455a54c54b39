#pragma once
// The scene's geometry in Embree: analytic spheres as Embree's sphere primitive, everything else
// as triangles. Built and committed once per render. With a shutter, an object that moves within
// it has one vertex buffer per time step (renderer/shutter.h) and a ray's time picks where it is.
#include "renderer/scene.h"

#include <embree3/rtcore.h>

namespace prism {

struct Hit {
  float t;
  int object;
  unsigned primitive;
  float u, v;    // Embree's barycentrics (triangles)
  glm::vec3 Ng;  // geometric normal, unnormalised, as Embree reports it
};

namespace renderer {
class Shutter;
}

class EmbreeScene {
 public:
  // `shutter`: null for a render without motion blur, whose rays all have time 0.
  explicit EmbreeScene(const Scene& scene, const renderer::Shutter* shutter = nullptr);
  ~EmbreeScene();
  EmbreeScene(const EmbreeScene&) = delete;
  EmbreeScene& operator=(const EmbreeScene&) = delete;

  // `time`: the ray's time in [0, 1] across the shutter; it moves only what moves within it.
  bool intersect(const glm::vec3& origin, const glm::vec3& dir, float tnear, float tfar, float time, Hit& hit) const;
  // Up to 8 rays at once as one Embree packet: a pixel's samples are coherent enough for the
  // packet traversal to beat eight single rays. found[i] says whether ray i hit.
  void intersect8(const glm::vec3* origins, const glm::vec3* dirs, const float* tnear, const float* tfar,
                  const float* times, int count, Hit* hits, bool* found) const;
  bool occluded(const glm::vec3& origin, const glm::vec3& dir, float tnear, float tfar, float time) const;
  // The box around every object; false for a scene with none.
  bool bounds(glm::vec3& lower, glm::vec3& upper) const;

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  std::vector<int> objectOfGeometry_;
};

}  // namespace prism
