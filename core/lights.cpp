#include "core/lights.h"

#include "core/blender.h"
#include "core/concentric.h"

#include "core/error.h"
#include "core/image_io.h"

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <limits>

namespace prism {

float smoothstepRi(float e0, float e1, float x) {
  if (x <= e0) return 0.0f;
  if (x >= e1) return 1.0f;
  const float t = (x - e0) / (e1 - e0);
  return t * t * (3.0f - 2.0f * t);
}

namespace {
// From the reciprocal of the distance, which illuminate() needs anyway: one division per light
// sample instead of five (sqrt and division share one unit, the bottleneck of a relight).
float falloffFactor(Falloff f, float inverseDistance) {
  switch (f) {
    case Falloff::None: return 1.0f;
    case Falloff::Linear: return inverseDistance;
    case Falloff::InverseSquare: return inverseDistance * inverseDistance;
  }
  return 0.0f;
}
}  // namespace

float AreaShape::area() const {
  const float a = glm::length(u) * glm::length(v);
  return round ? a * 0.25f * 3.14159265f : a;
}

std::vector<Light> areaSamples(const Light& light, int side) {
  std::vector<Light> out;
  const AreaShape& a = *light.area;
  const int count = side * side;
  for (int j = 0; j < side; ++j)
    for (int i = 0; i < side; ++i) {
      // The stratum's centre in [-1, 1]^2, onto the unit disc by the concentric map where round.
      float x = (2.0f * float(i) + 1.0f) / float(side) - 1.0f, y = (2.0f * float(j) + 1.0f) / float(side) - 1.0f;
      if (a.round) {
        float r, phi;
        concentricPolar(x, y, r, phi);
        x = r * std::cos(phi);
        y = r * std::sin(phi);
      }
      Light s = light;
      s.area.reset();
      s.from = light.from + 0.5f * x * a.u + 0.5f * y * a.v;
      s.to = s.from + (light.to - light.from);
      s.intensity = light.intensity / float(count);
      out.push_back(s);
    }
  return out;
}

void Light::setCone(float angleRadians, float deltaRadians) {
  coneAngle = angleRadians;
  coneDeltaAngle = std::min(deltaRadians, angleRadians);
  cosOutside = std::cos(coneAngle);
  cosInside = std::cos(coneAngle - coneDeltaAngle);
}

namespace {
// What a disc of radius r facing P gives against a sphere of the same radius and radiance (or a
// point of the same intensity): E_disc = π·L·r²/(d² + r²), E_sphere = π·L·r²/d².
inline float shapeFactor(LightShape shape, float radius, float distance) {
  if (shape == LightShape::Sphere) return 1.0f;
  const float d2 = distance * distance;
  return d2 / (d2 + radius * radius);
}

// An orthonormal pair perpendicular to unit w (Duff et al.'s branchless basis).
void perpendicularBasis(const glm::vec3& w, glm::vec3& a, glm::vec3& b) {
  const float sign = std::copysign(1.0f, w.z);
  const float k = -1.0f / (sign + w.z);
  const float m = w.x * w.y * k;
  a = glm::vec3(1.0f + sign * w.x * w.x * k, sign * m, -sign * w.x);
  b = glm::vec3(m, sign + w.y * w.y * k, -w.y);
}

// A spot's cone and beam for the ray leaving the light along `dir` (unit): RenderMan's spotlight,
// cosangle between the axis and the ray.
inline float spotFactor(const Light& light, const glm::vec3& axis, const glm::vec3& dir) {
  const float cosAngle = glm::dot(dir, axis);
  if (cosAngle < light.cosOutside) return 0.0f;
  // Blender's spot is the cosine (beam 1): no pow() for it, which cost a fifth of a spot's preview.
  const float c = std::max(cosAngle, 0.0f);
  const float beam = light.beamDistribution == 1.0f ? c : std::pow(c, light.beamDistribution);
  return beam * smoothstepRi(light.cosOutside, light.cosInside, cosAngle);
}

// The 8 x 8 concentric points of the unit disc that spotFactorOverDisc averages the cone over.
struct DiscPoints {
  static constexpr int kSide = 8;
  std::array<glm::vec2, kSide * kSide> at;
  DiscPoints() {
    for (int a = 0; a < kSide; ++a)
      for (int b = 0; b < kSide; ++b) {
        float r, phi;
        concentricPolar(2.0f * (float(a) + 0.5f) / float(kSide) - 1.0f, 2.0f * (float(b) + 0.5f) / float(kSide) - 1.0f,
                        r, phi);
        at[size_t(a * kSide + b)] = {r * std::cos(phi), r * std::sin(phi)};
      }
  }
};
// Made on first use, so that a light lit during another file's static initialisation sees it made.
const DiscPoints& discPoints() {
  static const DiscPoints points;
  return points;
}

// A spot of radius r is a disc facing P, and each point Q of it sends along its own ray Q -> P
// (Cycles 3.4's spot_light_sample evaluates the cone per sample, for the direction from the
// sampled point): the cone's edge is blurred by the disc's angular radius from P, about r / d.
// Where the edge is within that of the centre's ray, the cone is averaged over the disc, 8 x 8
// points of it (concentric strata: across an edge as sharp as Blender's blend makes it, within
// 1.1 % of the disc's integral where 4 x 4 were 5 % off), or where the edge is wide against the
// blur, over four points exact to second order. Elsewhere the whole disc is inside or
// outside the edge: outside, nothing; inside, the centre's beam less the disc's second-order
// spread, 1 - beam r^2 / (4 d^2) (the disc's rays average to the centre's direction shortened by
// half their mean squared angle; exact to that order for Blender's beam, the cosine, and on the
// axis for any beam).
inline float spotFactorOverDisc(const Light& light, const glm::vec3& axis, const glm::vec3& P, const glm::vec3& towardP,
                                float distance) {
  if (!(light.radius > 0.0f) || !(distance > light.radius)) return spotFactor(light, axis, towardP);
  const float blur = std::asin(light.radius / distance);
  const float angle = std::acos(std::clamp(glm::dot(towardP, axis), -1.0f, 1.0f));
  // The cone's edge and where its blend begins, as setCone() was given them.
  const float outside = light.coneAngle, inside = light.coneAngle - light.coneDeltaAngle;
  if (angle - blur >= outside) return 0.0f;
  if (angle + blur <= inside) {
    const float r2 = light.radius * light.radius, d2 = distance * distance;
    return spotFactor(light, axis, towardP) * std::max(0.0f, 1.0f - light.beamDistribution * r2 / (4.0f * d2));
  }
  glm::vec3 u, v;
  perpendicularBasis(towardP, u, v);
  // The cone for the ray from the disc's point (x, y), in radii.
  auto fromDisc = [&](float x, float y) {
    return spotFactor(light, axis, glm::normalize(P - (light.from + light.radius * (x * u + y * v))));
  };
  // An edge at least twice as wide as the disc's blur (a large blend) is smooth over the disc: four
  // points at r / sqrt(2), 90 degrees apart, give its average exactly to second order (the unit
  // disc's mean x^2 is 1/4). A sharper edge is averaged point by point.
  if (outside - inside >= 2.0f * blur) {
    constexpr float kSecondOrder = 0.70710678f;
    return 0.25f * (fromDisc(kSecondOrder, 0.0f) + fromDisc(0.0f, kSecondOrder) + fromDisc(-kSecondOrder, 0.0f) +
                    fromDisc(0.0f, -kSecondOrder));
  }
  float sum = 0.0f;
  const DiscPoints& disc = discPoints();
  for (const glm::vec2& q : disc.at) sum += fromDisc(q.x, q.y);
  return sum / float(disc.at.size());
}

// Direction, distance and falloff from a point or spot light at `from` to P, without a branch, so
// that a loop over points can run several at a time. False for a point at the light itself, which
// has no direction (the inverse-square law diverges there); L, distance and atten are then
// undefined.
inline bool towardPoint(const glm::vec3& from, Falloff falloff, const glm::vec3& P, glm::vec3& L, float& distance,
                        float& atten) {
  const glm::vec3 toLight = from - P;
  const float d2 = glm::dot(toLight, toLight);
  distance = std::sqrt(d2);
  const float inverseDistance = 1.0f / distance;
  L = toLight * inverseDistance;
  atten = falloffFactor(falloff, inverseDistance);
  return d2 > 1e-12f;
}

// One light type's illuminate(), inlined into both the single and the batched entry points so
// that the two give the same bits.
template <LightType Type>
inline bool illuminateAs(const Light& light, const glm::vec3& P, shading::LightSample& sample, float& distance) {
  if constexpr (Type == LightType::Ambient) {
    return false;
  } else if constexpr (Type == LightType::Distant) {
    const glm::vec3 d = light.to - light.from;
    const float len = glm::length(d);
    if (!(len > 0.0f)) return false;
    sample.L = -d / len;
    sample.Cl = light.intensity * light.colour;
    distance = std::numeric_limits<float>::infinity();
    return true;
  } else {
    float atten;
    if (!towardPoint(light.from, light.falloff, P, sample.L, distance, atten)) return false;
    if constexpr (Type == LightType::Spot) {
      const glm::vec3 axis = light.to - light.from;
      const float axisLen = glm::length(axis);
      if (!(axisLen > 0.0f)) return false;
      atten *= spotFactorOverDisc(light, axis / axisLen, P, -sample.L, distance);
      if (!(atten > 0.0f)) return false;
    }
    atten *= shapeFactor(light.shape, light.radius, distance);
    sample.Cl = light.intensity * atten * light.colour;
    return true;
  }
}

template <LightType Type>
void illuminateAll(const Light& light, const glm::vec3* P, size_t n, shading::LightSample* sample, float* distance,
                   uint8_t* lit) {
  for (size_t i = 0; i < n; ++i) lit[i] = illuminateAs<Type>(light, P[i], sample[i], distance[i]);
}

// A point light's batch: towardPoint for each point, with the falloff fixed for the loop, so that
// the compiler runs it several points at a time. Built twice, for AVX2 (8 wide) and the x86-64
// baseline, picked at load time: the divisions and square roots are exact in both, and neither
// uses FMA, so both give the single call's bits (tested). Measured: the 16-light relight 11%
// faster with the AVX2 clone.
//
// The clones are on one plain function per falloff, with the loop forced inline into each: clang
// rejects target_clones on a template, and inlining puts the same loop in each clone that GCC
// cloned from the template before.
template <Falloff F>
[[gnu::always_inline]] inline void illuminatePointsBody(const Light& light, const glm::vec3* P, size_t n,
                                                        shading::LightSample* sample, float* distance, uint8_t* lit) {
  const glm::vec3 from = light.from, colour = light.colour;
  const float intensity = light.intensity;
  for (size_t i = 0; i < n; ++i) {
    float atten;
    lit[i] = towardPoint(from, F, P[i], sample[i].L, distance[i], atten);
    atten *= shapeFactor(light.shape, light.radius, distance[i]);
    sample[i].Cl = intensity * atten * colour;
  }
}

#define PRISM_POINT_BATCH(name, falloff)                                                                     \
  __attribute__((target_clones("avx2", "default"))) void name(const Light& light, const glm::vec3* P, size_t n, \
                                                              shading::LightSample* sample, float* distance,  \
                                                              uint8_t* lit) {                                 \
    illuminatePointsBody<falloff>(light, P, n, sample, distance, lit);                                        \
  }
PRISM_POINT_BATCH(illuminatePointsNone, Falloff::None)
PRISM_POINT_BATCH(illuminatePointsLinear, Falloff::Linear)
PRISM_POINT_BATCH(illuminatePointsInverseSquare, Falloff::InverseSquare)
#undef PRISM_POINT_BATCH

template <>
void illuminateAll<LightType::Point>(const Light& light, const glm::vec3* P, size_t n, shading::LightSample* sample,
                                     float* distance, uint8_t* lit) {
  switch (light.falloff) {
    case Falloff::None: return illuminatePointsNone(light, P, n, sample, distance, lit);
    case Falloff::Linear: return illuminatePointsLinear(light, P, n, sample, distance, lit);
    case Falloff::InverseSquare: return illuminatePointsInverseSquare(light, P, n, sample, distance, lit);
  }
}
}  // namespace

bool Light::illuminate(const glm::vec3& P, shading::LightSample& sample, float& distance) const {
  switch (type) {
    case LightType::Ambient: return illuminateAs<LightType::Ambient>(*this, P, sample, distance);
    case LightType::Distant: return illuminateAs<LightType::Distant>(*this, P, sample, distance);
    case LightType::Point: return illuminateAs<LightType::Point>(*this, P, sample, distance);
    case LightType::Spot: return illuminateAs<LightType::Spot>(*this, P, sample, distance);
  }
  return false;
}

void Light::illuminate(const glm::vec3* P, size_t n, shading::LightSample* sample, float* distance,
                       uint8_t* lit) const {
  switch (type) {
    case LightType::Ambient: return illuminateAll<LightType::Ambient>(*this, P, n, sample, distance, lit);
    case LightType::Distant: return illuminateAll<LightType::Distant>(*this, P, n, sample, distance, lit);
    case LightType::Point: return illuminateAll<LightType::Point>(*this, P, n, sample, distance, lit);
    case LightType::Spot: return illuminateAll<LightType::Spot>(*this, P, n, sample, distance, lit);
  }
}

void Light::shadowRay(const glm::vec3& P, const shading::LightSample& sample, float distance, float u1, float u2,
                      glm::vec3& direction, float& length) const {
  direction = sample.L;
  length = distance;
  if (!isArea()) return;
  glm::vec3 a, b;
  perpendicularBasis(sample.L, a, b);
  const float phi = 6.2831853f * u2;
  if (type == LightType::Distant) {
    // Uniform over the cone's solid angle.
    const float cosMax = std::cos(angularRadius);
    const float cosT = 1.0f - u1 * (1.0f - cosMax);
    const float sinT = std::sqrt(std::max(0.0f, 1.0f - cosT * cosT));
    direction = glm::normalize(cosT * sample.L + sinT * (std::cos(phi) * a + std::sin(phi) * b));
    return;
  }
  // Uniform over the disc through the light's centre, facing P.
  const float r = radius * std::sqrt(u1);
  const glm::vec3 target = P + distance * sample.L + r * (std::cos(phi) * a + std::sin(phi) * b);
  const glm::vec3 d = target - P;
  length = glm::length(d);
  direction = length > 0.0f ? d / length : sample.L;
}

std::vector<LightEntry> lightEntries(const nlohmann::json& lights, const std::string& where, const std::string& path) {
  std::vector<LightEntry> out;
  const auto add = [&](const std::string& at, const nlohmann::json& entry, const std::string* key) {
    if (!entry.is_object()) throw Error(where + ": " + at + ": expected a light (an object), got " + describeJson(entry));
    nlohmann::json light = entry;
    if (key) {
      if (!light.contains("name")) light["name"] = *key;
      else if (light["name"] != *key)
        throw Error(where + ": " + at + ".name: is " + describeJson(light["name"]) + " under the key \"" + clipInput(*key) +
                    "\"; give one name (the key)");
    }
    out.push_back({at, std::move(light)});
  };
  if (lights.is_array()) {
    for (size_t i = 0; i < lights.size(); ++i) add(path + "[" + std::to_string(i) + "]", lights[i], nullptr);
  } else if (lights.is_object()) {
    for (auto it = lights.begin(); it != lights.end(); ++it) add(path + "." + it.key(), it.value(), &it.key());
  }
  return out;
}

const char* lightTypeName(LightType type) {
  switch (type) {
    case LightType::Ambient: return "ambient";
    case LightType::Point: return "point";
    case LightType::Distant: return "distant";
    case LightType::Spot: return "spot";
  }
  return "?";
}

namespace {

std::string lightName(JsonReader& r, int index) {
  const std::string name = r.string("name", "light" + std::to_string(index));
  for (char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_'))
      r.fail("name", "expected letters, digits and '_' only (it names passes), got \"" + clipInput(name) + "\"");
  // The light's longest channel is specular_<name>.R, and OpenEXR cuts channel names at 255 bytes:
  // the R, G and B of a longer name would all land in one channel.
  constexpr size_t kMaxName = kMaxExrChannelName - std::char_traits<char>::length("specular_.R");
  if (name.size() > kMaxName)
    r.fail("name", "expected a name of at most " + std::to_string(kMaxName) + " characters (specular_<name>.R must fit " +
                       "OpenEXR's " + std::to_string(kMaxExrChannelName) + "-byte channel names), got " +
                       std::to_string(name.size()) + ": \"" + clipInput(name) + "\"");
  return name;
}

}  // namespace

Light parseLight(JsonReader& r, int index) {
  // Blender's own keys, as Blender's Python prints a light (camera.json): its type is upper case
  // (POINT, SPOT, SUN, AREA), a scene's lower case. Read where they are, so messages name the keys
  // as they were written.
  if (r.has("type") && r.raw("type").is_string()) {
    const std::string t = r.raw("type").get<std::string>();
    if (t == "POINT" || t == "SPOT" || t == "SUN" || t == "AREA") {
      const std::string name = lightName(r, index);
      return parseBlenderLight(r, name);
    }
  }
  if (r.has("blender")) {
    // {"name": ..., "blender": {...}}: a light pasted from Blender, converted (core/blender.h).
    const std::string name = lightName(r, index);
    Light l = parseBlenderLight(r.object("blender"), name);
    r.finish();
    return l;
  }
  Light l;
  const std::string type = r.choice("type", {"ambient", "point", "distant", "spot"});
  l.type = type == "ambient" ? LightType::Ambient
           : type == "point" ? LightType::Point
           : type == "distant" ? LightType::Distant
                               : LightType::Spot;
  l.name = lightName(r, index);
  l.intensity = float(r.nonNegative("intensity", 1.0));
  l.colour = r.colour("color", glm::vec3(1.0f));
  if (l.type == LightType::Ambient) {
    r.finish();
    return l;
  }
  if (l.type == LightType::Distant) {
    l.from = r.point("from", glm::vec3(0.0f));
    l.to = r.point("to", glm::vec3(0.0f, 0.0f, 1.0f));
    if (glm::length(l.to - l.from) <= 0.0f) r.fail("to", "expected a point different from 'from'");
  } else {
    l.from = r.point("from");
    const std::string f = r.choice("falloff", {"none", "linear", "inverse_square"}, "inverse_square");
    l.falloff = f == "none" ? Falloff::None : f == "linear" ? Falloff::Linear : Falloff::InverseSquare;
  }
  if (l.type == LightType::Spot) {
    l.to = r.point("to");
    if (glm::length(l.to - l.from) <= 0.0f) r.fail("to", "expected a point different from 'from'");
    const float cone = glm::radians(float(r.number("coneangle", 30.0, 0.0, 90.0, "an angle in (0, 90] degrees")));
    if (!(cone > 0)) r.fail("coneangle", "expected an angle in (0, 90] degrees");
    const float delta = float(r.number("conedeltaangle", 5.0, 0.0, 90.0, "an angle in [0, 90] degrees"));
    l.setCone(cone, glm::radians(delta));
    l.beamDistribution = float(r.nonNegative("beamdistribution", 2.0));
  }
  l.castShadows = r.boolean("shadows", true);
  if (l.type == LightType::Distant) {
    l.angularRadius = glm::radians(float(r.number("angle", 0.0, 0.0, 90.0, "an angular radius in [0, 90] degrees")));
  } else {
    l.radius = float(r.nonNegative("radius", 0.0));
    l.shape = r.choice("shape", {"sphere", "disc"}, "sphere") == "disc" ? LightShape::Disc : LightShape::Sphere;
  }
  l.shadowSamples = r.integer("samples", l.isArea() ? 16 : 1, 1, 4096);
  r.finish();
  return l;
}

}  // namespace prism
