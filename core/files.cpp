#include "core/files.h"

#include "core/error.h"

#include <filesystem>

namespace fs = std::filesystem;

namespace prism {

std::string inputFileProblem(const std::string& file) {
  std::error_code ec;
  const fs::file_status s = fs::status(file, ec);
  if (s.type() == fs::file_type::not_found) return "no such file";
  if (ec) return "cannot read it: " + ec.message();  // a name too long, a folder without permission
  switch (s.type()) {
    case fs::file_type::regular: return {};
    case fs::file_type::directory: return "not a regular file (a directory)";
    case fs::file_type::character: return "not a regular file (a character device)";
    case fs::file_type::block: return "not a regular file (a block device)";
    case fs::file_type::fifo: return "not a regular file (a FIFO)";
    case fs::file_type::socket: return "not a regular file (a socket)";
    default: return "not a regular file";
  }
}

void requireInputFile(const std::string& file) {
  const std::string problem = inputFileProblem(file);
  if (!problem.empty()) throw Error(file + ": " + problem);
}

}  // namespace prism
