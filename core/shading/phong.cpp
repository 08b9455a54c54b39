// The Phong illumination equation of the lecture:
//   I = Ia Ka Cs + Σ Cl [Kd Cs (N.L) + Ks specularcolor (R.L)^size],  R = reflect(-V, N).
#include "core/shading/common.h"

namespace prism::shading {

const ModelInfo& phongModel() {
  static const ModelInfo info{
      "phong",
      "Phong: ambient + Lambert + Ks specularcolor (R.L)^size",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"size", "number", 32.0, "Phong exponent n; larger is a tighter highlight"},
       {"specularcolor", "color", 1.0, "highlight colour (the light's colour for plastics)"}},
      [](ModelParams& p) {
        return std::make_unique<AmbientDiffuseSpecular<phongLobe>>(p.nonNegative("Ka"), p.nonNegative("Kd"),
                                                                   p.nonNegative("Ks"), p.nonNegative("size"),
                                                                   p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
