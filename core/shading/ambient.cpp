// The ambient model, I = Ia Ka Cs: the scene's ambient light scaled per material; directional
// lights are ignored.
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Ambient final : public Model {
 public:
  explicit Ambient(float Ka) : Ka_(Ka) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override {
    return ambientTerm(Ka_, Ia, s.Cs);
  }
  bool usesLights() const override { return false; }

 private:
  float Ka_;
};
}  // namespace

const ModelInfo& ambientModel() {
  static const ModelInfo info{
      "ambient",
      "ambient only: Ka Ia Cs",
      {{"Ka", "number", 0.5, "ambient reflection coefficient"}},
      [](ModelParams& p) { return std::make_unique<Ambient>(p.nonNegative("Ka")); }};
  return info;
}

}  // namespace prism::shading
