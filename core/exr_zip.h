#pragma once
// OpenEXR's ZIP and ZIPS chunk coding through libdeflate instead of zlib. An EXR zip chunk is a
// zlib stream (RFC 1950) over the chunk's raw bytes after two reversible steps: the bytes split
// into even and odd halves, then each byte replaced by its difference to the one before plus 128.
// Any zlib stream of those bytes is a valid chunk, so files written here are read by every
// OpenEXR, and chunks any zlib wrote decode here bit for bit. Profiling a six-layer 1080p
// read + add + write found zlib's inflate and deflate at ~70% of the CPU time (docs/performance.md);
// libdeflate does both several times faster on whole buffers, which is what a chunk is.
#include <cstddef>
#include <cstdint>
#include <vector>

struct libdeflate_compressor;
struct libdeflate_decompressor;

namespace prism::exrzip {

// The level files are written at: libdeflate's 4 compresses these passes a little smaller than
// zlib's 4 (OpenEXR 3.1's default) at several times its speed; docs/performance.md has the table.
constexpr int kDefaultLevel = 4;

// One per thread: each holds libdeflate state and a scratch buffer reused chunk after chunk.
class Decoder {
 public:
  Decoder();
  ~Decoder();
  Decoder(const Decoder&) = delete;
  Decoder& operator=(const Decoder&) = delete;
  // `in` (inSize bytes, a chunk as stored) into `out` (exactly outSize raw bytes). A chunk stored
  // as large as its raw size is stored uncompressed, as OpenEXR writes one that would not shrink.
  // False when the stream is damaged or inflates to any other size.
  bool decode(const uint8_t* in, size_t inSize, uint8_t* out, size_t outSize);

 private:
  libdeflate_decompressor* d_;
  std::vector<uint8_t> scratch_;
};

class Encoder {
 public:
  explicit Encoder(int level = kDefaultLevel);
  ~Encoder();
  Encoder(const Encoder&) = delete;
  Encoder& operator=(const Encoder&) = delete;
  // The chunk to store for `n` raw bytes, in the first bytes of `out` (grown, never shrunk, so a
  // reused buffer is not cleared again); returns how many. The zlib stream, or the raw bytes
  // themselves where the stream would not be smaller (the size then tells a reader it is
  // uncompressed).
  size_t encode(const uint8_t* raw, size_t n, std::vector<uint8_t>& out);

 private:
  libdeflate_compressor* c_;
  std::vector<uint8_t> scratch_;
};

// The two reversible steps, exposed for the tests: `split` writes the predicted halves of `raw`
// into `out`; `merge` undoes it, turning `in` (modified: the prediction is undone in place) into
// the raw bytes in `out`.
void split(const uint8_t* raw, size_t n, uint8_t* out);
void merge(uint8_t* in, size_t n, uint8_t* out);

}  // namespace prism::exrzip
