// Cook and Torrance's model as the lecture writes it:
//   R = F/pi D/(N.L) G/(N.V),  D = exp(-(tan(beta)/m)^2) / (4 m^2 cos^4(beta)),
//   G = min(1, 2 N.H N.V / V.H, 2 N.H N.L / V.H),  F = Fresnel at V.H with index `ior`.
// R is a physical BRDF: the lecture's D is pi/4 times the unit-normalised Beckmann, so
// R = F D_physical G / (4 N.L N.V). A light adds pi Cl (N.L) R in prism's RenderMan convention (Lambert's
// Kd Cs Cl N.L is pi Cl N.L times the BRDF Kd Cs / pi), so the specular response is
// Ks specularcolor Cl F D G / N.V: the lecture's 1/pi and 1/(N.L) cancel the light's pi and N.L.
// Dividing by N.L once is what makes it reciprocal: response / (Cl N.L) = Ks F D G / (N.L N.V).
#include "core/shading/common.h"
#include "core/shading/fresnel.h"

namespace prism::shading {

namespace {
class CookTorrance final : public BatchedModel<CookTorrance> {
 public:
  CookTorrance(float Ka, float Kd, float Ks, float m, float ior, FresnelMethod fresnel, glm::vec3 specularColour)
      : Ka_(Ka),
        Kd_(Kd),
        Ks_(Ks),
        m_(clampedRoughness(m)),
        ior_(ior),
        fresnel_(fresnel),
        specularColour_(specularColour) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override { return ambientTerm(Ka_, Ia, s.Cs); }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    Response r{lambertTerm(Kd_, s, l), glm::vec3(0.0f)};
    HalfAngles a;
    if (!halfAngles(s, l.L, a)) return r;
    const float NL = a.NL, NV = a.NV, NH = a.NH, VH = a.VH;
    // Normalised for any m, so widening m (common.h) keeps the lobe's energy.
    const float D = beckmannLecture(NH, s.spread > 0.0f ? std::sqrt(widenedSlopeSquared(m_ * m_, s.spread)) : m_);
    if (D == 0.0f) return r;
    const float F = fresnelWeight(fresnel_, VH, ior_);
    const float G = vGrooveAttenuation(NH, NV, NL, VH);
    r.specular = Ks_ * specularColour_ * l.Cl * (F * D * G / flooredCosine(NV));
    return r;
  }

 private:
  float Ka_, Kd_, Ks_, m_, ior_;
  FresnelMethod fresnel_;
  glm::vec3 specularColour_;
};

}  // namespace

const ModelInfo& cookTorranceModel() {
  static const ModelInfo info{
      "cook_torrance",
      "Cook-Torrance: ambient + Lambert + Ks specularcolor F D G / N.V (lecture's Beckmann D, V-groove G, "
      "dielectric F)",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 1.0, "specular reflection coefficient"},
       {"roughness", "number", 0.3, "Beckmann m, the rms slope of the microfacets (floored at 1e-3)"},
       {"ior", "number", 1.5, "index of refraction of the surface, seen from air, for F"},
       {"fresnel", "choice", "exact", "F: exact (dielectric), schlick, or none (F = 1)", {"exact", "schlick", "none"}},
       {"specularcolor", "color", 1.0, "highlight colour (tints F; 1 for dielectrics)"}},
      [](ModelParams& p) {
        return std::make_unique<CookTorrance>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("Ks"),
                                              p.nonNegative("roughness"), p.positive("ior"),
                                              fresnelMethodNamed(p.choice("fresnel")), p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
