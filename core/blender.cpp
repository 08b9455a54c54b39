#include "core/blender.h"

#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <glm/trigonometric.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

namespace prism {

namespace {

constexpr double kPi = 3.14159265358979323846;
// How far a rotation may be from orthonormal, and `location` from the matrix's translation:
// Blender writes its matrices in float, so its own round-off is ~1e-7.
constexpr float kRigidTolerance = 1e-4f;

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// The rotation of Blender's XYZ Euler angles: X first, then Y, then Z, about the world axes.
glm::mat3 eulerXYZ(const glm::vec3& degrees) {
  const glm::vec3 r = glm::radians(degrees);
  const float cx = std::cos(r.x), sx = std::sin(r.x), cy = std::cos(r.y), sy = std::sin(r.y), cz = std::cos(r.z),
              sz = std::sin(r.z);
  // glm is column-major: m[column][row].
  const glm::mat3 x(1, 0, 0, 0, cx, sx, 0, -sx, cx), y(cy, 0, -sy, 0, 1, 0, sy, 0, cy), z(cz, sz, 0, -sz, cz, 0, 0, 0, 1);
  return z * y * x;
}

// The largest difference between two rotations' elements.
float maxDifference(const glm::mat3& a, const glm::mat3& b) {
  float d = 0;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) d = std::max(d, std::fabs(a[c][r] - b[c][r]));
  return d;
}

// A 4x4 matrix given as four rows of four numbers, as Blender's matrix_world prints.
glm::mat4 matrixRows(JsonReader& r, const std::string& key) {
  const auto& v = r.raw(key);
  const auto rowsOk = [&] {
    if (!v.is_array() || v.size() != 4) return false;
    for (const auto& row : v) {
      if (!row.is_array() || row.size() != 4) return false;
      for (const auto& x : row)
        if (!x.is_number() || !std::isfinite(x.get<double>()) || std::fabs(x.get<double>()) > kMaxCoordinate)
          return false;
    }
    return true;
  };
  if (!rowsOk()) r.fail(key, "expected a 4x4 matrix as 4 rows of 4 finite numbers, got " + describeJson(v));
  glm::mat4 m;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) m[col][row] = v[row][col].get<float>();
  return m;
}

// Checks that `rotation` is a rotation (orthonormal, no mirror) and names how it fails otherwise.
void requireRotation(JsonReader& r, const std::string& key, const glm::mat3& rotation) {
  const glm::mat3 gram = glm::transpose(rotation) * rotation;
  const float off = maxDifference(gram, glm::mat3(1.0f));
  if (off > kRigidTolerance)
    r.fail(key, "expected a rigid transform (a rotation and a translation), but its 3x3 part is not orthonormal "
                "(R^T R differs from the identity by " + num(off) + "): a scaled or sheared camera is not supported");
  if (glm::determinant(rotation) < 0)
    r.fail(key, "expected a rigid transform, but its 3x3 part mirrors (determinant " +
                    num(glm::determinant(rotation)) + ")");
}

// `location` and `rotation_euler_deg` where given: they must say what the matrix or the
// direction says, or one of them was pasted from another object.
void checkLocation(JsonReader& r, const glm::vec3& expected, const char* against) {
  if (!r.has("location")) return;
  const glm::vec3 location = r.point("location");
  const float d = glm::length(location - expected);
  if (d > kRigidTolerance * std::max(1.0f, glm::length(expected)))
    r.fail("location", "disagrees with " + std::string(against) + " by " + num(d) + " units");
}

// The camera's rotation and position: `camera_to_world` where given (location and Euler angles
// then only checked against it), else Blender's `location` and `rotation_euler_deg`, which is all
// an object's transform panel shows (an artist types those; scripts print matrix_world).
std::pair<glm::mat3, glm::vec3> cameraPlacement(JsonReader& r) {
  if (!r.has("camera_to_world")) {
    if (!r.has("location") || !r.has("rotation_euler_deg"))
      r.fail(r.has("location") ? "rotation_euler_deg" : "location",
             "expected the camera's placement: 'camera_to_world' (matrix_world as 4 rows), or 'location' and "
             "'rotation_euler_deg' (XYZ Euler, degrees) together");
    return {eulerXYZ(r.vec3("rotation_euler_deg")), r.point("location")};
  }
  const glm::mat4 m = matrixRows(r, "camera_to_world");
  if (m[0][3] != 0 || m[1][3] != 0 || m[2][3] != 0 || m[3][3] != 1)
    r.fail("camera_to_world", "expected a last row of [0, 0, 0, 1] (an affine transform)");
  const glm::mat3 rotation(m);
  requireRotation(r, "camera_to_world", rotation);
  const glm::vec3 position(m[3]);
  checkLocation(r, position, "camera_to_world's translation");
  if (r.has("rotation_euler_deg")) {
    const float d = maxDifference(eulerXYZ(r.vec3("rotation_euler_deg")), rotation);
    if (d > 1e-3f) r.fail("rotation_euler_deg", "disagrees with camera_to_world's rotation (by " + num(d) + " in an element)");
  }
  return {rotation, position};
}

}  // namespace

Camera parseBlenderCamera(JsonReader r, int width, int height) {
  const auto [rotation, position] = cameraPlacement(r);
  const float lens = float(r.positive("lens_mm"));
  const float sensorWidth = float(r.positive("sensor_width_mm", 36.0));
  const float sensorHeight = float(r.positive("sensor_height_mm", 24.0));
  const std::string fit = r.choice("sensor_fit", {"AUTO", "HORIZONTAL", "VERTICAL"}, "AUTO");
  r.finish();

  // Blender fits the sensor to one side of the frame: AUTO to the longer side with the sensor's
  // width, HORIZONTAL to the width, VERTICAL to the height with the sensor's height.
  const float aspect = float(width) / float(height);
  float tanHalfHeight = 0;
  if (fit == "VERTICAL")
    tanHalfHeight = 0.5f * sensorHeight / lens;
  else if (fit == "HORIZONTAL" || width >= height)
    tanHalfHeight = 0.5f * sensorWidth / lens / aspect;
  else
    tanHalfHeight = 0.5f * sensorWidth / lens;
  Camera c;
  c.position = position;
  c.target = position - rotation[2];  // Blender's camera looks down its local -Z
  c.up = rotation[1];
  c.fovY = float(glm::degrees(2.0 * std::atan(double(tanHalfHeight))));
  if (!(c.fovY > 0 && c.fovY < 179))
    r.fail("lens_mm", "gives a vertical field of view of " + num(c.fovY) + " degrees; expected one in (0, 179)");
  // The film height this focal length has at this field of view, so that focalLengthMm() is the
  // lens itself and an f-stop is taken on it.
  c.filmHeightMm = 2.0f * lens * tanHalfHeight;
  c.width = width;
  c.height = height;
  return c;
}

namespace {

// A Blender AREA light (Cycles 3.4, scene/light.cpp and kernel/light/area.h): its surface spans
// the light object's local x and y axes times size and size_y (SQUARE and DISK: size both ways),
// the ellipse inscribed for DISK and ELLIPSE, and it emits down local -z from its front only. Its
// radiance is P / (4 area) (eval_fac = 1/4 invarea on a strength of P watts), a Lambert surface,
// so head on it sends P / 4 W/sr, which against the lecture's Lambert (no 1/pi) is an intensity
// of P / (4 pi). The sides come from light_to_world where camera.json gives it (its columns carry
// the object's scale, as Cycles' axes do), else from rotation_euler_deg.
constexpr float kLambertBeam = 1.0f;  // a spot's cos^beam: a Lambert emitter's cos to its normal

void parseBlenderArea(JsonReader& r, Light& l, glm::vec3& direction, double energy) {
  const std::string shape = r.choice("shape", {"SQUARE", "RECTANGLE", "DISK", "ELLIPSE"}, "SQUARE");
  const bool sided = shape == "RECTANGLE" || shape == "ELLIPSE";
  const double size = r.positive("size");
  const double sizeY = sided ? r.positive("size_y") : size;
  if (!sided && r.has("size_y")) r.positive("size_y");  // Blender keeps it for every shape; unused here
  const double spread = r.number("spread_deg", 180.0, 0.0, 180.001, "a spread in [0, 180] degrees");
  if (spread < 180.0 - 1e-3)
    r.fail("spread_deg",
           "expected 180 (a spread below 180 degrees narrows Cycles' emission; prism models only the "
           "full Lambert spread), got " +
               num(spread));
  if (r.has("shadow_soft_size")) r.nonNegative("shadow_soft_size");  // Cycles ignores it on an area light
  glm::vec3 axisX, axisY;
  if (r.has("light_to_world")) {
    const nlohmann::json& m = r.raw("light_to_world");
    auto at = [&](int row, int col) -> float {
      if (!m.is_array() || m.size() != 4 || !m[row].is_array() || m[row].size() != 4 || !m[row][col].is_number())
        r.fail("light_to_world", "expected a 4x4 matrix of numbers (rows), got " + describeJson(m));
      return m[row][col].get<float>();
    };
    axisX = {at(0, 0), at(1, 0), at(2, 0)};
    axisY = {at(0, 1), at(1, 1), at(2, 1)};
    const glm::vec3 down = -glm::vec3(at(0, 2), at(1, 2), at(2, 2));
    const glm::vec3 origin(at(0, 3), at(1, 3), at(2, 3));
    if (!(glm::length(down) > 0) || !(glm::length(axisX) > 0) || !(glm::length(axisY) > 0))
      r.fail("light_to_world", "expected a matrix whose axes are not 0");
    if (glm::length(origin - l.from) > 1e-3f * (1.0f + glm::length(l.from)))
      r.fail("light_to_world", "places the light at " + num(origin.x) + ", " + num(origin.y) + ", " + num(origin.z) +
                                   ", not at its 'location'");
    if ((r.has("direction") || r.has("rotation_euler_deg")) && glm::length(glm::normalize(down) - direction) > 1e-3f)
      r.fail("light_to_world", "disagrees with the light's direction (it shines down its -Z axis)");
    direction = glm::normalize(down);
  } else if (r.has("rotation_euler_deg")) {
    const glm::mat3 rotation = eulerXYZ(r.vec3("rotation_euler_deg"));
    axisX = rotation[0];
    axisY = rotation[1];
  } else if (!sided) {
    // A square or a disc looks the same turned about its axis: any pair of sides will do.
    axisX = glm::normalize(std::fabs(direction.x) < 0.9f ? glm::cross(direction, glm::vec3(1, 0, 0))
                                                         : glm::cross(direction, glm::vec3(0, 1, 0)));
    axisY = glm::cross(direction, axisX);
  } else {
    r.fail("shape",
           "a " + shape + " light needs its rotation (rotation_euler_deg or light_to_world) to place its sides");
  }
  l.to = l.from + direction;
  l.type = LightType::Spot;
  l.falloff = Falloff::InverseSquare;
  l.setCone(float(0.5 * kPi), 0.0f);  // the front half-space, no soft edge
  l.beamDistribution = kLambertBeam;
  l.area = AreaShape{axisX * float(size), axisY * float(sizeY), shape == "DISK" || shape == "ELLIPSE"};
  l.intensity = float(energy / (4.0 * kPi));
}

}  // namespace

Light parseBlenderLight(JsonReader r, const std::string& name) {
  Light l;
  l.name = name;
  const std::string type = r.choice("type", {"POINT", "SPOT", "SUN", "AREA"});
  const glm::vec3 location = r.point("location");
  glm::vec3 direction{0, 0, -1};
  if (r.has("direction")) {
    direction = r.point("direction");
    if (!(glm::length(direction) > 0)) r.fail("direction", "expected a direction, not [0, 0, 0]");
    direction = glm::normalize(direction);
  }
  if (r.has("rotation_euler_deg")) {
    const glm::vec3 down = eulerXYZ(r.vec3("rotation_euler_deg")) * glm::vec3(0, 0, -1);
    if (!r.has("direction"))
      direction = down;
    else if (glm::length(down - direction) > 1e-3f)
      r.fail("rotation_euler_deg", "disagrees with 'direction' (the light shines down its -Z axis)");
  }
  l.colour = r.colour("color", glm::vec3(1.0f));
  const double energy = r.nonNegative("energy");
  l.from = location;
  l.to = location + direction;
  if (type == "AREA") {
    parseBlenderArea(r, l, direction, energy);
  } else if (type == "SUN") {
    l.type = LightType::Distant;
    l.intensity = float(energy / kPi);
    // Blender's `angle` is the sun's angular diameter: its soft shadows come from a cone of half
    // that (Cycles' distant light); shading keeps the centre's direction, as for prism's own.
    const double angle = r.number("angle_deg", 0.0, 0.0, 180.0, "an angular diameter in [0, 180] degrees");
    l.angularRadius = float(0.5 * angle * kPi / 180.0);
    if (l.angularRadius > 0) l.shadowSamples = 16;
  } else {
    l.type = type == "SPOT" ? LightType::Spot : LightType::Point;
    l.intensity = float(energy / (4.0 * kPi * kPi));
    l.falloff = Falloff::InverseSquare;
    l.radius = float(r.nonNegative("shadow_soft_size", 0.0));
    if (r.has("angle_deg")) r.raw("angle_deg");  // a sun's key on a light that is not one: read, unused
    // Cycles 3.4 shades a point or spot light with a radius as a disc facing the shaded point.
    l.shape = LightShape::Disc;
    if (l.radius > 0) l.shadowSamples = 16;
  }
  if (l.type == LightType::Spot && !l.area) {
    const double size = r.number("spot_size_deg", 45.0, 0.0, 180.0, "a cone angle in (0, 180] degrees");
    if (!(size > 0)) r.fail("spot_size_deg", "expected a cone angle in (0, 180] degrees");
    const double blend = r.number("spot_blend", 0.15, 0.0, 1.0, "a blend in [0, 1]");
    // Cycles (kernel/light/common.h, spot_light_attenuation): cos(angle to the axis) times a
    // smoothstep over the cosines from cos(size / 2) to cos(size / 2) + (1 - cos(size / 2)) blend.
    // That is the lecture's spot with beamdistribution 1 and its soft edge set by those cosines.
    const double half = 0.5 * size * kPi / 180.0;
    const double cosOutside = std::cos(half), cosInside = cosOutside + (1.0 - cosOutside) * blend;
    l.setCone(float(half), float(half - std::acos(std::min(1.0, cosInside))));
    l.beamDistribution = 1.0f;
  } else {
    // Pasted unchanged from Blender, a point or a sun carries its spot keys too: read, unused.
    if (r.has("spot_size_deg")) r.raw("spot_size_deg");
    if (r.has("spot_blend")) r.raw("spot_blend");
  }
  r.finish();
  return l;
}

}  // namespace prism
