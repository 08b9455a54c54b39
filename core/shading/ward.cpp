// Ward's anisotropic model (Ward 1992) as the lecture's LocIllumWardAnisotropic writes it (after
// Advanced RenderMan):
//   Ks specularcolor Cl N.L exp(-2 ((H.X/ax)^2 + (H.Y/ay)^2) / (1 + H.N)) / (4 ax ay sqrt(N.L N.V)),
// plus Lambert and ambient terms. X is the tangent: the world `direction` parameter projected into
// the tangent plane, or the surface parameterisation's tangent where no direction is given; Y = N x X.
// (The lecture's formula prints H.X over ay in its second term; its listing, and this code, use H.Y.)
// The exponent -2(...)/(1 + H.N) is the listing's; Ward's paper writes -tan^2(delta)(cos^2/ax^2 +
// sin^2/ay^2) = -((H.X/ax)^2 + (H.Y/ay)^2)/(H.N)^2. Both agree at the peak and differ off it.
// N.V is floored at 1e-4 as the listing clamps it; reciprocal wherever the floor does not bind.
#include "core/shading/common.h"

namespace prism::shading {

namespace {
class Ward final : public BatchedModel<Ward> {
 public:
  Ward(float Ka, float Kd, float Ks, float alphaX, float alphaY, glm::vec3 direction, glm::vec3 specularColour)
      : Ka_(Ka),
        Kd_(Kd),
        Ks_(Ks),
        alphaX_(clampedRoughness(alphaX)),
        alphaY_(clampedRoughness(alphaY)),
        direction_(direction),
        specularColour_(specularColour) {}
  glm::vec3 ambient(const SurfacePoint& s, const glm::vec3& Ia) const override { return ambientTerm(Ka_, Ia, s.Cs); }
  bool usesTangent() const override { return glm::dot(direction_, direction_) == 0.0f; }
  Response illuminate(const SurfacePoint& s, const LightSample& l) const override {
    Response r{lambertTerm(Kd_, s, l), glm::vec3(0.0f)};
    const float NL = glm::dot(s.N, l.L), NV = glm::dot(s.N, s.V);
    if (!(NL > 0.0f) || !(NV > 0.0f)) return r;
    const bool hasDirection = glm::dot(direction_, direction_) > 0.0f;
    const glm::vec3 X = tangentInPlane(s.N, hasDirection ? direction_ : s.T);
    const glm::vec3 Y = glm::cross(s.N, X);
    const glm::vec3 H = halfVector(s.V, l.L, s.N);
    const float HN = std::max(glm::dot(H, s.N), 0.0f);
    // Ward's alphas are Beckmann slopes: widened by the normals' spread (common.h), and the lobe,
    // normalised by 1 / (ax ay), keeps its energy.
    float ax = alphaX_, ay = alphaY_;
    if (s.spread > 0.0f) {
      ax = std::sqrt(widenedSlopeSquared(ax * ax, s.spread));
      ay = std::sqrt(widenedSlopeSquared(ay * ay, s.spread));
    }
    const float hx = glm::dot(H, X) / ax, hy = glm::dot(H, Y) / ay;
    const float exponent = 2.0f * (hx * hx + hy * hy) / (1.0f + HN);
    // N.L / sqrt(N.L N.V) as one square root, so tiny cosines cannot underflow to 0/0.
    const float lobe = std::exp(-exponent) * std::sqrt(NL / flooredCosine(NV)) / (4.0f * ax * ay);
    if (std::isfinite(lobe)) r.specular = Ks_ * specularColour_ * l.Cl * lobe;
    return r;
  }

 private:
  float Ka_, Kd_, Ks_, alphaX_, alphaY_;
  glm::vec3 direction_;
  glm::vec3 specularColour_;
};
}  // namespace

const ModelInfo& wardModel() {
  static const ModelInfo info{
      "ward",
      "Ward anisotropic: ambient + Lambert + Ks specularcolor N.L exp(-2((H.X/ax)^2 + (H.Y/ay)^2)/(1 + H.N)) / "
      "(4 ax ay sqrt(N.L N.V))",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"alpha_x", "number", 0.15, "rms slope along the tangent X (the lecture's xroughness; floored at 1e-3)"},
       {"alpha_y", "number", 0.5, "rms slope along Y = N x X (yroughness; floored at 1e-3)"},
       {"direction", "vector", {0.0, 0.0, 0.0},
        "world direction of X, projected into the tangent plane; [0,0,0] takes the surface's own tangent"},
       {"specularcolor", "color", 1.0, "highlight colour"}},
      [](ModelParams& p) {
        return std::make_unique<Ward>(p.nonNegative("Ka"), p.nonNegative("Kd"), p.nonNegative("Ks"),
                                      p.nonNegative("alpha_x"), p.nonNegative("alpha_y"), p.vec3("direction"),
                                      p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
