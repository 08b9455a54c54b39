// RenderMan's plastic: Cs (Ka ambient + Kd diffuse) + specularcolor Ks specular(roughness), with
// specular() the RenderMan Interface's (N.H)^(1/roughness). The highlight takes the light's colour,
// not the surface's: plastic is pigment in a clear binder, as the lecture says. (The lecture's
// basicPlastic listing multiplies the highlight by Cs through its parentheses; prism follows the
// standard shader and the lecture's prose instead.)
#include "core/shading/common.h"

namespace prism::shading {

const ModelInfo& plasticModel() {
  static const ModelInfo info{
      "plastic",
      "RenderMan plastic: Cs (Ka ambient + Kd diffuse) + Ks specularcolor (N.H)^(1/roughness)",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"roughness", "number", 0.1, "highlight width; the exponent is 1/roughness"},
       {"specularcolor", "color", 1.0, "highlight colour"}},
      [](ModelParams& p) {
        // Roughness 0 would be an infinite exponent: a mirror's highlight, invisible from a point light.
        const float exponent = 1.0f / std::max(p.nonNegative("roughness"), 1e-6f);
        return std::make_unique<AmbientDiffuseSpecular<blinnLobe>>(p.nonNegative("Ka"), p.nonNegative("Kd"),
                                                                   p.nonNegative("Ks"), exponent,
                                                                   p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
