#pragma once
// Terms several models share: the ambient and Lambert terms of the illumination equation and the
// specular lobes, each guarded so that it is finite and non-negative for any input.
#include "core/shading/model.h"

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>

namespace prism::shading {

inline float positiveDot(const glm::vec3& a, const glm::vec3& b) {
  const float d = glm::dot(a, b);
  return d > 0.0f ? d : 0.0f;
}

// pow() for the specular lobes: 0^0 and overflow are not allowed to escape as NaN or Inf.
inline float safePow(float base, float exponent) {
  if (!(base > 0.0f)) return 0.0f;
  const float r = std::pow(std::min(base, 1.0f), exponent);
  return std::isfinite(r) ? r : 0.0f;
}

// Ka Ia Cs.
inline glm::vec3 ambientTerm(float Ka, const glm::vec3& Ia, const glm::vec3& Cs) { return Ka * Ia * Cs; }

// Kd Cs Cl max(N.L, 0): Lambert's law.
inline glm::vec3 lambertTerm(float Kd, const SurfacePoint& s, const LightSample& l) {
  return Kd * s.Cs * l.Cl * positiveDot(s.N, l.L);
}

// Phong's lobe (R.L)^n with R the mirror of the view direction, as the lecture's Phong shader.
inline float phongLobe(const SurfacePoint& s, const glm::vec3& L, float exponent) {
  const glm::vec3 R = glm::reflect(-s.V, s.N);
  return safePow(glm::dot(R, L), exponent);
}

// The half vector, or N where L = -V leaves it undefined.
inline glm::vec3 halfVector(const glm::vec3& V, const glm::vec3& L, const glm::vec3& N) {
  const glm::vec3 h = V + L;
  const float len2 = glm::dot(h, h);
  return len2 > 1e-12f ? h / std::sqrt(len2) : N;
}

// Blinn's lobe (N.H)^n.
inline float blinnLobe(const SurfacePoint& s, const glm::vec3& L, float exponent) {
  return safePow(glm::dot(s.N, halfVector(s.V, L, s.N)), exponent);
}

}  // namespace prism::shading

namespace prism::shading {

// The shape Phong, Blinn and plastic share: Ka Ia Cs + Σ Cl [Kd Cs (N.L) + Ks specularcolor lobe].
// Only the lobe differs between them.
using Lobe = float (*)(const SurfacePoint&, const glm::vec3& L, float exponent);

template <Lobe lobe>
class AmbientDiffuseSpecular final : public Model {
 public:
  AmbientDiffuseSpecular(float Ka, float Kd, float Ks, float exponent, glm::vec3 specularColour)
      : Ka_(Ka), Kd_(Kd), Ks_(Ks), exponent_(exponent), specularColour_(specularColour) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override { return ambientTerm(Ka_, Ia, s.Cs); }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    return {lambertTerm(Kd_, s, l), Ks_ * specularColour_ * l.Cl * lobe(s, l.L, exponent_)};
  }

 private:
  float Ka_, Kd_, Ks_, exponent_;
  glm::vec3 specularColour_;
};

}  // namespace prism::shading
