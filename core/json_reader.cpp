#include "core/json_reader.h"

#include "core/error.h"
#include "core/files.h"

#include <cfloat>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <sstream>

namespace prism {

namespace {

constexpr std::size_t kMaxDescribed = 60;

std::string clipTo(const std::string& text, std::size_t max) {
  if (text.size() <= max) return text;
  std::size_t cut = max - 3;
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;  // not inside a character
  return text.substr(0, cut) + "...";
}

// JSON text of a string, cut to kMaxEchoedInput; replace, not throw, where the cut split a character.
std::string jsonQuoted(const std::string& s) {
  return nlohmann::json(clipTo(s, kMaxEchoedInput)).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

bool fitsFloat(double d) { return std::fabs(d) <= double(FLT_MAX); }

constexpr const char* kFloatRange = "a number that fits a float (magnitude at most 3.4e38)";

}  // namespace

std::string clipInput(const std::string& text) { return clipTo(text, kMaxEchoedInput); }

std::string clipPath(const std::string& path) {
  constexpr std::size_t kPathMax = 4096;  // Linux's PATH_MAX, terminating zero included
  return path.size() < kPathMax ? path : clipInput(path);
}

std::string describeJson(const nlohmann::json& value) {
  // Iterative, and stops once the text is long enough: dump() recurses once per level.
  struct Frame {
    const nlohmann::json* container;
    nlohmann::json::const_iterator next;
    bool first;
  };
  std::string out;
  std::vector<Frame> stack;
  auto enter = [&](const nlohmann::json& v) {
    if (v.is_object() || v.is_array()) {
      out += v.is_object() ? '{' : '[';
      stack.push_back({&v, v.begin(), true});
    } else if (v.is_string()) {
      out += jsonQuoted(v.get_ref<const std::string&>());
    } else {
      out += v.dump();
    }
  };
  enter(value);
  while (!stack.empty() && out.size() <= kMaxDescribed) {
    Frame& f = stack.back();
    if (f.next == f.container->end()) {
      out += f.container->is_object() ? '}' : ']';
      stack.pop_back();
      continue;
    }
    if (!f.first) out += ',';
    f.first = false;
    if (f.container->is_object()) out += jsonQuoted(f.next.key()) + ':';
    const nlohmann::json& child = *f.next++;
    enter(child);  // may grow `stack`: `f` is not used after this
  }
  return clipTo(out, kMaxDescribed);
}

bool isIntegerIn(const nlohmann::json& v, long long min, long long max) {
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    return max >= 0 && u <= std::uint64_t(max) && (min <= 0 || u >= std::uint64_t(min));
  }
  if (!v.is_number_integer()) return false;
  const std::int64_t i = v.get<std::int64_t>();
  return i >= min && i <= max;
}

JsonReader::JsonReader(const nlohmann::json& object, std::string where, std::string path)
    : json_(&object), where_(std::move(where)), path_(std::move(path)) {
  if (!object.is_object())
    throw Error(where_ + ": " + path_ + ": expected an object, got " + describeJson(object));
}

void JsonReader::fail(const std::string& key, const std::string& message) const {
  throw Error(where_ + ": " + (key.empty() ? path_ : pathOf(key)) + ": " + message);
}

std::string JsonReader::pathOf(const std::string& key) const { return path_ + "." + clipInput(key); }

std::string JsonReader::shown(const std::string& key, double value) const {
  return has(key) ? describeJson(json_->at(key)) : describeJson(value);
}

bool JsonReader::has(const std::string& key) const { return json_->contains(key); }

const nlohmann::json& JsonReader::raw(const std::string& key) const {
  read_.insert(key);
  // A missing key is the input's fault, not a bug: it must read like every other input error.
  if (!json_->contains(key)) fail(key, "missing required field");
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
  // Every number ends up in float math: 1e39 would reach the ray tracer as Inf.
  if (!fitsFloat(d)) fail(key, std::string("expected ") + kFloatRange + ", got " + describeJson(v));
  return d;
}

double JsonReader::number(const std::string& key, std::optional<double> fallback, double min,
                          double max, const char* expected) {
  double d = number(key, fallback);
  if (d < min || d > max) fail(key, std::string("expected ") + expected + ", got " + shown(key, d));
  return d;
}

double JsonReader::positive(const std::string& key, std::optional<double> fallback) {
  double d = number(key, fallback);
  if (!(d > 0)) fail(key, "expected a positive number, got " + shown(key, d));
  // Below FLT_MIN a float is denormal or 0 and its reciprocal is Inf (fstop 1e-300 made the lens
  // radius Inf).
  if (d < double(FLT_MIN))
    fail(key, "expected a positive number of at least 1.2e-38 (the smallest normal float), got " +
                  shown(key, d));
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
  if (!isIntegerIn(v, min, max)) {
    std::ostringstream s;
    s << "expected an integer in [" << min << ", " << max << "], got " << describeJson(v);
    fail(key, s.str());
  }
  return static_cast<int>(v.get<long long>());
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
  fail(key, "expected one of " + list + ", got " + jsonQuoted(s));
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
  for (int i = 0; i < 3; ++i)
    if (!fitsFloat(v[i].get<double>()))
      fail(key, "expected 3 numbers that fit a float (magnitude at most 3.4e38), got " + describeJson(v));
  return glm::vec3(v[0].get<float>(), v[1].get<float>(), v[2].get<float>());
}

glm::vec3 JsonReader::point(const std::string& key, std::optional<glm::vec3> fallback) {
  const glm::vec3 p = vec3(key, fallback);
  for (int i = 0; i < 3; ++i)
    if (!(std::fabs(p[i]) <= kMaxCoordinate))
      fail(key, "expected 3 numbers within +-1e18 (squared lengths must fit a float), got " + describeJson(raw(key)));
  return p;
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
    std::string p = pathOf(key) + "." + clipInput(it.key());
    if (!it.value().is_object())
      throw Error(where_ + ": " + p + ": expected an object, got " + describeJson(it.value()));
    out.emplace_back(it.key(), JsonReader(it.value(), where_, p));
  }
  return out;
}

std::string spellingHint(const std::string& key) {
  const size_t at = key.find("colour");
  if (at == std::string::npos) return "";
  std::string color = key;
  color.replace(at, 6, "color");
  return "; prism spells it '" + color + "', as Blender, RenderMan and OpenColorIO do";
}

void JsonReader::finish() const {
  for (auto it = json_->begin(); it != json_->end(); ++it)
    if (!read_.count(it.key())) fail(it.key(), "unknown field" + spellingHint(it.key()));
}

namespace {

// Builds the value like nlohmann's own DOM parser, and refuses what that one lets through: a key
// given twice in one object (the last would win silently) and nesting deeper than kMaxJsonDepth.
// It also gives every syntax error a line and column, which out_of_range.406 (a number that
// overflows a double, 1e999) does not carry.
class JsonFileBuilder {
 public:
  using json = nlohmann::json;
  JsonFileBuilder(const std::string& file, const std::string& text) : file_(file), text_(text) {}

  bool null() { return add(nullptr); }
  bool boolean(bool b) { return add(b); }
  bool number_integer(json::number_integer_t i) { return add(i); }
  bool number_unsigned(json::number_unsigned_t u) { return add(u); }
  bool number_float(json::number_float_t d, const json::string_t&) { return add(d); }
  bool string(json::string_t& s) { return add(std::move(s)); }
  bool binary(json::binary_t& b) { return add(json::binary(std::move(b))); }
  bool start_object(std::size_t) { return open(json::object()); }
  bool start_array(std::size_t) { return open(json::array()); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }

  bool key(json::string_t& k) {
    Frame& f = stack_.back();
    if (f.container->contains(k))
      throw Error(file_ + ": " + pathTo(stack_.size() - 1) + "." + clipInput(k) + ": expected each key once, got " +
                  jsonQuoted(k) + " a second time in the same object");
    f.key = k;
    return true;
  }

  bool parse_error(std::size_t position, const std::string&, const json::exception& e) {
    // `position` counts the characters read, the offending one included.
    const std::size_t at = std::min(position, text_.size());
    std::size_t line = 1, lineStart = 0;
    for (std::size_t i = 0; i + 1 < at; ++i)
      if (text_[i] == '\n') {
        ++line;
        lineStart = i + 1;
      }
    std::string what = e.what();
    if (auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);  // [json.exception...]
    if (what.rfind("parse error", 0) == 0)
      if (auto p = what.find(": "); p != std::string::npos) what = what.substr(p + 2);  // its own position
    // The text can quote a whole token ("last read: '...'") of any length.
    what = clipTo(what, 2 * kMaxEchoedInput);
    throw Error(file_ + ": not valid JSON: line " + std::to_string(line) + ", column " +
                std::to_string(at - lineStart) + ": " + what);
  }

  json take() { return std::move(root_); }

 private:
  struct Frame {
    json* container;
    std::string key;  // objects: the key whose value comes next
  };

  json* place(json&& v) {
    if (stack_.empty()) {
      root_ = std::move(v);
      return &root_;
    }
    Frame& f = stack_.back();
    if (f.container->is_array()) {
      f.container->push_back(std::move(v));
      return &f.container->back();
    }
    json& slot = (*f.container)[f.key];
    slot = std::move(v);
    return &slot;
  }
  bool add(json&& v) {
    place(std::move(v));
    return true;
  }
  bool open(json&& v) {
    // Pointers into a parent stay valid: nothing is added to it until this child is closed.
    json* p = place(std::move(v));
    stack_.push_back({p, {}});
    if (stack_.size() > std::size_t(kMaxJsonDepth))
      throw Error(file_ + ": " + clipInput(pathTo(stack_.size() - 1)) + ": expected JSON nested at most " +
                  std::to_string(kMaxJsonDepth) + " levels deep, got deeper");
    return true;
  }
  bool close() {
    stack_.pop_back();
    return true;
  }
  // The JSON path of the value open at stack_[n], in JsonReader's notation ($.objects[2].radius).
  std::string pathTo(std::size_t n) const {
    std::string p = "$";
    for (std::size_t i = 0; i < n; ++i) {
      const Frame& f = stack_[i];
      if (f.container->is_array()) p += "[" + std::to_string(f.container->size() - 1) + "]";
      else p += "." + clipInput(f.key);
    }
    return p;
  }

  const std::string& file_;
  const std::string& text_;
  json root_;
  std::vector<Frame> stack_;
};

}  // namespace

nlohmann::json parseJsonText(const std::string& text, const std::string& where) {
  JsonFileBuilder builder(where, text);
  nlohmann::json::sax_parse(text, &builder, nlohmann::json::input_format_t::json, /*strict=*/true,
                            /*ignore_comments=*/true);
  return builder.take();
}

nlohmann::json readJsonFile(const std::string& file) {
  requireInputFile(file);
  std::ifstream in(file, std::ios::binary);
  if (!in) throw Error(file + ": cannot open file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw Error(file + ": cannot read file");
  return parseJsonText(text, file);
}

}  // namespace prism
