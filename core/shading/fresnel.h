#pragma once
// Fresnel reflectance of a smooth dielectric boundary, exact and Schlick's approximation. The
// renderer's reflection weights, the Cook-Torrance model and the fresnel_mix node all call these,
// so a composite and a render weight a reflection identically.
#include "core/error.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace prism::shading {

// Unpolarised reflectance F = ½(ρ∥² + ρ⊥²) for light arriving from a medium of index n1 onto one
// of index n2, at cosine cosI (taken as |cosI|) to the normal:
//   ρ∥ = (n2 cosθ1 − n1 cosθ2) / (n2 cosθ1 + n1 cosθ2)
//   ρ⊥ = (n1 cosθ1 − n2 cosθ2) / (n1 cosθ1 + n2 cosθ2)
// The lecture prints ρ⊥'s denominator as n2 cosθ1 + n1 cosθ2, which is ρ∥'s; with it F(0°) would
// still be right but every other angle wrong. Past the critical angle (n1 > n2) the boundary
// reflects everything: F = 1.
inline float fresnelDielectric(float cosI, float n1, float n2) {
  cosI = std::min(std::fabs(cosI), 1.0f);
  if (!(n1 > 0.0f) || !(n2 > 0.0f)) return 1.0f;
  const float eta = n1 / n2;
  const float sin2T = eta * eta * std::max(0.0f, 1.0f - cosI * cosI);
  if (sin2T >= 1.0f) return 1.0f;
  const float cosT = std::sqrt(1.0f - sin2T);
  const float parallel = (n2 * cosI - n1 * cosT) / (n2 * cosI + n1 * cosT);
  const float perpendicular = (n1 * cosI - n2 * cosT) / (n1 * cosI + n2 * cosT);
  const float F = 0.5f * (parallel * parallel + perpendicular * perpendicular);
  return std::isfinite(F) ? std::clamp(F, 0.0f, 1.0f) : 1.0f;
}

// F0 = ((n1 − n2)/(n1 + n2))², the reflectance at normal incidence.
inline float fresnelF0(float n1, float n2) {
  const float r = (n1 - n2) / (n1 + n2);
  return r * r;
}

// Schlick: F0 + (1 − F0)(1 − cosθ)⁵. Exact at 0° and 90°; it knows nothing of total internal
// reflection, so from the denser side it is only meaningful if cosθ is that of the transmitted
// angle (this function takes cosI as given).
inline float fresnelSchlick(float cosI, float n1, float n2) {
  const float c = 1.0f - std::min(std::fabs(cosI), 1.0f);
  const float c2 = c * c;
  return fresnelF0(n1, n2) + (1.0f - fresnelF0(n1, n2)) * c2 * c2 * c;
}

enum class FresnelMethod { None, Schlick, Exact };

// The method a scene or graph names: "none", "schlick" or "exact". Each caller offers its own
// subset as a choice and validates the name against it first, so an unknown name here is a bug.
inline FresnelMethod fresnelMethodNamed(const std::string& name) {
  if (name == "none") return FresnelMethod::None;
  if (name == "schlick") return FresnelMethod::Schlick;
  if (name == "exact") return FresnelMethod::Exact;
  throw Error("internal: unknown Fresnel method '" + name + "'");
}

// The weight a Fresnel-blended surface gives its reflection, seen from outside (n1 = 1).
inline float fresnelWeight(FresnelMethod method, float cosI, float ior) {
  switch (method) {
    case FresnelMethod::Schlick: return fresnelSchlick(cosI, 1.0f, ior);
    case FresnelMethod::Exact: return fresnelDielectric(cosI, 1.0f, ior);
    default: return 1.0f;
  }
}

}  // namespace prism::shading
