#include "core/camera.h"

#include "core/blender.h"
#include "core/concentric.h"
#include "core/json_reader.h"

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vec2.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace prism {

glm::vec3 Camera::forward() const { return glm::normalize(target - position); }
glm::vec3 Camera::right() const { return glm::normalize(glm::cross(forward(), up)); }
glm::vec3 Camera::trueUp() const { return glm::cross(right(), forward()); }
float Camera::tanHalfFov() const { return std::tan(glm::radians(fovY) * 0.5f); }

float Camera::focalLengthMm() const { return 0.5f * filmHeightMm / tanHalfFov(); }

float Camera::effectiveFocusDistance() const {
  return focusDistance > 0 ? focusDistance : depthOf(target);
}

float Camera::fStopToApertureRadius(float fStop) const { return focalLengthMm() * 1e-3f / (2.0f * fStop); }

float Camera::circleOfConfusionPixels(float depth) const {
  if (!(apertureRadius > 0.0f) || !(depth > 0.0f)) return 0.0f;
  const float film = apertureRadius * std::fabs(1.0f / effectiveFocusDistance() - 1.0f / depth);
  return film * 0.5f * float(height) / tanHalfFov();
}

CameraFrame Camera::frame() const {
  const float t = tanHalfFov();
  return {position, right(), trueUp(), forward(), t * aspect(), t, float(width), float(height), apertureRadius,
          effectiveFocusDistance()};
}

Ray CameraFrame::lensRay(float px, float py, float lensU, float lensV) const {
  const Ray pinhole = ray(px, py);
  if (!(apertureRadius > 0.0f)) return pinhole;
  float r, phi;
  concentricPolar(2.0f * lensU - 1.0f, 2.0f * lensV - 1.0f, r, phi);
  const glm::vec3 lens = position + apertureRadius * r * (std::cos(phi) * right + std::sin(phi) * up);
  const glm::vec3 focus = position + pinhole.direction * (focusDistance / glm::dot(pinhole.direction, forward));
  return {lens, glm::normalize(focus - lens)};
}


float Camera::depthOf(const glm::vec3& p) const { return glm::dot(p - position, forward()); }

glm::vec3 Camera::project(const glm::vec3& p) const { return frame().project(p); }

glm::mat4 Camera::worldToCamera() const {
  const glm::vec3 u = right(), v = trueUp(), w = forward();
  glm::mat4 m(1.0f);  // glm is column-major: m[col][row]
  m[0][0] = u.x; m[1][0] = u.y; m[2][0] = u.z; m[3][0] = -glm::dot(u, position);
  m[0][1] = v.x; m[1][1] = v.y; m[2][1] = v.z; m[3][1] = -glm::dot(v, position);
  m[0][2] = w.x; m[1][2] = w.y; m[2][2] = w.z; m[3][2] = -glm::dot(w, position);
  return m;
}

glm::mat4 Camera::worldToNDC() const {
  const float t = tanHalfFov(), a = aspect();
  glm::mat4 p(0.0f);
  // x_ndc = 0.5 + 0.5 x/(z t a), y_ndc = 0.5 - 0.5 y/(z t), z_ndc = far (z - near) / ((far - near) z)
  p[0][0] = 0.5f / (t * a);
  p[2][0] = 0.5f;
  p[1][1] = -0.5f / t;
  p[2][1] = 0.5f;
  p[2][2] = far / (far - near);
  p[3][2] = -far * near / (far - near);
  p[2][3] = 1.0f;
  return p * worldToCamera();
}

namespace {

double medianOf(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

Reprojection checkReprojection(const Camera& camera, const float* const P[3], int width, int height, int x0, int y0) {
  const CameraFrame f = camera.frame();
  const int step = std::max(1, int(std::sqrt(double(width) * height / 4096.0)));
  // Film positions relative to the frame's centre: where P projects (q) and the pixel (r).
  std::vector<glm::dvec2> q, r;
  const glm::dvec2 centre(0.5 * camera.width, 0.5 * camera.height);
  for (int y = step / 2; y < height; y += step)
    for (int x = step / 2; x < width; x += step) {
      const size_t i = size_t(y) * size_t(width) + size_t(x);
      const glm::vec3 p(P[0][i], P[1][i], P[2][i]);
      if (p == glm::vec3(0.0f) || !std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
      const glm::vec3 film = f.project(p);
      if (!(film.z > 0) || !std::isfinite(film.x) || !std::isfinite(film.y)) continue;
      q.push_back(glm::dvec2(film.x, film.y) - centre);
      r.push_back(glm::dvec2(x + x0 + 0.5, y + y0 + 0.5) - centre);
    }
  Reprojection out;
  out.pixels = q.size();
  const auto medianError = [&](double scale, double angle) {
    const double c = std::cos(angle), s = std::sin(angle);
    std::vector<double> e;
    e.reserve(q.size());
    for (size_t k = 0; k < q.size(); ++k) {
      const glm::dvec2 m(scale * (c * q[k].x - s * q[k].y), scale * (s * q[k].x + c * q[k].y));
      e.push_back(glm::length(m - r[k]));
    }
    return medianOf(std::move(e));
  };
  out.median = medianError(1, 0);
  if (out.median <= 1 || q.empty()) return out;
  // The least-squares scale and roll that map where P lands onto the pixels, about the centre.
  double qq = 0, qr = 0, cross = 0;
  for (size_t k = 0; k < q.size(); ++k) {
    qq += glm::dot(q[k], q[k]);
    qr += glm::dot(q[k], r[k]);
    cross += q[k].x * r[k].y - q[k].y * r[k].x;
  }
  const double angle = std::atan2(cross, qr);
  const double scale = qq > 0 ? std::hypot(qr, cross) / qq : 1;  // with the roll
  const double radial = qq > 0 && qr > 0 ? qr / qq : 1;           // without it
  char b[256];
  if (medianError(radial, 0) <= 1) {
    // tan(fov/2) scales the film: P lands `radial` times too close to the centre.
    const double fov = 2 * glm::degrees(std::atan(std::tan(glm::radians(0.5 * camera.fovY)) / radial));
    std::snprintf(b, sizeof b, "the field of view or the sensor fit: P lands as if the vertical fov were %.3g degrees, not %.3g",
                  fov, camera.fovY);
  } else if (medianError(scale, angle) <= 1) {
    std::snprintf(b, sizeof b, "the camera's up: the frame is rolled by %.3g degrees", glm::degrees(angle));
  } else {
    std::snprintf(b, sizeof b, "the camera's position or direction ('from', 'to', or Blender's camera_to_world)");
  }
  out.cause = b;
  return out;
}

namespace {

std::pair<int, int> resolutionOf(JsonReader& r, const std::optional<std::pair<int, int>>& imageSize) {
  if (imageSize && !r.has("resolution")) return *imageSize;
  const auto& res = r.raw("resolution");
  if (!res.is_array() || res.size() != 2 || !isIntegerIn(res[0], 1, kMaxResolution) ||
      !isIntegerIn(res[1], 1, kMaxResolution))
    r.fail("resolution", "expected [width, height], two positive integers of at most " +
                             std::to_string(kMaxResolution) + ", got " + describeJson(res));
  const std::pair<int, int> size{res[0].get<int>(), res[1].get<int>()};
  if (imageSize && size != *imageSize)
    r.fail("resolution", "expected [" + std::to_string(imageSize->first) + ", " + std::to_string(imageSize->second) +
                             "], the image's size (or leave it out), got " + describeJson(res));
  return size;
}

}  // namespace

Camera parseCamera(JsonReader r, const std::optional<std::pair<int, int>>& imageSize) {
  if (r.has("blender")) {
    // Blender's terms replace prism's: a mix of the two would leave it unclear which one holds.
    const auto [width, height] = resolutionOf(r, imageSize);
    Camera c = parseBlenderCamera(r.object("blender"), width, height);
    r.finish();
    return c;
  }
  Camera c;
  c.position = r.point("from");
  c.target = r.point("to");
  c.up = r.point("up", glm::vec3(0, 1, 0));
  if (glm::length(c.target - c.position) <= 0) r.fail("to", "expected a point different from 'from'");
  if (glm::length(glm::cross(c.target - c.position, c.up)) <= 1e-6f * glm::length(c.target - c.position))
    r.fail("up", "expected a direction not parallel to the viewing direction");
  c.fovY = float(r.number("fov", 40.0, 1e-3, 179.0, "a vertical field of view in (0, 179] degrees"));
  c.near = float(r.positive("near", 0.1));
  c.far = float(r.positive("far", 1000.0));
  if (!(c.far > c.near)) r.fail("far", "expected far > near");
  std::tie(c.width, c.height) = resolutionOf(r, imageSize);
  // Absent focus distance: focus on the target.
  if (r.has("focus_distance")) c.focusDistance = float(r.positive("focus_distance", 1.0));
  if (r.has("aperture") && r.has("fstop"))
    r.fail("fstop", "expected either 'aperture' (the lens radius) or 'fstop', not both");
  c.apertureRadius = float(r.nonNegative("aperture", 0.0));
  if (r.has("fstop")) {
    c.apertureRadius = c.fStopToApertureRadius(float(r.positive("fstop", 2.8)));
    // A tiny fstop with a tiny fov overflows the radius, which then reaches the lens rays as Inf.
    if (!std::isfinite(c.apertureRadius))
      r.fail("fstop", "expected an f-number giving a finite lens radius (focal length / 2N) at this fov, got " +
                          describeJson(r.raw("fstop")));
  }
  r.finish();
  return c;
}

}  // namespace prism
