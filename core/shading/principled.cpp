// Blender 3.4's Principled BSDF (v1) under direct light, as Cycles 3.4 evaluates it for a light
// sample: the principled diffuse closure and the single-scatter GGX reflection with the principled
// Fresnel (svm/closure.h sets both up; closure/bsdf_principled_diffuse.h, closure/bsdf_microfacet.h
// evaluate them). Sheen, clearcoat, subsurface, transmission, anisotropy and multiscatter GGX are
// not modelled (docs/models.md).
//
// A Cycles closure's eval is its BRDF times N.L; a light adds pi Cl times that in prism's convention
// (lambert's Kd Cs Cl N.L is pi Cl N.L Kd Cs / pi), so with a = roughness^2:
//   diffuse  = Cl Cd (N.L) fd,  Cd = base (1 - metallic),  fd = Cycles' principled diffuse without its 1/pi:
//              (1 - FV/2)(1 - FL/2) + RR (FL + FV + FL FV (RR - 1)),  RR = roughness (1 + L.V),
//              FL = (1 - N.L)^5, FV = (1 - N.V)^5
//   specular = pi Cl F D G1(N.L) G1(N.V) / (4 N.V),
//              D = a^2 / (pi (N.H^2 (a^2 - 1) + 1)^2),  G1(c) = 2c / (c + sqrt(c^2 + a^2 (1 - c^2))),
//              F = cspec0 (1 - FH) + FH,  FH = (Fdielectric(L.H, ior) - F0) / (1 - F0),
//              ior = 2 / (1 - sqrt(0.08 specular)) - 1 (so F0 = 0.08 specular),
//              cspec0 = clamp(mix(0.08 specular mix(1, base / lum(base), specular_tint), base, metallic), 0, 1)
// Both lobes are reciprocal: fd is symmetric in L and V, and so are D, G1 G1 / (N.L N.V) and L.H = V.H.
#include "core/shading/common.h"
#include "core/shading/fresnel.h"

#include <algorithm>
#include <cmath>

namespace prism::shading {

namespace {

constexpr float kPi = 3.14159265358979f;

// Cycles' schlick_fresnel: (1 - u)^5 with 1 - u clamped to [0, 1], so a cosine below 0 counts as 90
// degrees rather than growing without bound.
inline float schlickWeight(float u) {
  const float m = std::clamp(1.0f - u, 0.0f, 1.0f);
  const float m2 = m * m;
  return m2 * m2 * m;
}

// Smith's G1 for GGX in the form 2c / (c + sqrt(c^2 + a^2 (1 - c^2))), which is Cycles'
// 2 / (1 + sqrt(1 + a^2 tan^2)) multiplied through by c: no tan^2 to overflow as c -> 0.
// Divided by c it stays finite at c = 0 (2 / a), which is what lets the 1/N.V of the BRDF go
// without a floor.
inline float smithG1OverCosine(float c, float a2) {
  return 2.0f / (c + std::sqrt(c * c + a2 * (1.0f - c * c)));
}

enum class CsIs { Base, Diffuse };

class Principled final : public BatchedModel<Principled> {
 public:
  Principled(float Ka, glm::vec3 baseColour, float metallic, float roughness, float specular, float specularTint,
             CsIs cs)
      : Ka_(Ka),
        base_(baseColour),
        metallic_(metallic),
        roughness_(roughness),
        a2_(roughness * roughness * roughness * roughness),
        specular_(specular),
        specularTint_(specularTint),
        cs_(cs) {
    const float s = std::sqrt(0.08f * specular);
    ior_ = 2.0f / (1.0f - s) - 1.0f;
    F0_ = fresnelF0(1.0f, ior_);
  }

  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override {
    return ambientTerm(Ka_, Ia, diffuseColour(s));
  }

  Response illuminate(const SurfacePoint& s, const LightSample& l) const override { return respond(s, l, a2_); }
  glm::vec3 illuminateDiffuse(const SurfacePoint& s, const LightSample& l) const override {
    const float NL = glm::dot(s.N, l.L);
    return NL > 0.0f ? diffuse(s, l, NL) : glm::vec3(0.0f);
  }

  // GGX's half-vector spread is about alpha (its half maximum at 0.64 alpha); reflected directions
  // turn twice as far, and its tail is long: 4 alpha. A mirror's (no light lobe in Cycles) is moot.
  float specularLobeWidth() const override { return std::min(1.5707963f, std::max(0.01f, 4.0f * roughness_ * roughness_)); }

  // GGX puts alpha^2 / (alpha^2 + tan^2 theta) of its projected microfacet normals beyond theta
  // from N (its CDF), and a facet turned by theta reflects about 2 theta off the mirror direction.
  // 0 for a mirror, which has no light lobe (specular() below): all of it is tail.
  float specularTailAngle(float fraction) const override {
    const float a = roughness_ * roughness_;
    if (!(a2_ > 1e-7f)) return 0.0f;
    const float f = std::clamp(fraction, 1e-6f, 1.0f);
    return 2.0f * std::atan(a * std::sqrt((1.0f - f) / f));
  }

  // The specular colour's Schlick Fresnel at the view's cosine against the diffuse colour, each by
  // Cycles' luminance weights: a dielectric's 4 % lobe is a small share of a pale surface's light
  // until grazing angles, a metal's lobe all of it.
  float specularShare(const SurfacePoint& s) const override {
    const auto lum = [](const glm::vec3& c) { return 0.3f * c.x + 0.6f * c.y + 0.1f * c.z; };
    const float NV = std::clamp(glm::dot(s.N, s.V), 0.0f, 1.0f);
    const float fresnel = lum(specularColour(s)) + (1.0f - lum(specularColour(s))) * std::pow(1.0f - NV, 5.0f);
    const float diffuse = std::max(0.0f, lum(diffuseColour(s)));
    return fresnel + diffuse > 0.0f ? fresnel / (fresnel + diffuse) : 1.0f;
  }

  // Each source widens the GGX distribution D by its angular radius, alpha' = roughness^2 +
  // sqrt(omega / pi), as real-time sphere lights widen a highlight by their radius over their
  // distance. D stays normalised, so the lobe's energy is kept while a source larger than the lobe
  // is seen through all of it; the masking G stays the surface's own (a wider source is not a
  // rougher surface: widened, G took a tenth off a copper ball's glossy bounce, most of it at
  // grazing pixels). Measured (tests/test_principled.cpp): a roughness-0.1 white metal under a
  // uniform sky of 1024 sources reflects 0.995 of it so, 0.98 with half the radius, 0.5 without.
  glm::vec3 specularFromAreas(const SurfacePoint& s, const LightSample* ls, const float* solidAngle,
                              size_t n) const override {
    glm::vec3 sum(0.0f);
    const float NV = glm::dot(s.N, s.V);
    if (!(NV > 0.0f)) return sum;
    const float a = roughness_ * roughness_;
    const glm::vec3 cspec0 = specularColour(s);
    const float G1VOverNV = smithG1OverCosine(std::min(NV, 1.0f), a2_);
    for (size_t i = 0; i < n; ++i) {
      const float NL = glm::dot(s.N, ls[i].L);
      if (!(NL > 0.0f)) continue;
      const float widened = std::min(1.0f, a + std::sqrt(std::max(0.0f, solidAngle[i]) / kPi));
      sum += specular(ls[i], s.N, s.V, NL, widened * widened, s.spread, a2_, G1VOverNV, cspec0);
    }
    return sum;
  }

 private:
  Response respond(const SurfacePoint& s, const LightSample& l, float a2) const {
    Response r;
    const float NL = glm::dot(s.N, l.L);
    if (!(NL > 0.0f)) return r;  // Cycles' principled diffuse and GGX are both 0 below the horizon
    r.diffuse = diffuse(s, l, NL);
    const float NV = glm::dot(s.N, s.V);
    if (!(NV > 0.0f)) return r;
    r.specular = specular(l, s.N, s.V, NL, a2, s.spread, a2, smithG1OverCosine(std::min(NV, 1.0f), a2),
                          specularColour(s));
    return r;
  }

  // The principled diffuse for a light above the horizon (NL > 0).
  glm::vec3 diffuse(const SurfacePoint& s, const LightSample& l, float NL) const {
    const float NV = glm::dot(s.N, s.V);
    const float FL = schlickWeight(NL), FV = schlickWeight(NV);
    const float RR = roughness_ * std::clamp(glm::dot(l.L, s.V) + 1.0f, 0.0f, 2.0f);
    const float fd = (1.0f - 0.5f * FV) * (1.0f - 0.5f * FL) + RR * (FL + FV + FL * FV * (RR - 1.0f));
    return diffuseColour(s) * l.Cl * (std::min(NL, 1.0f) * fd);
  }

  // The GGX lobe for one light sample above the horizon (NL > 0) and a viewer above it (N.V > 0):
  // D of alpha^2 a2 filtered by the normals' spread (common.h's filteredGgx), G of alpha^2 masking
  // (the surface's own: an area source and the normals' spread widen only D, neither being a
  // rougher microsurface), with the viewer's share of G, G1(N.V) / N.V, and cspec0 =
  // specularColour() given, as they hold for every light a point sees.
  glm::vec3 specular(const LightSample& l, const glm::vec3& N, const glm::vec3& V, float NL, float a2, float spread,
                     float masking, float G1VOverNV, const glm::vec3& cspec0) const {
    // Cycles returns no GGX reflection from a light for a^2 <= 1e-7 (roughness below 0.018): such a
    // surface is a mirror, which only its reflected rays see.
    if (!(a2 > 1e-7f)) return glm::vec3(0.0f);
    const glm::vec3 H = halfVector(V, l.L, N);
    const float NH = std::clamp(glm::dot(N, H), 0.0f, 1.0f), LH = std::clamp(glm::dot(l.L, H), 0.0f, 1.0f);
    // D's denominator N.H^2 (a^2 - 1) + 1 written as a^2 N.H^2 + sin^2, the sine from N x H: near
    // N.H = 1 the former cancels to a^2 and loses 1e-7 / a^2 of itself (1e-4 at roughness 0.2).
    const glm::vec3 NxH = glm::cross(N, H);
    const float D = filteredGgx(NH, std::min(glm::dot(NxH, NxH), 1.0f), a2, spread);
    const float G1L = std::min(NL, 1.0f) * smithG1OverCosine(std::min(NL, 1.0f), masking);
    // Clamped: float rounding at L.H = 1 would otherwise take a black cspec0 a hair below 0.
    const float FH = std::clamp((fresnelDielectric(LH, 1.0f, ior_) - F0_) / (1.0f - F0_), 0.0f, 1.0f);
    const glm::vec3 F = cspec0 * (1.0f - FH) + glm::vec3(FH);
    const float lobe = kPi * D * G1L * G1VOverNV * 0.25f;
    return l.Cl * F * (std::isfinite(lobe) ? lobe : 0.0f);
  }

  glm::vec3 baseColour(const SurfacePoint& s) const { return cs_ == CsIs::Base ? base_ * s.Cs : base_; }

  glm::vec3 diffuseColour(const SurfacePoint& s) const {
    return cs_ == CsIs::Base ? baseColour(s) * (1.0f - metallic_) : s.Cs;
  }

  // svm/closure.h's cspec0: the dielectric's 0.08 specular, optionally tinted toward the base
  // colour's hue (the base divided by Cycles' luminance approximation 0.3 R + 0.6 G + 0.1 B), mixed
  // toward the base colour itself by metallic; clamped to [0, 1] as bsdf_microfacet_ggx_fresnel_setup
  // does.
  glm::vec3 specularColour(const SurfacePoint& s) const {
    const glm::vec3 base = baseColour(s);
    const float lum = 0.3f * base.x + 0.6f * base.y + 0.1f * base.z;
    const glm::vec3 hue = lum > 0.0f ? base / lum : glm::vec3(1.0f);
    const glm::vec3 tint = glm::vec3(1.0f - specularTint_) + hue * specularTint_;
    const glm::vec3 c = 0.08f * specular_ * tint * (1.0f - metallic_) + base * metallic_;
    return glm::clamp(c, glm::vec3(0.0f), glm::vec3(1.0f));
  }

  float Ka_;
  glm::vec3 base_;
  float metallic_, roughness_, a2_, specular_, specularTint_;
  CsIs cs_;
  float ior_, F0_;
};

}  // namespace

const ModelInfo& principledModel() {
  static const ModelInfo info{
      "principled",
      "Blender 3.4 Principled BSDF v1 under direct light: Cycles' principled diffuse + GGX with Smith G and "
      "the principled Fresnel (no sheen, clearcoat, subsurface, transmission, multiscatter)",
      {{"Ka", "number", 1.0, "ambient reflection coefficient (of the diffuse colour)"},
       {"base_color", "color", 1.0, "Base Color; times Cs where cs is base"},
       {"metallic", "number", 0.0, "Metallic, in [0, 1]"},
       {"roughness", "number", 0.5, "Roughness, in [0, 1]: GGX alpha = roughness^2; also the diffuse's retro-reflection"},
       {"specular", "number", 0.5, "Specular, in [0, 1]: normal-incidence reflectance 0.08 specular"},
       {"specular_tint", "number", 0.0, "Specular Tint, in [0, 1]: tints the dielectric specular toward the base hue"},
       {"cs",
        "choice",
        "base",
        "what Cs is: base (the base colour is base_color Cs, as any model's surface colour) or diffuse (Cs is the "
        "diffuse colour base (1 - metallic), as Cycles' DiffCol pass holds it; base_color then drives only the "
        "specular)",
        {"base", "diffuse"}}},
      [](ModelParams& p) {
        return std::make_unique<Principled>(p.nonNegative("Ka"), p.colour("base_color"), p.fraction("metallic"),
                                            p.fraction("roughness"), p.fraction("specular"),
                                            p.fraction("specular_tint"),
                                            p.choice("cs") == "diffuse" ? CsIs::Diffuse : CsIs::Base);
      }};
  return info;
}

}  // namespace prism::shading
