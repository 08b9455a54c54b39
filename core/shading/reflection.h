#pragma once
// Ray-traced mirror reflection as a material describes it, and what it leaves of the surface's own
// shading. The renderer weights a reflection with it, and the relight and fresnel_mix nodes undo
// or redo that weighting from passes: they must agree to the bit, so the rule lives here once.
#include "core/shading/fresnel.h"

#include <glm/vec3.hpp>

namespace prism {
class JsonReader;
}

namespace prism::shading {

// What a Fresnel-blended surface keeps of its local shading when `reflectionWeight` (Kr·F, times
// any mask) goes to the reflection: 1 − Kr·F, as a Fresnel mix of the two would.
inline float keepBeside(float reflectionWeight) { return 1.0f - reflectionWeight; }

// Weighted Kr·F·colour with F from the view angle. A blended material also scales its local
// shading by keep().
struct Reflection {
  float Kr = 0.0f;
  glm::vec3 colour{1.0f};
  FresnelMethod fresnel = FresnelMethod::None;
  float ior = 1.5f;
  bool blend = false;
  bool reflects() const { return Kr > 0.0f; }
  // Kr·F at this cosine between the normal and the view direction.
  float weight(float cosView) const { return Kr * fresnelWeight(fresnel, cosView, ior); }
  // The factor on the local shading at this cosine: 1 − Kr·F for a blended material that
  // reflects, 1 otherwise.
  float keep(float cosView) const { return blend && reflects() ? keepBeside(weight(cosView)) : 1.0f; }
};

// A material's "reflection" object (docs/scene-format.md), as scenes and graph nodes write it.
Reflection parseReflection(JsonReader reader);

}  // namespace prism::shading

namespace prism {
using shading::Reflection;
using shading::parseReflection;
}  // namespace prism
