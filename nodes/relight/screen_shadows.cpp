#include "nodes/relight/screen_shadows.h"

#include "nodes/relight/planes.h"

#include <glm/geometric.hpp>
#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace prism::relight {

namespace {

bool finite3(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

glm::vec3 load(const Planes3& p, size_t i) { return {p[0][i], p[1][i], p[2][i]}; }

}  // namespace

ScreenShadowMap::ScreenShadowMap(const Setup& setup, const Inputs& in)
    : proj_(setup.camera.frame()), near_(setup.camera.near), far_(setup.camera.far), width_(in.width),
      height_(in.height), x0_(in.x0), y0_(in.y0),
      pixelAngle_(2.0f * setup.camera.tanHalfFov() / float(setup.camera.height)), planes_(in.planes),
      chords_(in.chords) {
  const size_t n = size_t(width_) * size_t(height_);
  const float inf = std::numeric_limits<float>::infinity();
  depth_.resize(n);
  // In parallel: every evaluation of a relight with shadows builds the map, and at 1080p a serial
  // pass over the frame would be a tenth of the time left on 16 cores (docs/performance.md).
  struct Bounds {
    glm::vec3 lo{std::numeric_limits<float>::infinity()}, hi{-std::numeric_limits<float>::infinity()};
  };
  tbb::combinable<Bounds> bounds;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const tbb::blocked_range<size_t>& r) {
    Bounds& b = bounds.local();
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const glm::vec3 P = load(in.P, i), N = load(in.N, i);
      const bool background = (P == glm::vec3(0.0f) && N == glm::vec3(0.0f)) || (in.id && !(in.id[i] >= 0.0f));
      const bool finite = finite3(P) && finite3(N);
      float d = inf;
      if (!background && finite) {
        d = in.depth ? in.depth[i] : glm::dot(P - proj_.position, proj_.forward);
        if (!(d < far_)) d = inf;
        b.lo = glm::min(b.lo, P);
        b.hi = glm::max(b.hi, P);
      } else if (!background) {
        // A NaN or an Inf in N or P: something is there, as the depth pass may say, but the pixel
        // says nothing of its own (NaN: no march step is behind it, and a plane's crossing there
        // is not taken to show the plane missing).
        d = in.depth && std::isfinite(in.depth[i]) && in.depth[i] < far_ ? in.depth[i]
                                                                         : std::numeric_limits<float>::quiet_NaN();
      }
      depth_[i] = d;
    }
  });
  Bounds all;
  bounds.combine_each([&](const Bounds& b) {
    all.lo = glm::min(all.lo, b.lo);
    all.hi = glm::max(all.hi, b.hi);
  });
  extent_ = all.lo.x <= all.hi.x ? glm::length(all.hi - all.lo) : 0.0f;
}

// A step is behind an occluder when the visible surface at its pixel is nearer than the step by
// more than the pixel's own depth tolerance and by less than the assumed thickness.
bool ScreenShadowMap::occluded(const glm::vec3& P, const glm::vec3& N, const glm::vec3& L, float dist,
                               const ScreenShadows& s) const {
  float maxT = std::isinf(dist) ? extent_ : dist;
  if (s.maxDistance > 0.0f) maxT = std::min(maxT, s.maxDistance);
  const float zP = glm::dot(P - proj_.position, proj_.forward);
  if (!(maxT > 0.0f) || !(zP > 0.0f)) return false;
  if (planes_ && behindPlane(P, L, dist)) return true;
  // One pixel's footprint at P: steps closer than that see P's own pixel.
  const float footprint = zP * pixelAngle_;
  const glm::vec3 origin = P + footprint * N;
  const int w = width_, h = height_;
  const float dt = maxT / float(s.steps);
  // The march is a line, so its camera coordinates are linear in t: three multiply-adds a step
  // instead of CameraFrame::project's subtraction and three dot products (the march is most of a
  // shadowed relight's time).
  const glm::vec3 d0 = origin - proj_.position;
  const float r0 = glm::dot(d0, proj_.right), u0 = glm::dot(d0, proj_.up), f0 = glm::dot(d0, proj_.forward);
  const float rL = glm::dot(L, proj_.right), uL = glm::dot(L, proj_.up), fL = glm::dot(L, proj_.forward);
  const float sx = 0.5f * proj_.width / proj_.halfWidth, sy = 0.5f * proj_.height / proj_.halfHeight;
  for (int k = 1; k <= s.steps; ++k) {
    const float t = dt * float(k);
    if (t < 2.0f * footprint) continue;
    const float z = f0 + t * fL;
    const float inv = 1.0f / z;
    const glm::vec3 q((r0 + t * rL) * inv * sx + 0.5f * proj_.width, 0.5f * proj_.height - (u0 + t * uL) * inv * sy, z);
    if (!(q.z > near_)) return false;  // behind the camera: the screen knows nothing there
    // Display coordinates to the planes' (the same numbers without a data window offset).
    const float qx = x0_ ? q.x - float(x0_) : q.x, qy = y0_ ? q.y - float(y0_) : q.y;
    if (!(qx >= 0.0f && qy >= 0.0f && qx < float(w) && qy < float(h))) continue;
    const size_t at = size_t(int(qy)) * size_t(w) + size_t(int(qx));
    const float tolerance = 2.0f * q.z * pixelAngle_;
    const float behind = q.z - depth_[at];
    if (behind > tolerance && (behind < s.thickness || (chords_ && behind < chords_[at]))) return true;
  }
  return false;
}

std::vector<float> convexChords(const Camera& camera, const Inputs& in) {
  const CameraFrame f = camera.frame();
  const float pixelAngle = 2.0f * camera.tanHalfFov() / float(camera.height);
  const int w = in.width, h = in.height;
  std::vector<float> chords(size_t(w) * size_t(h), 0.0f);
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y) * size_t(w) + size_t(x);
        if (!isSurface(in, i)) continue;
        const glm::vec3 P = load(in.P, i), rawN = load(in.N, i), N = glm::normalize(rawN);
        const float shortfall = 1.0f - glm::length(rawN);
        const float footprint = glm::dot(P - f.position, f.forward) * pixelAngle;
        // The largest curvature toward the four neighbours, |dN| / |dP|, where they are the same
        // surface (within a few footprints) bending away from the camera (convex: dN.dP > 0).
        float curvature = 0.0f;
        for (const auto& [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}, std::pair{-1, 0}, std::pair{0, -1}}) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
          const size_t j = size_t(ny) * size_t(w) + size_t(nx);
          if (!isSurface(in, j)) continue;
          const glm::vec3 rawNj = load(in.N, j), dP = load(in.P, j) - P, dN = glm::normalize(rawNj) - N;
          const float length = glm::length(dP), turn = glm::length(dN);
          // A flat surface's normals differ by the pass's rounding alone (a cylinder's cap read as
          // curved by 1e-7 was a chord of kilometres, shadowing the floor behind it).
          if (!(length > 0.0f && length < 4.0f * footprint) || !(glm::dot(dN, dP) > 0.0f) || !(turn > 1e-4f)) continue;
          // A pixel-filtered normal over a surface turning by `turn` a pixel is shorter than 1 by
          // about turn^2 / 8 per pixel of the filter's spread; one shorter than turn^2 mixes another
          // surface's normals (a flat wall beside an object's edge, turned by 0.016 and 0.017
          // short): an edge, not a curve.
          if (!(std::max(shortfall, 1.0f - glm::length(rawNj)) < turn * turn)) continue;
          curvature = std::max(curvature, turn / length);
        }
        if (curvature > 0.0f)
          chords[i] = 2.0f * std::max(0.0f, glm::dot(N, glm::normalize(f.position - P))) / curvature;
      }
  });
  return chords;
}

bool ScreenShadowMap::behindPlane(const glm::vec3& P, const glm::vec3& L, float dist) const {
  const float fromEye = glm::length(P - proj_.position);
  for (size_t k = 0; k < planes_->planes.size(); ++k) {
    const FramePlane& plane = planes_->planes[k];
    const float toward = glm::dot(L, plane.normal), side = glm::dot(P - plane.point, plane.normal);
    // The light's way must enter the plane's far side from P on the camera's side; a P on the
    // plane is its own surface, which the light's side of it already lights or not.
    if (!(toward < 0.0f) || !(side > 0.01f * fromEye)) continue;
    // Nor is a light on the plane beyond it (a lamp flush with the ceiling, a light standing on the
    // floor): on it to within three times the plane's pixels' own scatter about it and a float's
    // rounding of the distance, never to the 1 % its pixels are gathered by (a spot 9 cm behind a
    // wall 10 m away is behind it).
    if (std::isfinite(dist)) {
      const glm::vec3 light = P + dist * L;
      const float onIt = 3.0f * plane.scatter + 1e-5f * glm::length(light - proj_.position);
      if (!(glm::dot(light - plane.point, plane.normal) < -onIt)) continue;
    }
    const float t = side / -toward;
    if (!(t < dist)) continue;
    const glm::vec3 q = proj_.project(P + t * L);
    if (!(q.z > near_)) continue;  // behind the camera: the frame says nothing of the plane there
    const float qx = q.x - float(x0_), qy = q.y - float(y0_);
    if (!std::isfinite(qx) || !std::isfinite(qy)) continue;
    const bool onScreen = qx >= 0.0f && qy >= 0.0f && qx < float(width_) && qy < float(height_);
    // Clamped as floats: a crossing far off the frame is past what an int holds.
    const int x = int(std::clamp(std::floor(qx), 0.0f, float(width_ - 1)));
    const int y = int(std::clamp(std::floor(qy), 0.0f, float(height_ - 1)));
    // On screen, what shows at the crossing, unless the plane itself, lies clearly beyond it: the
    // plane does not reach there.
    const size_t i = size_t(y) * size_t(width_) + size_t(x);
    if (onScreen && planes_->label[i] != k && depth_[i] > q.z * (1.0f + 2.0f * pixelAngle_)) continue;
    if (planes_->spans(k, x, y)) return true;
  }
  return false;
}

float ScreenShadowMap::visibility(const glm::vec3& P, const glm::vec3& N, const glm::vec3& L, float dist,
                                  const ScreenShadows& s) const {
  const int side = s.grid;
  if (side <= 1) return occluded(P, N, L, dist, s) ? 0.0f : 1.0f;
  // Where P's own pixel is: the points are on the rays through a side x side grid over it, met
  // with P's tangent plane (the surface as far as the pixel sees it).
  const glm::vec3 q = proj_.project(P);
  const float zP = q.z;
  if (!(zP > 0.0f)) return occluded(P, N, L, dist, s) ? 0.0f : 1.0f;
  const float reach = 4.0f * zP * pixelAngle_;  // at grazing angles the plane runs off; keep near P
  int lit = 0;
  for (int j = 0; j < side; ++j)
    for (int k = 0; k < side; ++k) {
      const float dx = (float(k) + 0.5f) / float(side) - 0.5f, dy = (float(j) + 0.5f) / float(side) - 0.5f;
      const glm::vec3 ray = proj_.direction(proj_.filmX(q.x + dx), proj_.filmY(q.y + dy));
      lit += !occluded(onTangentPlane(proj_, ray, P, N, reach), N, L, dist, s);
    }
  return float(lit) / float(side * side);
}

}  // namespace prism::relight
