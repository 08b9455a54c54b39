#include "core/exr_zip.h"

#include <libdeflate.h>

#include <cstring>
#include <new>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace prism::exrzip {

namespace {

// Undoes the prediction in place: a running sum of the bytes, each less 128 (the first byte is
// stored as it is). Debian's OpenEXR is built for baseline x86-64 and so runs this one byte at a
// time; 16 bytes at a time, the serial part is one add and a broadcast per vector.
void reconstruct(uint8_t* buf, size_t n) {
  if (n == 0) return;
  size_t i = 0;
  uint8_t prev = buf[0];
  i = 1;
#if defined(__SSE2__)
  if (n >= 17) {
    const __m128i bias = _mm_set1_epi8(char(-128));
    __m128i carry = _mm_set1_epi8(char(prev));
    for (; i + 16 <= n; i += 16) {
      __m128i d = _mm_add_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(buf + i)), bias);
      d = _mm_add_epi8(d, _mm_slli_si128(d, 1));
      d = _mm_add_epi8(d, _mm_slli_si128(d, 2));
      d = _mm_add_epi8(d, _mm_slli_si128(d, 4));
      d = _mm_add_epi8(d, _mm_slli_si128(d, 8));
      d = _mm_add_epi8(d, carry);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(buf + i), d);
      // Byte 15 to every lane with SSE2 alone (pshufb is SSSE3).
      __m128i hi = _mm_unpackhi_epi8(d, d);
      hi = _mm_unpackhi_epi16(hi, hi);
      carry = _mm_shuffle_epi32(hi, 0xFF);
    }
    prev = buf[i - 1];
  }
#endif
  for (; i < n; ++i) {
    prev = uint8_t(prev + buf[i] - 128);
    buf[i] = prev;
  }
}

// The first half of `in` to the even bytes of `out`, the second half to the odd ones.
void interleave(const uint8_t* in, size_t n, uint8_t* out) {
  const uint8_t* a = in;
  const uint8_t* b = in + (n + 1) / 2;
  size_t i = 0;
#if defined(__SSE2__)
  for (; i + 32 <= n; i += 32) {
    const __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + i / 2));
    const __m128i y = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + i / 2));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), _mm_unpacklo_epi8(x, y));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i + 16), _mm_unpackhi_epi8(x, y));
  }
#endif
  for (; i < n; ++i) out[i] = (i % 2 == 0) ? a[i / 2] : b[i / 2];
}

}  // namespace

void split(const uint8_t* raw, size_t n, uint8_t* out) {
  if (n == 0) return;
  const size_t half = (n + 1) / 2;
  uint8_t* a = out;
  uint8_t* b = out + half;
  // Deinterleave and difference in one pass: out[k] - out[k-1] over the split order is
  // raw[2k] - raw[2k-2] in the first half, raw[2k+1] - raw[2k-1] in the second, and at the seam
  // raw[1] - raw[last even]. No step depends on the previous one, so the compiler vectorises it.
  a[0] = raw[0];
  for (size_t k = 1; k < half; ++k) a[k] = uint8_t(raw[2 * k] - raw[2 * k - 2] + 128);
  if (n > 1) {
    b[0] = uint8_t(raw[1] - raw[2 * (half - 1)] + 128);
    for (size_t k = 1; k < n / 2; ++k) b[k] = uint8_t(raw[2 * k + 1] - raw[2 * k - 1] + 128);
  }
}

void merge(uint8_t* in, size_t n, uint8_t* out) {
  reconstruct(in, n);
  interleave(in, n, out);
}

Decoder::Decoder() : d_(libdeflate_alloc_decompressor()) {
  if (!d_) throw std::bad_alloc();
}
Decoder::~Decoder() { libdeflate_free_decompressor(d_); }

bool Decoder::decode(const uint8_t* in, size_t inSize, uint8_t* out, size_t outSize) {
  if (inSize == outSize) {
    if (in != out) std::memmove(out, in, outSize);
    return true;
  }
  if (scratch_.size() < outSize) scratch_.resize(outSize);
  size_t got = 0;
  if (libdeflate_zlib_decompress(d_, in, inSize, scratch_.data(), outSize, &got) != LIBDEFLATE_SUCCESS ||
      got != outSize)
    return false;
  merge(scratch_.data(), outSize, out);
  return true;
}

Encoder::Encoder(int level) : c_(libdeflate_alloc_compressor(level)) {
  if (!c_) throw std::bad_alloc();
}
Encoder::~Encoder() { libdeflate_free_compressor(c_); }

size_t Encoder::encode(const uint8_t* raw, size_t n, std::vector<uint8_t>& out) {
  if (scratch_.size() < n) scratch_.resize(n);
  split(raw, n, scratch_.data());
  // Room for one byte less than raw: a stream that does not fit is no gain, and libdeflate then
  // answers 0 instead of writing past the buffer.
  if (out.size() < n) out.resize(n);
  const size_t size = n > 1 ? libdeflate_zlib_compress(c_, scratch_.data(), n, out.data(), n - 1) : 0;
  if (size == 0) {
    std::memcpy(out.data(), raw, n);
    return n;
  }
  return size;
}

}  // namespace prism::exrzip
