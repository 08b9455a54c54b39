#include "nodes/nodes.h"

#include <filesystem>

namespace prism::nodes {

std::string fileStamp(const std::string& file) {
  std::error_code ec;
  return std::to_string(std::filesystem::file_size(file, ec)) + "@" +
         std::to_string(std::filesystem::last_write_time(file, ec).time_since_epoch().count());
}

}  // namespace prism::nodes
