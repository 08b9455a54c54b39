#include "core/exr_header.h"

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <vector>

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
  bool deep = false;
  struct Channel {
    int64_t bytes = 0, xSampling = 1, ySampling = 1;
  };
  std::vector<Channel> channels;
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

// The bytes level 0 of the part holds once decoded, rounded down: a lower bound, as the check
// below needs. Deep parts are left out (their size is in sample-count tables, not the header).
uint64_t unpackedBytesOf(const PartLayout& p) {
  const int64_t w = p.xMax - p.xMin + 1, h = p.yMax - p.yMin + 1;
  if (p.deep || w <= 0 || h <= 0) return 0;
  uint64_t total = 0;
  for (const PartLayout::Channel& c : p.channels)
    total += uint64_t(c.bytes) * uint64_t(w / c.xSampling) * uint64_t(h / c.ySampling);
  return total;
}

// The most a part's stored bytes can expand to under each compression, with some margin. zlib's
// deflate (zip, zips, and inside pxr24 and dwa) cannot exceed 1032:1. RLE writes at most 127
// equal bytes in 2. pxr24 also widens its 24-bit floats back to 32. B44A stores a flat 4x4 block
// of halves (32 bytes) in 3. PIZ's Huffman stage codes a run of up to 255 equal 16-bit values in
// at least 10 bits (~408:1; 4096 allows for what that reasoning misses). DWA zips the DC of an
// 8x8 block and codes an empty block's AC in 2 bytes that a Huffman or zlib stage shrinks again,
// and RLE-then-zips the channels it keeps lossless: 63.5 x 1032, so 65536.
// 0 for a compression OpenEXR 3.1 does not know, which it refuses itself.
uint64_t maxExpansion(int compression) {
  switch (compression) {
    case 0: return 1;                    // none
    case 1: return 64;                   // rle
    case 2: case 3: return 1032;         // zips, zip
    case 4: return 4096;                 // piz
    case 5: return 1376;                 // pxr24
    case 6: case 7: return 11;           // b44, b44a
    case 8: case 9: return 65536;        // dwaa, dwab
    default: return 0;
  }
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
  } else if (name == "type" && size > 0 && size < 64) {
    std::string type(size_t(size), '\0');
    if (!in.read(type.data(), size)) return false;
    p.deep = type.rfind("deep", 0) == 0;
  } else {
    return false;
  }
  return true;
}

// The size of the attribute types whose values OpenEXR's C++ library reads by their own layout,
// whatever the size field says; 0 for the others.
size_t fixedSizeOf(const std::string& type) {
  static const std::pair<const char*, size_t> kSizes[] = {
      {"box2i", 16}, {"box2f", 16}, {"compression", 1}, {"lineOrder", 1}, {"envmap", 1},
      {"deepImageState", 1}, {"int", 4}, {"float", 4}, {"double", 8}, {"v2i", 8}, {"v2f", 8},
      {"v2d", 16}, {"v3i", 12}, {"v3f", 12}, {"v3d", 24}, {"m33f", 36}, {"m33d", 72}, {"m44f", 64},
      {"m44d", 128}, {"rational", 8}, {"timecode", 8}, {"keycode", 28}, {"chromaticities", 32},
      {"tiledesc", 9}};
  for (const auto& [name, size] : kSizes)
    if (type == name) return size;
  return 0;
}

// Whether structureProblem needs the attribute's value to judge it.
bool hasStructure(const std::string& type) {
  return type == "chlist" || type == "preview" || type == "stringvector";
}

// OpenEXR's C++ library reads many attribute types by their own layout, not by their size field:
// a box as 16 bytes, a channel list until its empty name, a preview as width x height x 4 bytes, a
// string vector as length-prefixed strings (allocating each length it reads). Where the layout
// and the size disagree, OpenEXR's reading and this walk part ways, and OpenEXR goes on to read
// the bytes after as attributes the walk never checked: a fuzzed 1.8 KB file made it allocate
// 2 GB for a string that way, another (a 513-byte compression) 2 GB and 10 s. Such a value is
// refused; `value` is the attribute's `size` bytes where hasStructure(type), else empty.
std::string structureProblem(const std::string& name, const std::string& type, int32_t size,
                             const std::string& value) {
  if (const size_t fixed = fixedSizeOf(type); fixed != 0 && size_t(size) != fixed)
    return "attribute '" + name + "' (" + type + ") has a size of " + std::to_string(size) + " bytes, but a " + type +
           " is " + std::to_string(fixed);
  if (type == "stringvector") {
    for (size_t at = 0; at < value.size();) {
      if (value.size() - at < 4)
        return "attribute '" + name + "' (stringvector) ends inside the length of a string";
      const int32_t length = int32At(reinterpret_cast<const unsigned char*>(value.data() + at));
      at += 4;
      if (length < 0 || size_t(length) > value.size() - at)
        return "attribute '" + name + "' (stringvector) holds a string of " + std::to_string(length) +
               " bytes, which its size of " + std::to_string(value.size()) + " bytes does not hold";
      at += size_t(length);
    }
  } else if (type == "floatvector" && size % 4 != 0) {
    return "attribute '" + name + "' (floatvector) has a size of " + std::to_string(size) +
           " bytes, not a whole number of 4-byte floats";
  } else if (type == "chlist") {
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

// The channels of a channel list that structureProblem accepted. A channel of an unknown pixel
// type or a sampling below 1 is left out: OpenEXR refuses those itself.
std::vector<PartLayout::Channel> channelsOf(const std::string& chlist) {
  std::vector<PartLayout::Channel> channels;
  const auto* bytes = reinterpret_cast<const unsigned char*>(chlist.data());
  for (size_t at = 0; at < chlist.size() && chlist[at] != '\0';) {
    const size_t fields = chlist.find('\0', at) + 1;
    const int32_t pixelType = int32At(bytes + fields);
    const int32_t xSampling = int32At(bytes + fields + 8), ySampling = int32At(bytes + fields + 12);
    at = fields + 16;
    if (pixelType < 0 || pixelType > 2 || xSampling < 1 || ySampling < 1) continue;
    channels.push_back({pixelType == 1 ? 2 : 4, xSampling, ySampling});  // half; uint and float
  }
  return channels;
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
  // The stored bytes that every part's pixels need at the least, by the most their compression
  // can expand. Without this, a 2 KB file whose data window claims 20 GB of pixels had prism
  // allocate and clear all of it before the decoder found the first chunk missing.
  double storedAtLeast = 0;
  uint64_t unpacked = 0;
  // After the headers comes one 8-byte offset per chunk, which OpenEXR allocates up front: a
  // 200-byte file claiming a data window of 2^31 lines asked it for gigabytes. Then the pixels.
  const auto pixelDataProblem = [&]() -> std::string {
    const uint64_t left = fileSize - std::min(uint64_t(in.tellg()), fileSize);
    if (chunks > left / 8)
      return "its data windows need " + std::to_string(chunks) + " chunks, but the file has " + std::to_string(left) +
             " bytes left, not enough even for their offset table (8 bytes each)";
    if (storedAtLeast <= double(fileSize)) return {};
    return "its data windows and channels hold " + std::to_string(unpacked) + " bytes of pixels, which its " +
           "compression cannot have packed into a file of " + std::to_string(fileSize) +
           " bytes (it would need at least " + std::to_string(uint64_t(storedAtLeast)) + "); the file is damaged or truncated";
  };
  for (int part = 0;; ++part) {
    PartLayout layout;
    // A name given twice: OpenEXR's C++ library keeps the last value and OpenEXRCore the first, so
    // a file with two data windows had Core decode a 7 GB chunk for a window the C++ library
    // called 4 pixels wide (and would have written its rows past the planes sized for that).
    std::set<std::string> names;
    for (;;) {
      if (!readName(in, name)) return "an attribute name that does not end within 255 bytes or before the file does";
      if (name.empty()) break;
      if (!names.insert(name).second)
        return "attribute '" + name + "' appears twice in the header of part " + std::to_string(part) +
               " (OpenEXR's two libraries disagree on which one holds)";
      if (!readName(in, type)) return "the type of attribute '" + name + "' does not end";
      unsigned char b[4];
      if (!in.read(reinterpret_cast<char*>(b), 4)) return "the file ends inside attribute '" + name + "'";
      const int32_t size = int32At(b);
      const uint64_t left = fileSize - std::min(uint64_t(in.tellg()), fileSize);
      if (size < 0 || uint64_t(size) > left)
        return "attribute '" + name + "' (" + type + ") claims " + std::to_string(size) + " bytes, but the file has " +
               std::to_string(left) + " left";
      if (hasStructure(type)) {
        std::string value(size_t(size), '\0');
        if (!in.read(value.data(), size)) return "the file ends inside attribute '" + name + "'";
        if (std::string problem = structureProblem(name, type, size, value); !problem.empty()) return problem;
        if (type == "chlist" && name == "channels") layout.channels = channelsOf(value);
      } else if (std::string problem = structureProblem(name, type, size, {}); !problem.empty()) {
        return problem;
      } else if (!readLayoutAttribute(in, name, size, layout)) {
        in.seekg(size, std::ios::cur);
      }
    }
    chunks += chunksOf(layout);
    if (const uint64_t ratio = maxExpansion(layout.compression); ratio > 0) {
      const uint64_t bytes = unpackedBytesOf(layout);
      unpacked += bytes;
      storedAtLeast += double(bytes) / double(ratio);
    }
    if (!multiPart) return pixelDataProblem();
    // Each part's header ends with a zero byte; an empty header (one more zero) ends the list.
    const int next = in.peek();
    if (next == std::char_traits<char>::eof()) return "the file ends after the header of part " + std::to_string(part);
    if (next == 0) {
      in.get();
      return pixelDataProblem();
    }
  }
}

}  // namespace prism
