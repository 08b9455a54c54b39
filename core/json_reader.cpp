#include "core/json_reader.h"

#include "core/error.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace prism {

std::string describeJson(const nlohmann::json& value) {
  std::string text = value.dump();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

JsonReader::JsonReader(const nlohmann::json& object, std::string where, std::string path)
    : json_(&object), where_(std::move(where)), path_(std::move(path)) {
  if (!object.is_object())
    throw Error(where_ + ": " + path_ + ": expected an object, got " + describeJson(object));
}

void JsonReader::fail(const std::string& key, const std::string& message) const {
  throw Error(where_ + ": " + (key.empty() ? path_ : pathOf(key)) + ": " + message);
}

bool JsonReader::has(const std::string& key) const { return json_->contains(key); }

const nlohmann::json& JsonReader::raw(const std::string& key) const {
  read_.insert(key);
  return json_->at(key);
}

const nlohmann::json& JsonReader::require(const std::string& key) {
  if (!has(key)) fail(key, "missing required field");
  return raw(key);
}

double JsonReader::number(const std::string& key, std::optional<double> fallback) {
  if (!has(key) && fallback) {
    read_.insert(key);
    return *fallback;
  }
  const auto& v = require(key);
  if (!v.is_number()) fail(key, "expected a number, got " + describeJson(v));
  double d = v.get<double>();
  if (!std::isfinite(d)) fail(key, "expected a finite number");
  return d;
}

double JsonReader::number(const std::string& key, std::optional<double> fallback, double min,
                          double max, const char* expected) {
  double d = number(key, fallback);
  if (d < min || d > max) {
    std::ostringstream s;
    s << "expected " << expected << ", got " << d;
    fail(key, s.str());
  }
  return d;
}

double JsonReader::positive(const std::string& key, std::optional<double> fallback) {
  double d = number(key, fallback);
  if (!(d > 0)) {
    std::ostringstream s;
    s << "expected a positive number, got " << d;
    fail(key, s.str());
  }
  return d;
}

double JsonReader::nonNegative(const std::string& key, std::optional<double> fallback) {
  return number(key, fallback, 0.0, HUGE_VAL, "a number >= 0");
}

int JsonReader::integer(const std::string& key, std::optional<int> fallback, int min, int max) {
  if (!has(key) && fallback) {
    read_.insert(key);
    return *fallback;
  }
  const auto& v = require(key);
  if (!v.is_number_integer())
    fail(key, "expected an integer, got " + describeJson(v));
  long long i = v.get<long long>();
  if (i < min || i > max) {
    std::ostringstream s;
    s << "expected an integer in [" << min << ", " << max << "], got " << i;
    fail(key, s.str());
  }
  return static_cast<int>(i);
}

bool JsonReader::boolean(const std::string& key, std::optional<bool> fallback) {
  if (!has(key) && fallback) {
    read_.insert(key);
    return *fallback;
  }
  const auto& v = require(key);
  if (!v.is_boolean()) fail(key, "expected true or false, got " + describeJson(v));
  return v.get<bool>();
}

std::string JsonReader::string(const std::string& key, std::optional<std::string> fallback) {
  if (!has(key) && fallback) {
    read_.insert(key);
    return *fallback;
  }
  const auto& v = require(key);
  if (!v.is_string()) fail(key, "expected a string, got " + describeJson(v));
  return v.get<std::string>();
}

std::string JsonReader::choice(const std::string& key, const std::vector<std::string>& allowed,
                               std::optional<std::string> fallback) {
  std::string s = string(key, fallback);
  for (const auto& a : allowed)
    if (a == s) return s;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  fail(key, "expected one of " + list + ", got \"" + s + "\"");
}

glm::vec3 JsonReader::vec3(const std::string& key, std::optional<glm::vec3> fallback) {
  if (!has(key) && fallback) {
    read_.insert(key);
    return *fallback;
  }
  const auto& v = require(key);
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() ||
      !v[2].is_number())
    fail(key, "expected an array of 3 numbers, got " + describeJson(v));
  glm::vec3 r(v[0].get<float>(), v[1].get<float>(), v[2].get<float>());
  if (!std::isfinite(r.x) || !std::isfinite(r.y) || !std::isfinite(r.z))
    fail(key, "expected finite numbers");
  return r;
}

glm::vec3 JsonReader::colour(const std::string& key, std::optional<glm::vec3> fallback) {
  if (has(key) && raw(key).is_number()) {
    float g = static_cast<float>(number(key));
    return glm::vec3(g);
  }
  if (has(key) && !raw(key).is_array())
    fail(key, "expected a colour: [r, g, b] or one number, got " + describeJson(raw(key)));
  return vec3(key, fallback);
}

JsonReader JsonReader::object(const std::string& key) {
  const auto& v = require(key);
  if (!v.is_object()) fail(key, "expected an object, got " + describeJson(v));
  return JsonReader(v, where_, pathOf(key));
}

std::vector<JsonReader> JsonReader::objects(const std::string& key) {
  std::vector<JsonReader> out;
  if (!has(key)) {
    read_.insert(key);
    return out;
  }
  const auto& v = raw(key);
  if (!v.is_array()) fail(key, "expected an array, got " + describeJson(v));
  for (size_t i = 0; i < v.size(); ++i) {
    std::string p = pathOf(key) + "[" + std::to_string(i) + "]";
    if (!v[i].is_object())
      throw Error(where_ + ": " + p + ": expected an object, got " + describeJson(v[i]));
    out.emplace_back(v[i], where_, p);
  }
  return out;
}

std::vector<std::pair<std::string, JsonReader>> JsonReader::members(const std::string& key) {
  std::vector<std::pair<std::string, JsonReader>> out;
  const auto& v = require(key);
  if (!v.is_object()) fail(key, "expected an object, got " + describeJson(v));
  for (auto it = v.begin(); it != v.end(); ++it) {
    std::string p = pathOf(key) + "." + it.key();
    if (!it.value().is_object())
      throw Error(where_ + ": " + p + ": expected an object, got " + describeJson(it.value()));
    out.emplace_back(it.key(), JsonReader(it.value(), where_, p));
  }
  return out;
}

void JsonReader::finish() const {
  for (auto it = json_->begin(); it != json_->end(); ++it)
    if (!read_.count(it.key())) fail(it.key(), "unknown field");
}

nlohmann::json readJsonFile(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw Error(file + ": cannot open file");
  try {
    return nlohmann::json::parse(in, nullptr, true, /*ignore_comments=*/true);
  } catch (const nlohmann::json::parse_error& e) {
    throw Error(file + ": not valid JSON: " + e.what());
  }
}

}  // namespace prism
