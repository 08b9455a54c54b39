#include "nodes/relight/bounce.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>

namespace prism::relight {

namespace {

struct Emitter {
  glm::vec3 P, N, L;
  float area;
};

glm::vec3 at(const Planes3& p, size_t i) { return {p[0][i], p[1][i], p[2][i]}; }
bool usable(const glm::vec3& v) { return std::isfinite(v.x + v.y + v.z); }

}  // namespace

size_t addScreenSpaceBounce(const Camera& camera, const Inputs& in, const Planes3& radiance, const OutPlanes3& out,
                            int threads) {
  constexpr float kPi = 3.14159265358979f;
  constexpr size_t kEmitters = 4096;
  const CameraFrame f = camera.frame();
  const size_t w = size_t(in.width), h = size_t(in.height);
  // A pixel's film square at unit distance along the axis; its solid angle falls as cos^3 off axis.
  const float pixel = 2.0f * f.halfHeight / float(camera.height);
  size_t surface = 0;
  for (size_t i = 0; i < w * h; ++i) surface += at(in.P, i) != glm::vec3(0.0f);
  const size_t stride = std::max<size_t>(1, size_t(std::ceil(std::sqrt(double(surface) / double(kEmitters)))));
  std::vector<Emitter> emitters;
  for (size_t y = stride / 2; y < h; y += stride)
    for (size_t x = stride / 2; x < w; x += stride) {
      const size_t i = y * w + x;
      const glm::vec3 P = at(in.P, i), N = at(in.N, i), L = at(radiance, i);
      if (P == glm::vec3(0.0f) || !usable(P) || !usable(N) || !usable(L) || glm::dot(N, N) == 0.0f) continue;
      if (L == glm::vec3(0.0f)) continue;
      const glm::vec3 toEye = f.position - P;
      const float d = glm::length(toEye);
      if (!(d > 0.0f)) continue;
      const glm::vec3 n = glm::normalize(N);
      const float cosAxis = std::max(1e-3f, glm::dot(-toEye / d, f.forward));
      const float cosView = std::max(0.05f, std::fabs(glm::dot(n, toEye / d)));
      // The pixel's solid angle, pixel^2 cos^3(axis), at distance d on a surface seen at cosView;
      // times the cell it stands for.
      const float area = pixel * pixel * cosAxis * cosAxis * cosAxis * d * d / cosView * float(stride * stride);
      emitters.push_back({P, n, L, area});
    }
  if (emitters.empty()) return 0;
  auto body = [&](const tbb::blocked_range<size_t>& rows) {
    for (size_t y = rows.begin(); y < rows.end(); ++y)
      for (size_t x = 0; x < w; ++x) {
        const size_t i = y * w + x;
        const glm::vec3 P = at(in.P, i), N = at(in.N, i), albedo = at(in.albedo, i);
        if (P == glm::vec3(0.0f) || !usable(P) || !usable(N) || !usable(albedo) || glm::dot(N, N) == 0.0f) continue;
        if (albedo == glm::vec3(0.0f)) continue;
        const glm::vec3 n = glm::normalize(N);
        glm::vec3 E(0.0f);
        for (const Emitter& e : emitters) {
          const glm::vec3 d = e.P - P;
          const float r2 = glm::dot(d, d);
          if (!(r2 > 0.0f)) continue;
          const float cr = glm::dot(d, n), ce = -glm::dot(d, e.N);
          if (cr <= 0.0f || ce <= 0.0f) continue;
          // cos at both ends over r^2, with r^2 kept above the emitter's area: a neighbour's
          // form factor cannot exceed what its own area subtends.
          const float r = std::sqrt(r2);
          E += e.L * (cr / r * ce / r * e.area / std::max(r2, e.area));
        }
        const glm::vec3 add = albedo / kPi * E;
        for (int c = 0; c < 3; ++c) out[c][i] += add[c];
      }
  };
  tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());
  arena.execute([&] { tbb::parallel_for(tbb::blocked_range<size_t>(0, h, 2), body); });
  return emitters.size();
}

}  // namespace prism::relight
