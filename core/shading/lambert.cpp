// Lambert's model, I = Ia Ka Cs + Σ Cl Kd Cs max(N.L, 0): equal intensity in every direction.
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Lambert final : public BatchedModel<Lambert> {
 public:
  Lambert(float Ka, float Kd) : Ka_(Ka), Kd_(Kd) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override {
    return ambientTerm(Ka_, Ia, s.Cs);
  }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    return {lambertTerm(Kd_, s, l), glm::vec3(0.0f)};
  }

 private:
  float Ka_, Kd_;
};
}  // namespace

const ModelInfo& lambertModel() {
  static const ModelInfo info{
      "lambert",
      "diffuse: Ka Ia Cs + Kd Cs Cl max(N.L, 0)",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 1.0, "diffuse reflection coefficient"}},
      [](ModelParams& p) { return std::make_unique<Lambert>(p.nonNegative("Ka"), p.nonNegative("Kd")); }};
  return info;
}

}  // namespace prism::shading
