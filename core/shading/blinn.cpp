// The lecture's RenderMan Blinn shader (Blinn 1977, "Models of light reflection for computer
// synthesized pictures"): specular = D Gg Ff with
//   D  = (c^2 / (N.H^2 (c^2 - 1) + 1))^2, Blinn's Trowbridge-Reitz distribution, c = eccentricity
//        (the lecture's listing computes E = 1/(c^2 - 1) for it but lost the line that uses it);
//   Gg = min(1, 2 N.H N.V / V.H, 2 N.H N.L / V.H) / N.V, the listing's branches written as one min;
//   Ff = (1 - V.H)^3 + (1 - (1 - V.H)^3) specularRollOff, the "poor man's Fresnel".
// The listing assigns Blinn = Gg Ff SpecColour without Cl inside its illuminance loop, so only the
// last light would count, unscaled; here each light's Cl scales its own term and the caller sums
// them, as in every other model. The listing has no ambient term; Ka is added for parity with
// phong and plastic (set it to 0 for the listing's look).
//
// Reciprocal: response / (Cl N.L) = Ks D G Ff / (N.L N.V), and D, G and V.H = L.H are symmetric in L
// and V.
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Blinn final : public BatchedModel<Blinn> {
 public:
  Blinn(float Ka, float Kd, float Ks, float rollOff, float eccentricity, glm::vec3 specularColour)
      : Ka_(Ka),
        Kd_(Kd),
        Ks_(Ks),
        rollOff_(rollOff),
        eccentricity_(clampedRoughness(eccentricity)),
        specularColour_(specularColour) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override { return ambientTerm(Ka_, Ia, s.Cs); }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    Response r{lambertTerm(Kd_, s, l), glm::vec3(0.0f)};
    HalfAngles a;
    if (!halfAngles(s, l.L, a)) return r;
    const float NL = a.NL, NV = a.NV, NH = a.NH, VH = a.VH;
    // D3 = pi c^2 D_GGX(c), so filtered by the normals' spread as GGX is (common.h), energy kept.
    float D = trowbridgeReitzBlinn(NH, eccentricity_);
    if (s.spread > 0.0f) {
      const float c2 = eccentricity_ * eccentricity_;
      D = 3.14159265358979f * c2 * filteredGgx(NH, std::max(0.0f, 1.0f - NH * NH), c2, s.spread);
    }
    const float Gg = vGrooveAttenuation(NH, NV, NL, VH) / flooredCosine(NV);
    const float grazing = (1.0f - VH) * (1.0f - VH) * (1.0f - VH);
    const float Ff = grazing + (1.0f - grazing) * rollOff_;
    r.specular = Ks_ * specularColour_ * l.Cl * (D * Gg * Ff);
    return r;
  }

 private:
  float Ka_, Kd_, Ks_, rollOff_, eccentricity_;
  glm::vec3 specularColour_;
};
}  // namespace

const ModelInfo& blinnModel() {
  static const ModelInfo info{
      "blinn",
      "RenderMan Blinn: ambient + Lambert + Ks specularcolor D Gg Ff (Trowbridge-Reitz D, V-groove G / N.V, "
      "poor man's Fresnel)",
      {{"Ka", "number", 1.0, "ambient reflection coefficient (the lecture's listing has none)"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"specularRollOff", "number", 0.002, "the poor man's Fresnel at normal incidence (F0); 1 at grazing"},
       {"eccentricity", "number", 1.0, "Blinn's c: 0 (floored at 1e-3) a sharp highlight, 1 no highlight shape"},
       {"specularcolor", "color", 1.0, "highlight colour (the listing's SpecColour)"}},
      [](ModelParams& p) {
        return std::make_unique<Blinn>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("Ks"),
                                       p.nonNegative("specularRollOff"), p.nonNegative("eccentricity"),
                                       p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
