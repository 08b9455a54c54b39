#pragma once
// The camera of a render, kept in every pass file so that relight, Fresnel and depth-of-field
// nodes need nothing but the file. Conventions are OpenEXR's: camera space is left-handed with
// +x right, +y up and +z the viewing direction; NDC has (0,0) at the top-left corner of the frame
// and (1,1) at the bottom-right. Pixel coordinates run over [0,width]x[0,height], y down.
#include <glm/geometric.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include <optional>
#include <string>
#include <utility>

namespace prism {

// The largest width or height of a frame: the scene's resolution, `prism render --size` and the
// width and height of graph nodes. Memory, not this, is what usually limits a render
// (core/memory.h); the bound keeps pixel counts and plane sizes far from overflowing.
constexpr int kMaxResolution = 32768;

struct Ray {
  glm::vec3 origin;
  glm::vec3 direction;  // unit
};

// The camera's orthonormal frame, computed once per render rather than once per ray.
struct CameraFrame {
  glm::vec3 position, right, up, forward;
  float halfWidth, halfHeight;  // of the film plane at distance 1
  float width, height;          // in pixels
  float apertureRadius = 0;     // thin lens; 0 is a pinhole
  float focusDistance = 1;      // along the viewing axis
  // Pinhole ray through the film position (px, py) in pixels. Inline: the renderer asks for one
  // per camera sample and the relight for one per pixel.
  Ray ray(float px, float py) const { return {position, direction(filmX(px), filmY(py))}; }
  // The pieces of ray(), for callers that walk a grid: the film offsets depend on one coordinate
  // each and can be computed once per column and per row, with the same rounding.
  float filmX(float px) const { return (2.0f * px / width - 1.0f) * halfWidth; }
  float filmY(float py) const { return (1.0f - 2.0f * py / height) * halfHeight; }
  glm::vec3 direction(float sx, float sy) const { return glm::normalize(forward + sx * right + sy * up); }
  // Thin-lens ray: from the lens point given by (lensU, lensV) in [0,1)^2, toward the point of
  // the focus plane that the pinhole ray through (px, py) meets. Points on the focus plane are
  // therefore sharp; a point at depth d blurs to a disc of radius
  // apertureRadius * |1/focusDistance - 1/d| in film units (tan of the half angle).
  Ray lensRay(float px, float py, float lensU, float lensV) const;
  // Film position in pixels of a world point; z holds the depth. Undefined behind the camera.
  // Inline: screen-space marches project every step of every pixel.
  glm::vec3 project(const glm::vec3& p) const {
    const glm::vec3 d = p - position;
    const float z = glm::dot(d, forward);
    return {(glm::dot(d, right) / (z * halfWidth) + 1.0f) * 0.5f * width,
            (1.0f - glm::dot(d, up) / (z * halfHeight)) * 0.5f * height, z};
  }
};

struct Camera {
  glm::vec3 position{0, 0, 5};
  glm::vec3 target{0, 0, 0};
  glm::vec3 up{0, 1, 0};
  float fovY = 40;  // vertical field of view, degrees
  float near = 0.1f, far = 100;
  int width = 320, height = 240;
  // Thin-lens depth of field; apertureRadius 0 is a pinhole. focusDistance 0 means "at the target".
  // Scene units are taken as metres where an f-stop is converted (fStopToApertureRadius).
  float apertureRadius = 0;
  float focusDistance = 0;

  // Film height used to express the field of view as a focal length (a full-frame 35 mm back).
  static constexpr float kFilmHeightMm = 24.0f;
  // This camera's: a camera with a real lens and sensor (Blender's) sets it so that
  // focalLengthMm() is its lens and an f-stop is taken on that.
  float filmHeightMm = kFilmHeightMm;

  glm::vec3 forward() const;
  glm::vec3 right() const;
  glm::vec3 trueUp() const;
  float aspect() const { return float(width) / float(height); }
  float tanHalfFov() const;
  float focalLengthMm() const;
  float effectiveFocusDistance() const;
  // Aperture radius for an f-number N: focal length / (2N), the focal length in scene units
  // (metres) of this camera on its film back (24 mm unless a real sensor set it).
  float fStopToApertureRadius(float fStop) const;
  // The circle of confusion's radius in pixels of a point at depth d (along the viewing axis).
  float circleOfConfusionPixels(float depth) const;

  CameraFrame frame() const;
  // Pinhole ray through the film position (px, py) in pixels.
  Ray generateRay(float px, float py) const { return frame().ray(px, py); }
  // Distance along the viewing axis (the depth pass).
  float depthOf(const glm::vec3& p) const;
  // Film position in pixels of a world point; z holds the depth. Undefined behind the camera.
  glm::vec3 project(const glm::vec3& p) const;

  glm::mat4 worldToCamera() const;
  // Projective: divide x and y by w to get NDC in [0,1]; z/w maps near..far to 0..1.
  glm::mat4 worldToNDC() const;
};

// How well a camera explains a position pass: each sampled pixel's P projected with the camera,
// against that pixel's centre. A renderer's P (prism's, Cycles') lands on its own pixel to a
// fraction of a pixel; more than one pixel at the median means the camera is not the render's.
struct Reprojection {
  size_t pixels = 0;    // sampled pixels with a finite, non-zero P in front of the camera
  double median = 0;    // pixels
  std::string cause;    // where median > 1: the likely cause, in words; else empty
};
// P's planes over `width` x `height` pixels whose first is the camera's pixel (x0, y0). Samples
// at most about 4096 pixels on a grid.
Reprojection checkReprojection(const Camera& camera, const float* const P[3], int width, int height, int x0, int y0);

class JsonReader;

// A "camera" object (docs/scene-format.md), as scenes and the relight and Fresnel nodes write it,
// or {"blender": {...}} with a Blender camera's keys (core/blender.h). With `imageSize` the
// resolution may be left out and must otherwise equal it.
Camera parseCamera(JsonReader reader, const std::optional<std::pair<int, int>>& imageSize = std::nullopt);

}  // namespace prism
