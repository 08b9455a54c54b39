#pragma once
// Ray-traced motion blur: where the camera and every object are at each time of the shutter.
//
// A camera sample's time tau runs over [0, 1] across the shutter [open, close] (frames relative to
// the frame, settings.shutter), drawn per sample. The curves place the camera and the objects at
// settings.shutter_steps evenly spaced times, and in between they move linearly, which is how
// Embree moves a geometry's vertices between its time steps: an object's triangles (or sphere) at
// step k are its frame's, carried by that step's transform, so the surface a ray meets at tau and
// the transform the shading applies to its normals are one and the same. A turn is thus a polygon
// of steps - 1 chords: at the default 9 steps a point on a box turning 12.5 degrees within the
// shutter strays from its arc by r (1 - cos(0.78 deg)) ~ 1e-4 r. Lights keep the frame's
// placement, as Cycles' do.
#include <glm/mat4x4.hpp>
#include <optional>
#include <vector>

#include "core/camera.h"
#include "renderer/scene.h"

namespace prism::renderer {

class Shutter {
 public:
  // `camera` is the render's (its resolution may be overridden); every step's camera takes it.
  Shutter(const Scene& scene, const Camera& camera);

  // Whether anything is placed differently at some time of the shutter: where nothing is, a
  // render with a shutter is the render without one, to the bit.
  bool moves() const { return cameraMoves_ || objectMoves_; }
  bool cameraMoves() const { return cameraMoves_; }
  int steps() const { return steps_; }
  // Object i's transform at step k, from its world placement at the frame; null where it holds
  // still through the shutter.
  const std::vector<glm::mat4>* steps(int object) const {
    return moving_[size_t(object)] ? &toStep_[size_t(object)] : nullptr;
  }
  // Object i's transform at shutter time tau in [0, 1], interpolated as Embree interpolates its
  // vertices; none where it holds still.
  std::optional<glm::mat4> moveAt(int object, float tau) const;
  // The camera's frame at shutter time tau, interpolated between the steps' frames: position,
  // axes (renormalised) and film. A camera that passes through its target or over it between two
  // steps would have no axis there if its placement's fields were interpolated; where even the
  // axes' blend degenerates (a half turn between steps), the nearer step's frame is taken.
  CameraFrame cameraAt(float tau) const;
  // tau of the frame itself, clamped into the shutter: where what is computed once for every time
  // (the photon map) is taken.
  float frameTau() const { return frameTau_; }

 private:
  int steps_ = 0;
  std::vector<CameraFrame> cameras_;
  std::vector<std::vector<glm::mat4>> toStep_;  // per object, per step
  std::vector<bool> moving_;
  bool cameraMoves_ = false, objectMoves_ = false;
  float frameTau_ = 0.0f;
};

// The segment of a [0, 1] time among `steps` evenly spaced time steps, and the fraction into it.
inline void timeSegment(float tau, int steps, int& segment, float& fraction) {
  const float x = tau * float(steps - 1);
  segment = x <= 0.0f ? 0 : x >= float(steps - 1) ? steps - 2 : int(x);
  fraction = x - float(segment);
}

}  // namespace prism::renderer
