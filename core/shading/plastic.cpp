// RenderMan's plastic: Cs (Ka ambient + Kd diffuse) + specularcolor Ks specular(roughness), with
// specular() the RenderMan Interface's (N.H)^(1/roughness). The highlight takes the light's colour,
// not the surface's: plastic is pigment in a clear binder, as the lecture says. (The lecture's
// basicPlastic listing multiplies the highlight by Cs through its parentheses; prism follows the
// standard shader and the lecture's prose instead.)
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Plastic final : public Model {
 public:
  Plastic(float Ka, float Kd, float Ks, float roughness, glm::vec3 spec)
      : Ka_(Ka), Kd_(Kd), Ks_(Ks), exponent_(1.0f / std::max(roughness, 1e-6f)), spec_(spec) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override {
    return ambientTerm(Ka_, Ia, s.Cs);
  }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    return {lambertTerm(Kd_, s, l), Ks_ * spec_ * l.Cl * blinnLobe(s, l.L, exponent_)};
  }

 private:
  float Ka_, Kd_, Ks_, exponent_;
  glm::vec3 spec_;
};
}  // namespace

const ModelInfo& plasticModel() {
  static const ModelInfo info{
      "plastic",
      "RenderMan plastic: Cs (Ka ambient + Kd diffuse) + Ks specularcolor (N.H)^(1/roughness)",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"roughness", "number", 0.1, "highlight width; the exponent is 1/roughness"},
       {"specularcolor", "colour", 1.0, "highlight colour"}},
      [](ModelParams& p) {
        return std::make_unique<Plastic>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("Ks"),
                                         p.nonNegative("roughness"), p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
