// Oren and Nayar's rough diffuse model in the lecture's (qualitative) form:
//   Kd Cs Cl cos(theta_i) (A + B max(0, cos(phi_i - phi_r)) sin(alpha) tan(beta)),
//   A = 1 - 0.5 s^2 / (s^2 + 0.33),  B = 0.45 s^2 / (s^2 + 0.09),  alpha = max(theta_i, theta_r),
//   beta = min(theta_i, theta_r),  s = sigma, the standard deviation of the facet angle in radians.
// Without the lecture's 1/pi, like lambert. At sigma = 0, A is exactly 1 and B exactly 0, and the term
// is computed as lambertTerm's product times that factor of 1, so it equals lambert bit for bit.
// Reciprocal: response / (Cl N.L) is symmetric in the two angles and the azimuth difference.
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class OrenNayar final : public BatchedModel<OrenNayar> {
 public:
  OrenNayar(float Ka, float Kd, float sigma)
      : Ka_(Ka),
        Kd_(Kd),
        A_(1.0f - 0.5f * sigma * sigma / (sigma * sigma + 0.33f)),
        B_(0.45f * sigma * sigma / (sigma * sigma + 0.09f)) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override { return ambientTerm(Ka_, Ia, s.Cs); }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    return {Kd_ * s.Cs * l.Cl * (positiveDot(s.N, l.L) * roughnessFactor(s, l.L)), glm::vec3(0.0f)};
  }

 private:
  // A + B max(0, cos(phi_i - phi_r)) sin(alpha) tan(beta), from cosines only (no acos).
  float roughnessFactor(const SurfacePoint& s, const glm::vec3& L) const {
    const float cosI = glm::dot(s.N, L);
    if (B_ == 0.0f || !(cosI > 0.0f)) return A_;
    const float cosR = std::clamp(glm::dot(s.N, s.V), 0.0f, 1.0f);
    const glm::vec3 Vp = s.V - s.N * glm::dot(s.N, s.V), Lp = L - s.N * cosI;
    const float lengths2 = glm::dot(Vp, Vp) * glm::dot(Lp, Lp);
    // V or L along N: no azimuth, and sin(alpha) tan(beta) has a zero factor anyway.
    if (!(lengths2 > 1e-20f)) return A_;
    const float cosPhi = glm::dot(Vp, Lp) / std::sqrt(lengths2);
    if (!(cosPhi > 0.0f)) return A_;
    const float cosAlpha = std::min(cosI, cosR), cosBeta = std::max(cosI, cosR);
    const float sinAlpha = std::sqrt(std::max(0.0f, 1.0f - cosAlpha * cosAlpha));
    const float tanBeta = std::sqrt(std::max(0.0f, 1.0f - cosBeta * cosBeta)) / cosBeta;
    const float f = A_ + B_ * std::min(cosPhi, 1.0f) * sinAlpha * tanBeta;
    return std::isfinite(f) ? f : A_;
  }

  float Ka_, Kd_, A_, B_;
};
}  // namespace

const ModelInfo& orenNayarModel() {
  static const ModelInfo info{
      "oren_nayar",
      "Oren-Nayar rough diffuse: Ka Ia Cs + Kd Cs Cl N.L (A + B max(0, cos dphi) sin(alpha) tan(beta))",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 1.0, "diffuse reflection coefficient"},
       {"roughness", "number", 0.3, "sigma, the facet angle's standard deviation in radians; 0 is lambert"}},
      [](ModelParams& p) {
        return std::make_unique<OrenNayar>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("roughness"));
      }};
  return info;
}

}  // namespace prism::shading
