// The Phong illumination equation of the lecture:
//   I = Ia Ka Cs + Σ Cl [Kd Cs (N.L) + Ks specularcolor (R.L)^size],  R = reflect(-V, N).
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Phong final : public Model {
 public:
  Phong(float Ka, float Kd, float Ks, float size, glm::vec3 spec)
      : Ka_(Ka), Kd_(Kd), Ks_(Ks), size_(size), spec_(spec) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override {
    return ambientTerm(Ka_, Ia, s.Cs);
  }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    return {lambertTerm(Kd_, s, l), Ks_ * spec_ * l.Cl * phongLobe(s, l.L, size_)};
  }

 private:
  float Ka_, Kd_, Ks_, size_;
  glm::vec3 spec_;
};
}  // namespace

const ModelInfo& phongModel() {
  static const ModelInfo info{
      "phong",
      "Phong: ambient + Lambert + Ks specularcolor (R.L)^size",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"size", "number", 32.0, "Phong exponent n; larger is a tighter highlight"},
       {"specularcolor", "colour", 1.0, "highlight colour (the light's colour for plastics)"}},
      [](ModelParams& p) {
        return std::make_unique<Phong>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("Ks"),
                                       p.nonNegative("size"), p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
