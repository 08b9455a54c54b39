#include "core/shading/reflection.h"

#include "core/json_reader.h"

namespace prism::shading {

Reflection parseReflection(JsonReader r) {
  Reflection refl;
  refl.Kr = float(r.number("Kr", 1.0, 0.0, 1.0, "a weight in [0, 1]"));
  refl.colour = r.colour("color", glm::vec3(1.0f));
  refl.fresnel = fresnelMethodNamed(r.choice("fresnel", {"none", "schlick", "exact"}, "none"));
  refl.ior = float(r.number("ior", 1.5, 1.0, 10.0, "an index of refraction in [1, 10]"));
  refl.blend = r.boolean("blend", false);
  r.finish();
  return refl;
}

}  // namespace prism::shading
