#include "core/animation.h"

#include "core/error.h"
#include "core/json_reader.h"

#include <cmath>
#include <vector>

namespace prism {

namespace {

using nlohmann::json;

// The sections of a scene whose fields may be animated.
constexpr const char* kAnimatedSections[] = {"camera", "lights", "objects", "materials"};

// An object with an array of keys is meant as a curve: with another field beside keys and interp
// it is refused by that field's name, rather than left for the field's own reader, which said
// "expected a number" of a curve with a typo in it. (A material named "keys" holds an object.)
bool isCurve(const json& v) { return v.is_object() && v.contains("keys") && v["keys"].is_array(); }

// Fields that hold still over a shot, and why.
const char* whyNotAnimated(const std::string& path) {
  if (path == "$.camera.resolution")
    return "the resolution is the frame's size, which every frame of a sequence shares (their files, tiles and "
           "composites are put together pixel for pixel); expected [width, height], two positive integers";
  return nullptr;
}

struct Curve {
  std::vector<double> frames;
  std::vector<std::vector<double>> values;  // one per key, each of `size` numbers
  bool scalar = true;
  bool integers = true;  // every key's value is written as integers
  std::string interp = "linear";
};

Curve readCurve(const json& v, const std::string& file, const std::string& path) {
  const auto fail = [&](const std::string& at, const std::string& message) {
    throw Error(file + ": " + path + at + ": " + message);
  };
  Curve c;
  for (auto it = v.begin(); it != v.end(); ++it)
    if (it.key() != "keys" && it.key() != "interp")
      fail("." + clipInput(it.key()), "unknown field of a curve (a curve has \"keys\" and optionally \"interp\")");
  if (v.contains("interp")) {
    const json& i = v["interp"];
    if (!i.is_string() || (i != "linear" && i != "step" && i != "smooth"))
      fail(".interp", "expected \"linear\", \"step\" or \"smooth\", got " + describeJson(i));
    c.interp = i.get<std::string>();
  }
  const json& keys = v["keys"];
  if (!keys.is_array() || keys.empty()) fail(".keys", "expected an array of one or more [frame, value] keys, got " + describeJson(keys));
  for (size_t k = 0; k < keys.size(); ++k) {
    const std::string at = ".keys[" + std::to_string(k) + "]";
    const json& key = keys[k];
    if (!key.is_array() || key.size() != 2 || !key[0].is_number())
      fail(at, "expected a key [frame, value], got " + describeJson(key));
    const double frame = key[0].get<double>();
    if (!std::isfinite(frame) || std::fabs(frame) > 1e7) fail(at, "expected a frame within +-1e7, got " + describeJson(key[0]));
    if (k > 0 && !(frame > c.frames.back()))
      fail(at, "expected keys in increasing frame order, got frame " + describeJson(key[0]) + " after " +
                   describeJson(keys[k - 1][0]));
    const json& value = key[1];
    std::vector<double> numbers;
    const bool scalar = value.is_number();
    if (scalar) {
      c.integers = c.integers && value.is_number_integer();
      numbers.push_back(value.get<double>());
    } else if (value.is_array() && !value.empty()) {
      for (const auto& x : value) {
        if (!x.is_number()) fail(at, "expected a number or an array of numbers as the value, got " + describeJson(value));
        c.integers = c.integers && x.is_number_integer();
        numbers.push_back(x.get<double>());
      }
    } else {
      fail(at, "expected a number or an array of numbers as the value, got " + describeJson(value));
    }
    if (k > 0 && (scalar != c.scalar || numbers.size() != c.values.back().size()))
      fail(at, "expected a value of the same shape as the first key's (" + describeJson(keys[0][1]) + "), got " +
                   describeJson(value));
    c.scalar = scalar;
    c.frames.push_back(frame);
    c.values.push_back(std::move(numbers));
  }
  return c;
}

// The slope at key k for "smooth": the neighbours' secant, flat at the ends.
double tangent(const Curve& c, size_t k, size_t component) {
  if (k == 0 || k + 1 == c.frames.size()) return 0.0;
  return (c.values[k + 1][component] - c.values[k - 1][component]) / (c.frames[k + 1] - c.frames[k - 1]);
}

json evaluate(const Curve& c, double frame) {
  const size_t n = c.frames.size(), size = c.values[0].size();
  std::vector<double> out(size);
  if (frame <= c.frames.front()) {
    out = c.values.front();
  } else if (frame >= c.frames.back()) {
    out = c.values.back();
  } else {
    size_t k = 0;
    while (k + 2 < n && frame >= c.frames[k + 1]) ++k;  // frames[k] <= frame < frames[k + 1]
    const double f0 = c.frames[k], f1 = c.frames[k + 1], span = f1 - f0, t = (frame - f0) / span;
    for (size_t i = 0; i < size; ++i) {
      const double v0 = c.values[k][i], v1 = c.values[k + 1][i];
      if (c.interp == "step") {
        out[i] = v0;
      } else if (c.interp == "linear") {
        out[i] = v0 + (v1 - v0) * t;
      } else {  // cubic Hermite
        const double t2 = t * t, t3 = t2 * t;
        out[i] = (2 * t3 - 3 * t2 + 1) * v0 + (t3 - 2 * t2 + t) * span * tangent(c, k, i) + (-2 * t3 + 3 * t2) * v1 +
                 (t3 - t2) * span * tangent(c, k + 1, i);
      }
    }
  }
  // Integer keys give integers where the value is whole (a light's samples held by a step curve),
  // so an integer field reads its curve as it reads a number written there.
  const auto value = [&](double x) {
    if (c.integers && x == std::floor(x) && std::fabs(x) < 9e15) return json(int64_t(x));
    return json(x);
  };
  if (c.scalar) return value(out[0]);
  json array = json::array();
  for (double x : out) array.push_back(value(x));
  return array;
}

// Replaces the curves under `v` in place. Depth is bounded: the scene was parsed with kMaxJsonDepth.
void replaceCurves(json& v, double frame, const std::string& file, const std::string& path) {
  if (isCurve(v)) {
    if (const char* why = whyNotAnimated(path)) throw Error(file + ": " + path + ": a curve cannot animate this field: " + why);
    v = evaluate(readCurve(v, file, path), frame);
    return;
  }
  if (v.is_object()) {
    for (auto it = v.begin(); it != v.end(); ++it) replaceCurves(it.value(), frame, file, path + "." + clipInput(it.key()));
  } else if (v.is_array()) {
    for (size_t i = 0; i < v.size(); ++i) replaceCurves(v[i], frame, file, path + "[" + std::to_string(i) + "]");
  }
}

bool anyCurve(const json& v) {
  if (isCurve(v)) return true;
  if (v.is_object() || v.is_array())
    for (const auto& x : v)
      if (anyCurve(x)) return true;
  return false;
}

}  // namespace

bool hasCurves(const json& scene) {
  if (!scene.is_object()) return false;
  for (const char* section : kAnimatedSections)
    if (scene.contains(section) && anyCurve(scene[section])) return true;
  return false;
}

json evaluateCurves(const json& scene, double frame, const std::string& file) {
  json out = scene;
  if (!out.is_object()) return out;
  for (const char* section : kAnimatedSections)
    if (out.contains(section)) replaceCurves(out[section], frame, file, std::string("$.") + section);
  return out;
}

}  // namespace prism
