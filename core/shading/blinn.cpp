// Blinn's half-vector model: the Phong equation with (R.L)^n replaced by (N.H)^n, H = norm(L + V),
// the orientation of the microfacet that mirrors L into V.
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Blinn final : public Model {
 public:
  Blinn(float Ka, float Kd, float Ks, float size, glm::vec3 spec)
      : Ka_(Ka), Kd_(Kd), Ks_(Ks), size_(size), spec_(spec) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override {
    return ambientTerm(Ka_, Ia, s.Cs);
  }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    return {lambertTerm(Kd_, s, l), Ks_ * spec_ * l.Cl * blinnLobe(s, l.L, size_)};
  }

 private:
  float Ka_, Kd_, Ks_, size_;
  glm::vec3 spec_;
};
}  // namespace

const ModelInfo& blinnModel() {
  static const ModelInfo info{
      "blinn",
      "Blinn-Phong: ambient + Lambert + Ks specularcolor (N.H)^size",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"size", "number", 64.0, "exponent on N.H; about 4x Phong's for a similar highlight"},
       {"specularcolor", "colour", 1.0, "highlight colour"}},
      [](ModelParams& p) {
        return std::make_unique<Blinn>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("Ks"),
                                       p.nonNegative("size"), p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
