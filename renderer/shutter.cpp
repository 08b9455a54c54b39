#include "renderer/shutter.h"

#include "core/error.h"

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include <algorithm>
#include <string>

namespace prism::renderer {

namespace {

template <class T>
T lerp(const T& a, const T& b, float f) {
  return a + f * (b - a);
}

}  // namespace

Shutter::Shutter(const Scene& scene, const Camera& camera) {
  const auto& shutter = scene.settings.shutter;
  if (!shutter) throw Error(scene.file + ": the scene has no shutter");
  const auto [open, close] = *shutter;
  const int steps = steps_ = scene.settings.shutterSteps;
  frameTau_ = std::clamp(-open / (close - open), 0.0f, 1.0f);
  toStep_.assign(scene.objects.size(), {});
  moving_.assign(scene.objects.size(), false);
  for (int k = 0; k < steps; ++k) {
    const float t = open + (close - open) * float(k) / float(steps - 1);
    // A still scene's placements are its own at every time; an animated one's read the curves.
    const Placements at = placementsAt(scene, double(scene.frame) + double(t), "the shutter");
    if (at.objects.size() != scene.objects.size())  // curves replace values, never add objects
      throw Error(scene.file + ": the scene has " + std::to_string(scene.objects.size()) + " objects at frame " +
                  std::to_string(scene.frame) + " but " + std::to_string(at.objects.size()) + " within its shutter");
    Camera c = at.camera;
    c.width = camera.width;
    c.height = camera.height;
    cameraMoves_ = cameraMoves_ || c.position != camera.position || c.target != camera.target || c.up != camera.up ||
                   c.fovY != camera.fovY || c.apertureRadius != camera.apertureRadius ||
                   c.focusDistance != camera.focusDistance;
    cameras_.push_back(c.frame());
    for (size_t i = 0; i < scene.objects.size(); ++i) {
      const glm::mat4& now = scene.objects[i].placement;
      const bool moved = at.objects[i] != now;
      toStep_[i].push_back(moved ? glm::mat4(glm::dmat4(at.objects[i]) * glm::inverse(glm::dmat4(now)))
                                 : glm::mat4(1.0f));
      moving_[i] = moving_[i] || moved;
    }
  }
  for (bool m : moving_) objectMoves_ = objectMoves_ || m;
}

std::optional<glm::mat4> Shutter::moveAt(int object, float tau) const {
  if (!moving_[size_t(object)]) return std::nullopt;
  int k;
  float f;
  timeSegment(tau, steps(), k, f);
  const auto& m = toStep_[size_t(object)];
  return lerp(m[size_t(k)], m[size_t(k) + 1], f);
}

CameraFrame Shutter::cameraAt(float tau) const {
  int k;
  float f;
  timeSegment(tau, steps(), k, f);
  const CameraFrame &a = cameras_[size_t(k)], &b = cameras_[size_t(k) + 1];
  CameraFrame c = f < 0.5f ? a : b;
  c.position = lerp(a.position, b.position, f);
  const glm::vec3 forward = lerp(a.forward, b.forward, f), up = lerp(a.up, b.up, f);
  // A half turn between two steps leaves no axis to blend: the nearer step's, moved.
  if (!(glm::length(forward) > 1e-3f) || !(glm::length(glm::cross(forward, up)) > 1e-3f)) return c;
  c.forward = glm::normalize(forward);
  c.right = glm::normalize(glm::cross(c.forward, up));
  c.up = glm::cross(c.right, c.forward);
  c.halfWidth = lerp(a.halfWidth, b.halfWidth, f);
  c.halfHeight = lerp(a.halfHeight, b.halfHeight, f);
  c.apertureRadius = lerp(a.apertureRadius, b.apertureRadius, f);
  c.focusDistance = lerp(a.focusDistance, b.focusDistance, f);
  return c;
}

}  // namespace prism::renderer
