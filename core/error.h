#pragma once
// One exception type for every user-facing failure. The message is the whole report: it names the
// file, the JSON path or node and parameter, and what was expected, so callers print it as is.
#include <stdexcept>
#include <string>

namespace prism {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace prism
