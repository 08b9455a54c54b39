#include "core/exr_header.h"

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace prism {

namespace {

// A name or a type name: at most 255 bytes and a terminating zero. False where it does not end.
bool readName(std::ifstream& in, std::string& s) {
  s.clear();
  char c = 0;
  while (in.get(c) && c != 0)
    if (s.size() == 255) return false;
    else s += c;
  return bool(in);
}

}  // namespace

std::string exrHeaderProblem(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  std::error_code ec;
  const uint64_t fileSize = fs::file_size(file, ec);
  if (!in || ec) return {};  // the reader that follows reports it
  unsigned char head[8];
  if (!in.read(reinterpret_cast<char*>(head), 8)) return {};
  if (head[0] != 0x76 || head[1] != 0x2f || head[2] != 0x31 || head[3] != 0x01) return {};
  const bool multiPart = (head[5] & 0x10) != 0;  // bit 12 of the version field
  std::string name, type;
  for (int part = 0;; ++part) {
    for (;;) {
      if (!readName(in, name)) return "an attribute name that does not end within 255 bytes or before the file does";
      if (name.empty()) break;
      if (!readName(in, type)) return "the type of attribute '" + name + "' does not end";
      unsigned char b[4];
      if (!in.read(reinterpret_cast<char*>(b), 4)) return "the file ends inside attribute '" + name + "'";
      const int32_t size = int32_t(uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24);
      const uint64_t left = fileSize - std::min(uint64_t(in.tellg()), fileSize);
      if (size < 0 || uint64_t(size) > left)
        return "attribute '" + name + "' (" + type + ") claims " + std::to_string(size) + " bytes, but the file has " +
               std::to_string(left) + " left";
      in.seekg(size, std::ios::cur);
    }
    if (!multiPart) return {};
    // Each part's header ends with a zero byte; an empty header (one more zero) ends the list.
    const int next = in.peek();
    if (next == std::char_traits<char>::eof()) return "the file ends after the header of part " + std::to_string(part);
    if (next == 0) return {};
  }
}

}  // namespace prism
