#pragma once
// Depth of field as a post-process: each pixel of a sharp (pinhole) image is spread over the
// circle of confusion its depth has through a thin lens. The zdefocus node (nodes/zdefocus.cpp)
// is a thin shell over these functions so that tests and the benchmark can call them on images in
// memory (docs/dof.md has the method, the formula and where it fails).
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "core/camera.h"
#include "core/image.h"
#include "core/lights.h"

namespace prism::nodes {

// The thin lens as depth of field sees it, in the renderer's model (CameraFrame::lensRay).
struct DefocusLens {
  float apertureRadius = 0;  // lens radius, scene units
  float focusDistance = 1;   // along the viewing axis, scene units
  float pixelsPerTan = 1;    // (image height / 2) / tan(fovY / 2): film units at distance 1 to pixels
  static DefocusLens fromCamera(const Camera& camera, int imageHeight);
  // Signed circle-of-confusion radius in pixels: > 0 behind the focus plane, < 0 in front. Its
  // magnitude is Camera::circleOfConfusionPixels for the same lens.
  float signedCoc(float depth) const { return apertureRadius * (1.0f / focusDistance - 1.0f / depth) * pixelsPerTan; }
};

// Auto: layered where a defocused foreground covers another surface, gather elsewhere
// (autoLayeredWeight; docs/dof.md, "auto"). It computes both.
enum class DefocusMethod { Gather, Layered, Auto };

struct DefocusSettings {
  DefocusMethod method = DefocusMethod::Layered;
  float maxRadius = 32;      // pixels; larger circles are clamped to it
  int blades = 0;            // 0: a disc; >= 3: a regular polygon inscribed in the circle
  float rotationDeg = 0;     // of the polygon, counter-clockwise on screen; 0 puts a vertex at the top
  float layerStep = 0.125f;  // layered: relative radius step between layers (at least 1 px)
  bool snapEdges = true;     // silhouette pixels take the nearer extreme depth of their 3x3 neighbourhood
  int threads = 0;           // 0: all cores
};

// The most channels one defocus takes: the per-pixel sums of layered's downsampling and of its
// in-fill (a layer's channels, and its coverage) live in fixed arrays sized from this.
inline constexpr size_t kMaxDefocusChannels = 15;

// Defocuses every channel of `image` (premultiplied colour, alpha, anything linear) with the
// per-pixel depth `depth` (distance along the viewing axis, one value per pixel). Pixels whose
// circle of confusion is under half a pixel and that no nearer blurred pixel reaches are copied
// bit-exactly. The result keeps the channel names, the windows and the camera of `image`; the
// data window is blurred as a whole (an overscan border feeds the frame's edge) and nothing
// beyond it is assumed. Throws prism::Error
// for a depth of the wrong size or more than kMaxDefocusChannels channels.
Image defocus(const Image& image, const std::vector<float>& depth, const DefocusLens& lens,
              const DefocusSettings& settings);

// The depth at which a mirror-like reflection on each pixel's surface comes to focus through a
// lens: its virtual image. A convex surface of curvature kappa (the mean of the normal curvatures
// toward the pixel's four neighbours on the same surface, from N and P) images what it reflects,
// if that lies far beside its radius (a light, the sky), 1/(2 kappa) behind itself along the
// pixel's ray. Flat, concave and unknown surfaces keep `depth`. N and P are world-space planes
// over the same W x H grid as depth; `curvature`, if given, receives kappa (0 where unknown).
// With `lights`, a pixel whose mirror direction points at one (within kLightAligned) images that
// light by the mirror equation with its true distance d_o: 1/(2 kappa + 1/d_o) behind the surface,
// flat surfaces included (a flat mirror's image lies d_o behind it), concave ones where that is
// positive; a sun is infinitely far.
std::vector<float> reflectionDepth(const std::vector<float>& depth, const std::array<const float*, 3>& N,
                                   const std::array<const float*, 3>& P, int W, int H, const glm::vec3& eye,
                                   const glm::vec3& forward, std::vector<float>* curvature = nullptr,
                                   const std::vector<Light>* lights = nullptr);
// The most a pixel's mirror direction may turn from a light for its highlight to be that light's
// image (radians): a glossy lobe's width; beyond it the glossy light is a broad glow.
inline constexpr float kLightAligned = 0.25f;

// defocus() of the image less its mirror-like reflected part at `depth`, plus defocus() of that
// part at `reflectionDepth` (reflectionDepth() below): a reflection focuses where its virtual
// image lies, not on the surface that shows it (docs/dof.md, "Reflections"). The reflection's
// channels are some of the image's, on its grid; the others are defocused at `depth` alone.
Image defocusWithReflection(const Image& image, const Image& reflection, const std::vector<float>& depth,
                            const std::vector<float>& reflectionDepth, const DefocusLens& lens,
                            const DefocusSettings& settings);

// How much of layered's result DefocusMethod::Auto takes at each pixel (1) rather than gather's
// (0): 1 where a depth step's nearer side is the more blurred of the two (a circle of 1 px or
// more) and its circle, plus 1 px, reaches the pixel; it falls to 0 over the next 2 px. The step
// is layered's own test of two surfaces (docs/dof.md), on the depth after the silhouette snap.
std::vector<float> autoLayeredWeight(const std::vector<float>& depth, int W, int H, const DefocusLens& lens,
                                     const DefocusSettings& settings);

// zdepth (1 - (depth - near) / (far - near), the classic normalised pass) back to depth.
std::vector<float> depthFromZdepth(const std::vector<float>& zdepth, float near, float far);

}  // namespace prism::nodes
