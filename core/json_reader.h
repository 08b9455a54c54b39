#pragma once
// Typed, validating access to one JSON object of a scene or graph file. Every getter knows the file
// and the JSON path it reads, so a bad value is reported as
//   scenes/lecture.json: $.objects[2].radius: expected a positive number, got -1
// and finish() rejects keys nobody read (typos must not be ignored silently).
#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>

#include <cstddef>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace prism {

class JsonReader {
 public:
  // `where` is the prefix of every message: usually the file name, or "graph.json: node 'x'".
  JsonReader(const nlohmann::json& object, std::string where, std::string path);
  // The reader keeps a pointer to `object`: a temporary would be gone before the first getter.
  JsonReader(nlohmann::json&&, std::string, std::string) = delete;

  bool has(const std::string& key) const;
  const nlohmann::json& raw(const std::string& key) const;  // marks the key read
  const std::string& path() const { return path_; }
  const std::string& where() const { return where_; }
  std::string pathOf(const std::string& key) const;

  // Numbers are used as floats: one whose magnitude a float cannot hold is an error, and
  // positive() also refuses values below the smallest normal float (their reciprocal overflows).
  double number(const std::string& key, std::optional<double> fallback = std::nullopt);
  double number(const std::string& key, std::optional<double> fallback, double min, double max,
                const char* expected);
  double positive(const std::string& key, std::optional<double> fallback = std::nullopt);
  double nonNegative(const std::string& key, std::optional<double> fallback = std::nullopt);
  int integer(const std::string& key, std::optional<int> fallback, int min, int max);
  bool boolean(const std::string& key, std::optional<bool> fallback = std::nullopt);
  std::string string(const std::string& key, std::optional<std::string> fallback = std::nullopt);
  std::string choice(const std::string& key, const std::vector<std::string>& allowed,
                     std::optional<std::string> fallback = std::nullopt);
  glm::vec3 vec3(const std::string& key, std::optional<glm::vec3> fallback = std::nullopt);
  // A position (or a direction whose length is taken): each coordinate within +-kMaxCoordinate.
  glm::vec3 point(const std::string& key, std::optional<glm::vec3> fallback = std::nullopt);
  // A colour is [r, g, b] or one number for grey.
  glm::vec3 colour(const std::string& key, std::optional<glm::vec3> fallback = std::nullopt);

  JsonReader object(const std::string& key);
  // Each element of an array of objects, as a reader with path key[i].
  std::vector<JsonReader> objects(const std::string& key);
  // Each member of an object of objects ({"name": {...}, ...}), in file order.
  std::vector<std::pair<std::string, JsonReader>> members(const std::string& key);

  // Throws naming the first key that no getter asked for.
  void finish() const;
  [[noreturn]] void fail(const std::string& key, const std::string& message) const;

 private:
  const nlohmann::json& require(const std::string& key);
  // The value as written in the file, or `value` where the fallback was taken.
  std::string shown(const std::string& key, double value) const;
  const nlohmann::json* json_;
  std::string where_;
  std::string path_;
  mutable std::set<std::string> read_;
};

// The largest coordinate of a point in a scene. Beyond it squared lengths overflow a float (1e30
// made a camera's viewing direction NaN), and Embree's range ends at 1.8e18 (ray origins beyond
// abort it, primitives beyond vanish).
constexpr float kMaxCoordinate = 1e18f;

// Deeper JSON is refused while parsing: no file prism reads needs more, and recursive code on
// the parsed value (dump, copies, messages) must not meet 100k levels.
constexpr int kMaxJsonDepth = 128;

// Reads and parses a JSON file (comments allowed). Refused with the file's name, and the line and
// column where there is one: a file that is not a regular file, a syntax error, a number that
// overflows a double, nesting deeper than kMaxJsonDepth, a key given twice in one object.
nlohmann::json readJsonFile(const std::string& file);
// The same rules for JSON text that is not a file (a --set value); `where` starts each message.
nlohmann::json parseJsonText(const std::string& text, const std::string& where);

// `value` as JSON text cut to about 60 characters, for messages; never walks more of `value`
// than it prints, so a deep or huge value costs nothing.
std::string describeJson(const nlohmann::json& value);

// The most of one piece of input (a key, a string) a message echoes.
constexpr std::size_t kMaxEchoedInput = 100;
// `text` cut to kMaxEchoedInput bytes (at a UTF-8 character boundary), "..." marking the cut.
std::string clipInput(const std::string& text);
// A path from the input, for a message that must name the file: whole where it could name one
// (shorter than Linux's PATH_MAX, 4096 bytes), else cut as clipInput cuts. Clipping every path to
// kMaxEchoedInput would drop the file name of an ordinary deep path.
std::string clipPath(const std::string& path);

// Whether `v` is an integer in [min, max], compared before any conversion: get<int>() wraps
// (4294967328 becomes 32) and get<long long>() turns 18446744073709551615 into -1.
bool isIntegerIn(const nlohmann::json& v, long long min, long long max);

// For an unknown key spelt with "colour": the message's tail that names the spelling prism reads
// ("color"); empty for any other key.
std::string spellingHint(const std::string& key);

}  // namespace prism
