#pragma once
#include <cstddef>
#include <cstdint>
// The light shaders of the lecture (RenderMan's ambientlight, pointlight, distantlight and
// spotlight), shared by the renderer and the relight node so both light a point identically.
#include "core/json_reader.h"
#include "core/shading/model.h"

#include <glm/vec3.hpp>

#include <optional>
#include <string>
#include <vector>

namespace prism {

enum class LightType { Ambient, Point, Distant, Spot };
enum class Falloff { None, Linear, InverseSquare };
// What a point or spot light with a radius is (docs/scene-format.md has both formulas).
enum class LightShape {
  // A sphere: a point that sees all of it gets Cl = I·falloff(d), as from its centre.
  Sphere,
  // Cycles 3.4's point light: a disc of the radius facing the shaded point, which gives a Lambert
  // surface d²/(d² + r²) of the sphere's light.
  Disc,
};

// A Blender AREA light's surface: a rectangle, or the ellipse inscribed in it, of full extents
// `u` and `v` (world vectors; their lengths are Blender's size and size_y) about the light's
// `from`, emitting as a Lambert surface from its front (toward `to`) only.
struct AreaShape {
  glm::vec3 u{0.0f}, v{0.0f};
  bool round = false;
  float area() const;  // Cycles' (scene/light.cpp): |u| |v|, times pi/4 when round
};

struct Light {
  LightType type = LightType::Point;
  std::string name;
  glm::vec3 colour{1.0f};
  float intensity = 1.0f;
  glm::vec3 from{0.0f};
  glm::vec3 to{0.0f, 0.0f, -1.0f};  // distant and spot: the light points from -> to
  Falloff falloff = Falloff::InverseSquare;
  // Spot only. Set through setCone(), which also caches the cosines the shading loop needs.
  float coneAngle = 0.5235988f;       // radians
  float coneDeltaAngle = 0.0872665f;  // radians; the soft edge inside the cone
  float cosOutside = 0.8660254f, cosInside = 0.9063078f;
  float beamDistribution = 2.0f;      // cos^beam falloff toward the cone's edge
  bool castShadows = true;
  // Soft shadows: a point or spot light of this radius casts its shadow rays toward a disc of it
  // facing the shaded point (the sphere's outline, or the disc itself); a distant light subtends
  // a cone of this half angle (radians). Shading uses the light's centre, scaled by the shape's
  // factor (so unshadowed passes and relighting stay exact); the visibility is an average over
  // shadowSamples rays toward points of the light.
  float radius = 0.0f;
  LightShape shape = LightShape::Sphere;
  float angularRadius = 0.0f;
  int shadowSamples = 1;
  bool isArea() const { return radius > 0.0f || angularRadius > 0.0f; }

  // A Blender AREA light: a spot at the centre whose cone is the front half-space and whose beam
  // falls off as the cosine (a Lambert emitter's), of the whole surface's intensity head on. Only
  // the relight models the surface, through areaSamples(); every other consumer refuses a light
  // that has one.
  std::optional<AreaShape> area;

  void setCone(float angleRadians, float deltaRadians);

  // What this light delivers to point P: the unit direction toward it, the colour arriving, and
  // the distance for a shadow ray (infinite for distant lights). False when nothing arrives:
  // ambient lights, points outside a spot's cone, a point at the light's own position.
  bool illuminate(const glm::vec3& P, shading::LightSample& sample, float& distance) const;
  // The same for n points at once (lit[i] is illuminate()'s answer for P[i]), with the type
  // decided once for the batch: the relight samples every light for whole spans of pixels.
  void illuminate(const glm::vec3* P, size_t n, shading::LightSample* sample, float* distance, uint8_t* lit) const;
  // The shadow ray toward the light's point (u1, u2) in [0,1)^2, for a point P that illuminate()
  // gave `sample` and `distance`: its direction and length (infinite for distant lights).
  void shadowRay(const glm::vec3& P, const shading::LightSample& sample, float distance, float u1, float u2,
                 glm::vec3& direction, float& length) const;
  // Ia: what an ambient light adds to every point.
  glm::vec3 ambient() const { return type == LightType::Ambient ? intensity * colour : glm::vec3(0.0f); }
};

// An area light as side x side spots over its surface, one at the centre of each stratum of equal
// area (a round light's strata mapped onto the ellipse by Shirley and Chiu's concentric map), each
// a Lambert emitter of 1 / side^2 of the light's intensity: the surface's light, to the strata's
// resolution. `light` must have an area.
std::vector<Light> areaSamples(const Light& light, int side);

// Reads one light: a scene's, {"name": ..., "blender": {...}}, or Blender's own keys beside its
// name (an upper-case type, as camera.json writes them). `index` names lights that have no "name"
// ("light3").
Light parseLight(JsonReader& reader, int index);

const char* lightTypeName(LightType type);

// One light of a node's list, before parseLight: where it sits (for messages) and its JSON, with
// "name" filled in from an object's key.
struct LightEntry {
  std::string path;  // "parameter 'lights'[0]" or "parameter 'lights'.key"
  nlohmann::json light;
};
// The lights of a parameter in either form every op takes (docs/graph-format.md): an array
// [{"name": ..., light}] or an object {"name": light}, a light being a scene's, {"blender": {...}},
// or Blender's keys as they come ({"type": "SPOT", "location": ..., "energy": ...}, as camera.json
// writes them; parseLight reads those). Throws naming `where` and the entry where a name disagrees
// with its key or an entry is not an object; an empty vector for anything else that is neither form
// (the caller says what it wants).
std::vector<LightEntry> lightEntries(const nlohmann::json& lights, const std::string& where, const std::string& path);

// smoothstep as RenderMan defines it (0 below e0, 1 above e1, Hermite between); e0 == e1 is a step.
float smoothstepRi(float e0, float e1, float x);

}  // namespace prism
