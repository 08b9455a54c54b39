#pragma once
// The motion pass: where the surface point a camera sample hits is on the next frame and was on
// the previous one. Nuke's forward and backward motion vectors, in pixels: the point at film
// position (x, y) on frame F is at (x + u, y - v) on frame F + 1, and was at (x + bu, y - bv) on
// F - 1, in prism's y-down pixel coordinates, i.e. +u is right and +v is up, as Nuke's y axis
// points (docs/passes.md).
//
// Every curve is evaluated at F + 1 and F - 1 (Scene::source): the hit is taken back to its
// object's space through this frame's placement and forward through the other frame's, then
// projected with that frame's camera; the current position is the same point projected with this
// frame's camera, so that whatever does not move has a motion of exactly 0.
#include "core/camera.h"
#include "renderer/scene.h"

#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <vector>

namespace prism::renderer {

// A pinhole projection in double: the motion is a difference of two film positions, and float
// positions of a few hundred pixels would leave it ~1e-4 px of rounding.
struct Projection {
  glm::dvec3 position, right, up, forward;
  double halfWidth, halfHeight, width, height;
  explicit Projection(const Camera& camera);
  // Film position in pixels (y down) and depth along the axis.
  glm::dvec3 project(const glm::dvec3& p) const;
};

class MotionField {
 public:
  // `camera` is the render's (its resolution may be overridden); the next frame's camera takes
  // its resolution, so both project onto the same pixels.
  MotionField(const Scene& scene, const Camera& camera);
  // Nothing moves between this frame and the next: every motion is 0.
  bool still() const { return still_; }
  // The forward motion (+v up) of world point P of object `object`; false where it has none (the
  // point is behind the next frame's camera).
  bool motionOf(int object, const glm::vec3& P, glm::vec2& uv) const { return next_.motionOf(now_, object, P, uv); }
  // The backward motion, toward F - 1, the same way.
  bool backwardOf(int object, const glm::vec3& P, glm::vec2& uv) const {
    return previous_.motionOf(now_, object, P, uv);
  }

 private:
  // Another frame: its camera and where each object went.
  struct Toward {
    Projection camera;
    std::vector<glm::dmat4> toThere;  // per object, world space at F to world space there
    std::vector<bool> moves;          // per object, whether its placement differs there
    bool still = true;
    Toward(const Scene& scene, const Camera& cam, int frame);
    bool motionOf(const Projection& now, int object, const glm::vec3& P, glm::vec2& uv) const;
  };
  Projection now_;
  Toward next_, previous_;
  bool still_ = true;
};

}  // namespace prism::renderer
