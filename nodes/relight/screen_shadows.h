#pragma once
// Screen-space shadows for the relight: the depth of what the camera sees at each pixel, and a
// march from a lit point toward its light tested against it. Only what the camera sees can
// occlude (see docs/relight.md).
#include "core/camera.h"
#include "nodes/relight.h"

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include <vector>

namespace prism::relight {

// Where the camera ray `dir` meets the tangent plane at P (normal N): a point of P's pixel's
// footprint as the surface there is known. P itself where the ray meets the plane edge on, from
// behind, or further than `reach` from P (at grazing angles the plane runs off). Shadow marches
// and the pixel filter's footprint spread their samples over a pixel this way.
inline glm::vec3 onTangentPlane(const CameraFrame& f, const glm::vec3& dir, const glm::vec3& P, const glm::vec3& N,
                                float reach) {
  const float facing = glm::dot(dir, N);
  if (!(facing < -1e-4f)) return P;
  const glm::vec3 hit = f.position + dir * (glm::dot(P - f.position, N) / facing);
  return glm::length(hit - P) < reach ? hit : P;
}

// Per pixel, how far the convex curved surface it shows runs behind it along the view ray: its
// chord 2 R (N.V), R the smallest radius of curvature toward the pixel's neighbours, exact for a
// sphere (docs/relight.md, "Curved surfaces' depth"); 0 where the surface is flat, concave or
// not known. The march takes an occluder to be that deep where it is more than `thickness`.
std::vector<float> convexChords(const Camera& camera, const Inputs& in);

class ScreenShadowMap {
 public:
  // The visible surface's depth at each pixel, from the depth pass or P's distance along the axis.
  ScreenShadowMap(const Setup& setup, const Inputs& in);
  // Whether the march from P (normal N) toward a light in direction L at distance `dist` (inf for
  // a distant light) passes behind a visible surface (by less than `thickness`, or than its chord
  // where Inputs::chords has one), or the light lies beyond one of the frame's planes
  // (Inputs::planes) where that plane is (behindPlane).
  bool occluded(const glm::vec3& P, const glm::vec3& N, const glm::vec3& L, float dist, const ScreenShadows& s) const;
  // The share of P's pixel that the light reaches: s.grid^2 marches from points spread over the
  // pixel's footprint on the tangent plane at P (N), so a shadow's edge crossing the pixel leaves
  // it partly lit, as a renderer's pixel filter does. One sample is occluded() at P.
  float visibility(const glm::vec3& P, const glm::vec3& N, const glm::vec3& L, float dist,
                   const ScreenShadows& s) const;

 private:
  // Whether the way from P toward the light crosses one of the frame's planes from the camera's
  // side before it reaches the light, at a place where that plane is: shown there, hidden there
  // by something nearer between the plane's own pixels, or beyond the frame's edge where the plane
  // reaches it. Exact where the march would step over a thin wall, and the only test where the
  // crossing is hidden or off screen.
  bool behindPlane(const glm::vec3& P, const glm::vec3& L, float dist) const;

  CameraFrame proj_;  // the frame computed once: the march projects every step of every pixel
  float near_, far_;
  int width_, height_;
  int x0_, y0_;  // the planes' origin in display coordinates
  float pixelAngle_;  // one pixel's angle, for footprints and depth tolerances
  std::vector<float> depth_;
  float extent_ = 0.0f;  // the P pass's diagonal: how far a distant light's march goes
  const FramePlanes* planes_ = nullptr;
  const float* chords_ = nullptr;  // Inputs::chords
};

}  // namespace prism::relight
