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

int32_t int32At(const unsigned char* b) {
  return int32_t(uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24);
}

// What one part's header says about the size of its chunk offset table.
struct PartLayout {
  int64_t xMin = 0, yMin = 0, xMax = -1, yMax = -1;
  int compression = 0;
  bool tiled = false;
  int64_t tileX = 1, tileY = 1;
  int64_t chunkCount = -1;  // multi-part files state it
};

// Scan lines per chunk of each compression (the OpenEXR file layout's table).
int64_t linesPerChunk(int compression) {
  switch (compression) {
    case 3: case 5: return 16;          // zip, pxr24
    case 4: case 6: case 7: case 8: return 32;  // piz, b44, b44a, dwaa
    case 9: return 256;                 // dwab
    default: return 1;                  // none, rle, zips
  }
}

// Chunks of level 0 alone: a lower bound where the part has mipmaps, which is all this check needs.
uint64_t chunksOf(const PartLayout& p) {
  if (p.chunkCount >= 0) return uint64_t(p.chunkCount);
  const int64_t w = p.xMax - p.xMin + 1, h = p.yMax - p.yMin + 1;
  if (w <= 0 || h <= 0) return 0;
  if (p.tiled) return uint64_t((w + p.tileX - 1) / p.tileX) * uint64_t((h + p.tileY - 1) / p.tileY);
  const int64_t lines = linesPerChunk(p.compression);
  return uint64_t((h + lines - 1) / lines);
}

// Reads the few attributes that size the offset table; false where the value has another size.
bool readLayoutAttribute(std::ifstream& in, const std::string& name, int32_t size, PartLayout& p) {
  unsigned char b[16];
  if (name == "dataWindow" && size == 16 && in.read(reinterpret_cast<char*>(b), 16)) {
    p.xMin = int32At(b), p.yMin = int32At(b + 4), p.xMax = int32At(b + 8), p.yMax = int32At(b + 12);
  } else if (name == "compression" && size == 1 && in.read(reinterpret_cast<char*>(b), 1)) {
    p.compression = b[0];
  } else if (name == "tiles" && size == 9 && in.read(reinterpret_cast<char*>(b), 9)) {
    p.tiled = true;
    p.tileX = std::max<int64_t>(1, uint32_t(int32At(b)));
    p.tileY = std::max<int64_t>(1, uint32_t(int32At(b + 4)));
  } else if (name == "chunkCount" && size == 4 && in.read(reinterpret_cast<char*>(b), 4)) {
    p.chunkCount = std::max<int32_t>(0, int32At(b));
  } else {
    return false;
  }
  return true;
}

// OpenEXR reads two attribute types by their own structure, not by their size field: a channel
// list until its empty name, a preview as width x height x 4 bytes. Where the structure and the
// size disagree, OpenEXR's reading and this walk part ways, and OpenEXR goes on to read the bytes
// after as attributes the walk never checked (a fuzzed 1.8 KB file made it allocate 2 GB for a
// string that way). Such a value is refused; `value` is the attribute's `size` bytes.
std::string structureProblem(const std::string& name, const std::string& type, const std::string& value) {
  if (type == "chlist") {
    size_t at = 0;
    for (;;) {
      const size_t end = value.find('\0', at);
      if (end == std::string::npos)
        return "attribute '" + name + "' (chlist) holds a channel list that does not end within its " +
               std::to_string(value.size()) + " bytes";
      if (end == at) break;  // the list's empty name
      at = end + 1 + 16;     // pixel type, pLinear and reserved, x and y sampling
      if (at > value.size())
        return "attribute '" + name + "' (chlist) holds a channel list that ends inside a channel's fields";
    }
    if (at + 1 != value.size())
      return "attribute '" + name + "' (chlist) holds a channel list of " + std::to_string(at + 1) +
             " bytes, but its size says " + std::to_string(value.size());
  } else if (type == "preview") {
    if (value.size() < 8) return "attribute '" + name + "' (preview) is shorter than its width and height";
    const auto u32 = [&](size_t i) {
      return uint64_t(uint8_t(value[i])) | uint64_t(uint8_t(value[i + 1])) << 8 |
             uint64_t(uint8_t(value[i + 2])) << 16 | uint64_t(uint8_t(value[i + 3])) << 24;
    };
    if (8 + 4 * u32(0) * u32(4) != value.size())
      return "attribute '" + name + "' (preview) claims " + std::to_string(u32(0)) + "x" + std::to_string(u32(4)) +
             " pixels, which its size of " + std::to_string(value.size()) + " bytes does not hold";
  }
  return {};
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
  uint64_t chunks = 0;  // in every part's offset table
  // After the headers comes one 8-byte offset per chunk, which OpenEXR allocates up front: a
  // 200-byte file claiming a data window of 2^31 lines asked it for gigabytes.
  const auto offsetTableProblem = [&]() -> std::string {
    const uint64_t left = fileSize - std::min(uint64_t(in.tellg()), fileSize);
    if (chunks <= left / 8) return {};
    return "its data windows need " + std::to_string(chunks) + " chunks, but the file has " + std::to_string(left) +
           " bytes left, not enough even for their offset table (8 bytes each)";
  };
  for (int part = 0;; ++part) {
    PartLayout layout;
    for (;;) {
      if (!readName(in, name)) return "an attribute name that does not end within 255 bytes or before the file does";
      if (name.empty()) break;
      if (!readName(in, type)) return "the type of attribute '" + name + "' does not end";
      unsigned char b[4];
      if (!in.read(reinterpret_cast<char*>(b), 4)) return "the file ends inside attribute '" + name + "'";
      const int32_t size = int32At(b);
      const uint64_t left = fileSize - std::min(uint64_t(in.tellg()), fileSize);
      if (size < 0 || uint64_t(size) > left)
        return "attribute '" + name + "' (" + type + ") claims " + std::to_string(size) + " bytes, but the file has " +
               std::to_string(left) + " left";
      if (type == "chlist" || type == "preview") {
        std::string value(size_t(size), '\0');
        if (!in.read(value.data(), size)) return "the file ends inside attribute '" + name + "'";
        if (std::string problem = structureProblem(name, type, value); !problem.empty()) return problem;
      } else if (!readLayoutAttribute(in, name, size, layout)) {
        in.seekg(size, std::ios::cur);
      }
    }
    chunks += chunksOf(layout);
    if (!multiPart) return offsetTableProblem();
    // Each part's header ends with a zero byte; an empty header (one more zero) ends the list.
    const int next = in.peek();
    if (next == std::char_traits<char>::eof()) return "the file ends after the header of part " + std::to_string(part);
    if (next == 0) {
      in.get();
      return offsetTableProblem();
    }
  }
}

}  // namespace prism
