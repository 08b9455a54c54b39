// The constant model, I = Ki: a self-illuminated surface of colour Cs. It ignores every light,
// so it lands in the emission pass.
#include "core/shading/model.h"

namespace prism::shading {

namespace {
class Constant final : public Model {
 public:
  explicit Constant(float Ki) : Ki_(Ki) {}
  glm::vec3 emission(const SurfacePoint& s) const override { return Ki_ * s.Cs; }
  bool usesLights() const override { return false; }

 private:
  float Ki_;
};
}  // namespace

const ModelInfo& constantModel() {
  static const ModelInfo info{
      "constant",
      "self-illuminated: emission = Ki Cs, no light is looked at",
      {{"Ki", "number", 1.0, "emission intensity"}},
      [](ModelParams& p) { return std::make_unique<Constant>(p.nonNegative("Ki")); }};
  return info;
}

}  // namespace prism::shading
