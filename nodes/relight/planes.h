#pragma once
// The large planes a frame shows (a floor, a back wall): found in the N and P passes, and what the
// relight knows of them beyond what the camera sees. A screen-space shadow sees only visible
// surfaces; a plane seen around an object continues behind it, and one that reaches the frame's
// edge continues beyond it, so a light on its far side is hidden there too (docs/relight.md,
// "Planes as occluders").
#include "nodes/relight.h"

#include <glm/vec3.hpp>

#include <cstdint>
#include <optional>
#include <vector>

namespace prism::relight {

// A plane through `point` with unit `normal`, toward the camera's side.
struct FramePlane {
  glm::vec3 point{0.0f}, normal{0.0f};
  size_t pixels = 0;    // the visible pixels on it
  float scatter = 0.0f;  // their RMS distance from it: how flat the passes say it is
};

// Whether P lies on the plane (point, unit normal) as a pass can say: within 1 % of its distance
// from the camera, so the tolerance grows with the depth's own error and not with how far the
// floor runs (to the horizon, a tolerance of the scene's extent took in every object on it).
bool onPlane(const glm::vec3& P, const glm::vec3& point, const glm::vec3& normal, const glm::vec3& eye);

// Whether a pixel at P (unit normal n) lies on the surface of a sample at Pk (unit normal nk), as
// the relight lets the one take the other's work (the bounce's gathers, the shadows' marched
// centres): normals within 25 degrees, and P within `tolerance` of the sample's tangent plane
// (sameSurfaceTolerance: 2 % of P's distance from the eye).
inline bool onSameSurface(const glm::vec3& P, const glm::vec3& n, const glm::vec3& Pk, const glm::vec3& nk,
                          float tolerance) {
  return glm::dot(nk, n) >= 0.906f && std::fabs(glm::dot(P - Pk, nk)) <= tolerance;
}
inline float sameSurfaceTolerance(const glm::vec3& P, const glm::vec3& eye) { return 0.02f * glm::length(P - eye); }

// A pixel with a surface: a finite position other than 0 (the background's) and a normal.
bool isSurface(const Inputs& in, size_t i);
// The surface pixels of the frame, in scan order.
std::vector<size_t> surfacePixels(const Inputs& in);

// Among `candidates` (surface pixels), the tangent plane of the pixel that the most others lie on
// (normals within 5 degrees, onPlane), and the candidates on it; nothing where fewer than `least`
// pixels do, as the counted sample says. Deterministic: up to 256 candidates spread over the frame
// propose, up to 8192 are counted.
struct PlaneFit {
  FramePlane plane;             // from the pixels on it: their mean point and mean normal
  std::vector<size_t> members;  // the candidates on the proposing pixel's plane
};
std::optional<PlaneFit> mostSharedPlane(const Inputs& in, const std::vector<size_t>& candidates,
                                        const glm::vec3& eye, double least);

// The frame's large planes, largest first: each holds at least a tenth of the surface pixels, found
// one after another among the pixels no earlier one holds (at most kMostFramePlanes).
struct FramePlanes {
  static constexpr size_t kMostFramePlanes = 4;
  static constexpr uint8_t kNone = 0xff;
  int width = 0, height = 0;
  std::vector<FramePlane> planes;
  std::vector<uint8_t> label;  // per pixel, the plane it lies on, or kNone
  // Per plane, per row and per column, the first and last pixel on the plane (-1 where none): where
  // a place hidden by something nearer lies between the plane's own pixels, the plane continues
  // behind what hides it.
  std::vector<std::vector<int32_t>> rowFirst, rowLast, columnFirst, columnLast;
  size_t bytes() const;
  // Whether plane k is at pixel (x, y) of the planes, as it shows or as it continues: the pixel is
  // on it, or lies between its pixels along the row or the column.
  bool spans(size_t k, int x, int y) const;
};
FramePlanes fitFramePlanes(const Inputs& in, const glm::vec3& eye);

}  // namespace prism::relight
