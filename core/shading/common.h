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

// A lobe widened by the spread of the normals a pixel averaged (SurfacePoint::spread, per-axis
// variance s, docs/relight.md). A lobe about its axis is near enough a Gaussian in the angle that
// the average over Gaussian normals is the lobe with the two variances added (Toksvig 2005):
// - (N.H)^n ~ exp(-n t^2 / 2) in the half angle t: variance 1/n per axis, so 1/n' = 1/n + s;
// - (R.L)^n: R turns by twice the normal's tilt, so its variance is 4 s: 1/n' = 1/n + 4 s;
// - Beckmann, Ward and GGX in slope space: Beckmann's slopes have variance m^2 / 2 per axis, so
//   m'^2 = m^2 + 2 s, and GGX of the same alpha has Beckmann's peak and core: alpha'^2 = alpha^2 + 2 s.
// Averaging keeps a lobe's energy, so an unnormalised lobe is scaled by its integral's ratio.
// With s = 0 every result is the unwidened value to the bit.
inline float widenedExponent(float exponent, float varianceGain) {
  return exponent / (1.0f + exponent * varianceGain);
}
inline float widenedSlopeSquared(float slope2, float spread) { return slope2 + 2.0f * spread; }

// GGX's D of alpha^2 `a2` (normalised: its cos-weighted integral over the hemisphere is 1) at a
// half vector of cosine NH and squared sine sin2 to N, filtered by a pixel's spread of normals
// (per-axis variance s). GGX has no finite variance to add the spread to. Its core is a Gaussian of
// per-axis variance alpha^2 / 2 (Beckmann's of m = alpha, whose peak and curvature GGX shares),
// which the spread widens to alpha^2 / 2 + s, alpha'^2 = alpha^2 + 2 s, as Toksvig widens a Gaussian;
// its long tail, broad beside the spread, keeps its height (the mean of a value that changes slowly
// across the pixel is that value). So D is a mixture of two normalised lobes: alpha^2 / alpha'^2 of
// GGX at alpha', whose tail is then GGX's at alpha, and the rest the spread's Gaussian of variance
// alpha'^2 / 2, as a spherical Gaussian (von Mises-Fisher, kappa = 2 / alpha'^2) so that a wide
// spread (a crease's normals, tens of degrees apart) falls off in angle, not in slope. Its peak is
// GGX's at alpha', 1 / (pi alpha'^2), its energy GGX's. GGX at alpha' alone would raise the tail
// alpha'^2 / alpha^2-fold (2.3-fold at a smooth sphere's edge, roughness 0.2, 16 spp; docs/relight.md).
// With s = 0, GGX to the bit.
inline float filteredGgx(float NH, float sin2, float a2, float spread) {
  constexpr float kPi = 3.14159265358979f;
  const float t = a2 * NH * NH + sin2;
  if (!(spread > 0.0f)) return a2 / (kPi * t * t);
  const float wide = std::min(1.0f, std::max(a2, widenedSlopeSquared(a2, spread)));
  const float own = a2 / wide;
  const float tw = wide * NH * NH + sin2;
  const float ggx = wide / (kPi * tw * tw);
  // exp(kappa (cos - 1)) over its cos-weighted hemisphere integral 2 pi (1/kappa - (1 - e^-kappa) / kappa^2);
  // cos - 1 as -sin^2 / (1 + cos), which does not cancel near the peak.
  const float kappa = 2.0f / wide;
  const float norm = 2.0f * kPi * (1.0f / kappa - (1.0f - std::exp(-kappa)) / (kappa * kappa));
  const float gaussian = NH > -1.0f ? std::exp(-kappa * sin2 / (1.0f + NH)) / norm : 0.0f;
  const float d = own * ggx + (1.0f - own) * gaussian;
  return std::isfinite(d) ? d : 0.0f;
}

// Phong's lobe (R.L)^n with R the mirror of the view direction, as the lecture's Phong shader;
// widened by the normals' spread with its hemisphere integral, 2 pi / (n + 2), kept.
inline float phongLobe(const SurfacePoint& s, const glm::vec3& L, float exponent) {
  const glm::vec3 R = glm::reflect(-s.V, s.N);
  if (!(s.spread > 0.0f)) return safePow(glm::dot(R, L), exponent);
  const float n = widenedExponent(exponent, 4.0f * s.spread);
  return safePow(glm::dot(R, L), n) * (n + 2.0f) / (exponent + 2.0f);
}

// The half vector, or N where L = -V leaves it undefined.
inline glm::vec3 halfVector(const glm::vec3& V, const glm::vec3& L, const glm::vec3& N) {
  const glm::vec3 h = V + L;
  const float len2 = glm::dot(h, h);
  return len2 > 1e-12f ? h / std::sqrt(len2) : N;
}

// Blinn's lobe (N.H)^n, widened as Phong's (variance 1/n per axis: Toksvig's own case).
inline float blinnLobe(const SurfacePoint& s, const glm::vec3& L, float exponent) {
  const float NH = glm::dot(s.N, halfVector(s.V, L, s.N));
  if (!(s.spread > 0.0f)) return safePow(NH, exponent);
  const float n = widenedExponent(exponent, s.spread);
  return safePow(NH, n) * (n + 2.0f) / (exponent + 2.0f);
}

// Guards for the microfacet models (blinn, cook_torrance, ward), where the formulas divide by
// cosines and roughnesses.
//
// A cosine in a denominator (1/N.V, 1/sqrt(N.L N.V)) is floored here: the lecture's Ward shader
// clamps N.V to 0.0001, which caps the grazing gain at 1e4 and touches only the last 0.006 degrees
// above the horizon. Reciprocity holds wherever neither cosine is below the floor.
inline constexpr float kMinCosine = 1e-4f;
inline float flooredCosine(float c) { return std::max(c, kMinCosine); }

// Below this a roughness (Beckmann m, Ward alpha, Blinn's eccentricity) describes a lobe narrower
// than float resolves: N.H = 1 - 6e-8 is already tan(beta) = 3.5e-4. Roughness 0 is clamped to it
// rather than dividing by zero; a mirror's highlight would be invisible from a point light anyway.
inline constexpr float kMinRoughness = 1e-3f;
inline float clampedRoughness(float r) { return std::max(r, kMinRoughness); }

// The lecture's Beckmann distribution, D = exp(-(tan(beta)/m)^2) / (4 m^2 cos^4(beta)), cos(beta) = N.H.
// Normalised so that its integral weighted by cos(beta) over the hemisphere is pi/4 (the physical
// Beckmann has 1/(pi m^2 cos^4) and integrates to 1), which with Cook-Torrance's F/pi makes
// R = F D_physical G / (4 N.L N.V).
inline float beckmannLecture(float cosBeta, float m) {
  if (!(cosBeta > 0.0f)) return 0.0f;
  const float cos2 = std::min(cosBeta * cosBeta, 1.0f);
  const float m2 = m * m;
  const float exponent = (1.0f - cos2) / (cos2 * m2);
  // exp(-80) is 2e-35: below it the lobe contributes nothing, and 1/cos^4 may already overflow.
  if (!(exponent < 80.0f)) return 0.0f;
  const float d = std::exp(-exponent) / (4.0f * m2 * cos2 * cos2);
  return std::isfinite(d) ? d : 0.0f;
}

// Blinn's (1977) Trowbridge-Reitz distribution D3 = (c^2 / (cos^2(beta) (c^2 - 1) + 1))^2 with c the
// eccentricity: 1 at N.H = 1, and 1 everywhere for c = 1 (a dull surface). The RenderMan Companion
// writes it as ((E + 1) / (N.H^2 + E))^2 with E = 1/(c^2 - 1), the E the lecture's listing computes
// before its Dd line went missing; the form here needs no special case at c = 1.
inline float trowbridgeReitzBlinn(float cosBeta, float eccentricity) {
  if (!(cosBeta > 0.0f)) return 0.0f;
  const float c2 = eccentricity * eccentricity;
  const float denominator = std::min(cosBeta * cosBeta, 1.0f) * (c2 - 1.0f) + 1.0f;
  if (!(denominator > 0.0f)) return 0.0f;
  const float d = c2 / denominator;
  return std::isfinite(d) ? d * d : 0.0f;
}

// Torrance-Sparrow's V-groove shadowing and masking, G = min(1, 2 N.H N.V / V.H, 2 N.H N.L / V.H),
// written without a division that V.H = 0 could turn into Inf or NaN (both masking terms are then
// unbounded, so G = 1).
inline float vGrooveAttenuation(float NH, float NV, float NL, float VH) {
  const float g = 2.0f * NH * std::min(NV, NL);
  return g < VH ? g / VH : 1.0f;
}

// The cosines a microfacet lobe is written in. False where the light or the viewer is below the
// surface, where such lobes are 0 (and their divisions by N.L and N.V are undefined).
struct HalfAngles {
  float NL, NV, NH, VH;
};
inline bool halfAngles(const SurfacePoint& s, const glm::vec3& L, HalfAngles& a) {
  a.NL = glm::dot(s.N, L);
  a.NV = glm::dot(s.N, s.V);
  if (!(a.NL > 0.0f) || !(a.NV > 0.0f)) return false;
  const glm::vec3 H = halfVector(s.V, L, s.N);
  a.NH = std::max(glm::dot(s.N, H), 0.0f);
  a.VH = std::clamp(glm::dot(s.V, H), 0.0f, 1.0f);
  return true;
}

// An orthonormal tangent X (and Y = N x X) in the plane of N from a guess: the guess projected, or
// any perpendicular where the guess is zero or parallel to N.
inline glm::vec3 tangentInPlane(const glm::vec3& N, const glm::vec3& guess) {
  const glm::vec3 t = guess - glm::dot(guess, N) * N;
  const float len2 = glm::dot(t, t);
  if (len2 > 1e-12f) return t / std::sqrt(len2);
  const glm::vec3 other = std::fabs(N.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
  const glm::vec3 p = glm::cross(other, N);
  const float plen2 = glm::dot(p, p);
  return plen2 > 1e-12f ? p / std::sqrt(plen2) : glm::vec3(1, 0, 0);
}

}  // namespace prism::shading

namespace prism::shading {

// The shape Phong, Blinn and plastic share: Ka Ia Cs + Σ Cl [Kd Cs (N.L) + Ks specularcolor lobe].
// Only the lobe differs between them.
using Lobe = float (*)(const SurfacePoint&, const glm::vec3& L, float exponent);

template <Lobe lobe>
class AmbientDiffuseSpecular final : public BatchedModel<AmbientDiffuseSpecular<lobe>> {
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
