#include "renderer/motion.h"

#include "core/error.h"

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>

#include <cmath>

namespace prism::renderer {

namespace {

// The fields a projection reads: equal cameras project every point to the same bits.
bool sameProjection(const Camera& a, const Camera& b) {
  return a.position == b.position && a.target == b.target && a.up == b.up && a.fovY == b.fovY && a.width == b.width &&
         a.height == b.height;
}

}  // namespace

// The frame of Camera::frame(), in double.
Projection::Projection(const Camera& c)
    : position(c.position),
      forward(glm::normalize(glm::dvec3(c.target) - glm::dvec3(c.position))),
      width(c.width),
      height(c.height) {
  right = glm::normalize(glm::cross(forward, glm::dvec3(c.up)));
  up = glm::cross(right, forward);
  halfHeight = std::tan(glm::radians(double(c.fovY)) * 0.5);
  halfWidth = halfHeight * width / height;
}

glm::dvec3 Projection::project(const glm::dvec3& p) const {
  const glm::dvec3 d = p - position;
  const double z = glm::dot(d, forward);
  return {(glm::dot(d, right) / (z * halfWidth) + 1.0) * 0.5 * width,
          (1.0 - glm::dot(d, up) / (z * halfHeight)) * 0.5 * height, z};
}

namespace {

Camera cameraWithSize(const Camera& camera, const Placements& there) {
  Camera c = there.camera;
  c.width = camera.width;
  c.height = camera.height;
  return c;
}

}  // namespace

MotionField::Toward::Toward(const Scene& scene, const Camera& cam, int frame) : camera(cam) {
  if (!scene.animated) return;
  const Placements there = placementsAt(scene, frame, "the motion pass");
  if (there.objects.size() != scene.objects.size())  // curves replace values, never add objects
    throw Error(scene.file + ": the scene has " + std::to_string(scene.objects.size()) + " objects at frame " +
                std::to_string(scene.frame) + " but " + std::to_string(there.objects.size()) + " at frame " +
                std::to_string(frame));
  const Camera thereCam = cameraWithSize(cam, there);
  camera = Projection(thereCam);
  still = sameProjection(cam, thereCam);
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    const glm::mat4& now = scene.objects[i].placement;
    const bool moved = there.objects[i] != now;
    moves.push_back(moved);
    toThere.push_back(moved ? glm::dmat4(there.objects[i]) * glm::inverse(glm::dmat4(now)) : glm::dmat4(1.0));
    still = still && !moved;
  }
}

bool MotionField::Toward::motionOf(const Projection& now, int object, const glm::vec3& P, glm::vec2& uv) const {
  const glm::dvec3 p(P);
  const bool objectMoves = !moves.empty() && moves[size_t(object)];  // a still scene has no list
  const glm::dvec3 moved = objectMoves ? glm::dvec3(toThere[size_t(object)] * glm::dvec4(p, 1.0)) : p;
  const glm::dvec3 a = now.project(p), b = camera.project(moved);
  if (!(a.z > 0.0) || !(b.z > 0.0)) return false;
  uv = glm::vec2(float(b.x - a.x), float(a.y - b.y));  // y down in pixels, +v up in Nuke's
  return std::isfinite(uv.x) && std::isfinite(uv.y);
}

MotionField::MotionField(const Scene& scene, const Camera& camera)
    : now_(camera), next_(scene, camera, scene.frame + 1), previous_(scene, camera, scene.frame - 1) {
  still_ = next_.still && previous_.still;
}

}  // namespace prism::renderer
