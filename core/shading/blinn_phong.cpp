// Blinn's half-vector model: the Phong equation with (R.L)^n replaced by (N.H)^n, H = norm(L + V),
// the orientation of the microfacet that mirrors L into V. (The lecture's full RenderMan Blinn
// shader, with geometric attenuation and Fresnel, is `blinn`.)
#include "core/shading/common.h"

namespace prism::shading {

const ModelInfo& blinnPhongModel() {
  static const ModelInfo info{
      "blinn_phong",
      "Blinn-Phong: ambient + Lambert + Ks specularcolor (N.H)^size",
      {{"Ka", "number", 1.0, "ambient reflection coefficient"},
       {"Kd", "number", 0.5, "diffuse reflection coefficient"},
       {"Ks", "number", 0.5, "specular reflection coefficient"},
       {"size", "number", 64.0, "exponent on N.H; about 4x Phong's for a similar highlight"},
       {"specularcolor", "color", 1.0, "highlight colour"}},
      [](ModelParams& p) {
        return std::make_unique<AmbientDiffuseSpecular<blinnLobe>>(p.nonNegative("Ka"), p.nonNegative("Kd"),
                                                                   p.nonNegative("Ks"), p.nonNegative("size"),
                                                                   p.colour("specularcolor"));
      }};
  return info;
}

}  // namespace prism::shading
