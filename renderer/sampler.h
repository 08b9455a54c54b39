#pragma once
// The renderer's random numbers: an Owen-scrambled Sobol sequence, padded two dimensions at a time
// (Burley, "Practical Hash-based Owen Scrambling", JCGT 2020).
//
// Every camera sample of a pixel is one point of the sequence, and each call to uniform() is the
// next dimension of that point: the film position, the lens, each light's shadow points, each
// hemisphere direction, each bounce, in the order the integrator draws them. Dimensions come in
// pairs; each pair is the two-dimensional Sobol (0,2)-sequence (van der Corput and the Joe–Kuo
// second dimension, polynomial x + 1, m₁ = 1), Owen-scrambled and index-shuffled with seeds hashed
// from the pixel, the render seed and the pair's number. So any 2^k consecutive samples of a pixel
// are a (0,k,2)-net in every pair, the pairs are decorrelated from each other (as independent
// padding), and neighbouring pixels are decorrelated from each other. A number depends only on
// (pixel key, sample index, dimension): never on the thread or the tile order.
#include <cstdint>

namespace prism::renderer {

namespace sobol {

constexpr uint32_t reverseBits(uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
  x = ((x >> 8) & 0x00FF00FFu) | ((x & 0x00FF00FFu) << 8);
  return (x >> 16) | (x << 16);
}

// The second dimension's direction numbers: v₁ = 1/2 and v_j = v_{j−1} ⊕ (v_{j−1} >> 1), the
// recurrence of the primitive polynomial x + 1 (s = 1, a = 0); and, since a point is the XOR of
// the v_j of its index's bits, the XOR of every subset of each byte's eight, so a point is four
// lookups (the bit loop was half a path's sampling time: the shuffled index has all 32 bits set
// at random).
struct Directions {
  uint32_t v[32];
  uint32_t bytes[4][256];
  constexpr Directions() : v(), bytes() {
    v[0] = 1u << 31;
    for (int j = 1; j < 32; ++j) v[j] = v[j - 1] ^ (v[j - 1] >> 1);
    for (int b = 0; b < 4; ++b)
      for (int x = 0; x < 256; ++x) {
        uint32_t y = 0;
        for (int j = 0; j < 8; ++j)
          if (x & (1 << j)) y ^= v[8 * b + j];
        bytes[b][x] = y;
      }
  }
};
inline constexpr Directions kSecond{};

// Sobol point `index`, dimensions 0 and 1, as 32-bit fractions.
inline void point2(uint32_t index, uint32_t& x, uint32_t& y) {
  x = reverseBits(index);
  y = kSecond.bytes[0][index & 0xFFu] ^ kSecond.bytes[1][(index >> 8) & 0xFFu] ^
      kSecond.bytes[2][(index >> 16) & 0xFFu] ^ kSecond.bytes[3][index >> 24];
}

// A hash of x in which bit k of the result depends only on bits 0..k of x (adds and multiplies by
// even constants carry upward only): applied to the bit-reversed value, it is a nested uniform
// (Owen) scramble. Laine and Karras's constants, as Burley gives them.
constexpr uint32_t laineKarras(uint32_t x, uint32_t seed) {
  x += seed;
  x ^= x * 0x6c50b47cu;
  x ^= x * 0xb82f1e52u;
  x ^= x * 0xc7afe638u;
  x ^= x * 0x8d22f6e6u;
  return x;
}

constexpr uint32_t owenScramble(uint32_t x, uint32_t seed) { return reverseBits(laineKarras(reverseBits(x), seed)); }

constexpr uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

constexpr uint32_t hash(uint64_t a, uint64_t b) { return uint32_t(mix64(a ^ mix64(b + 0x9E3779B97F4A7C15ull)) >> 32); }

}  // namespace sobol

class Sampler {
 public:
  // `key`: the pixel and the render seed (or a photon stream's); `index`: the sample's number
  // within it; dimensions count from `dimension`.
  Sampler(uint64_t key, uint32_t index, uint32_t dimension = 0)
      : key_(sobol::mix64(key)), index_(index), dim_(dimension) {}
  Sampler() : Sampler(0, 0) {}

  // The next dimension as 32 random bits.
  uint32_t next() {
    const uint32_t pair = dim_ >> 1, component = dim_ & 1u;
    if (component == 0 || pair != cachedPair_) fill(pair);
    ++dim_;
    return cached_[component];
  }
  // The next dimension in [0, 1).
  float uniform() { return toUnit(next()); }
  static float toUnit(uint32_t bits) { return float(bits >> 8) * (1.0f / 16777216.0f); }
  // Samples taken n at a time at one point of a camera sample (a hit's n shadow rays, its n
  // hemisphere rays): reserve() takes the next whole pair, and sample k of n is point index·n + k
  // of it, so a pixel's n·spp samples there are one net rather than n decorrelated ones.
  uint32_t reserve() {
    const uint32_t pair = (dim_ + 1u) >> 1;
    dim_ = 2u * (pair + 1u);
    return pair;
  }
  void split(uint32_t pair, uint32_t n, uint32_t k, float& u1, float& u2) const {
    const uint32_t seed = sobol::hash(key_, pair);
    uint32_t x, y;
    sobol::point2(sobol::owenScramble(index_ * n + k, seed), x, y);
    u1 = toUnit(sobol::owenScramble(x, sobol::hash(seed, 0x5851F42Du)));
    u2 = toUnit(sobol::owenScramble(y, sobol::hash(seed, 0x14057B7Eu)));
  }
  // Skips dimensions, as a draw that is not needed would have taken them.
  void skip(uint32_t n) { dim_ += n; }
  void skipTo(uint32_t dimension) { dim_ = dimension > dim_ ? dimension : dim_; }
  uint32_t dimension() const { return dim_; }

 private:
  void fill(uint32_t pair) {
    const uint32_t seed = sobol::hash(key_, pair);
    uint32_t x, y;
    sobol::point2(sobol::owenScramble(index_, seed), x, y);
    cached_[0] = sobol::owenScramble(x, sobol::hash(seed, 0x5851F42Du));
    cached_[1] = sobol::owenScramble(y, sobol::hash(seed, 0x14057B7Eu));
    cachedPair_ = pair;
  }

  uint64_t key_;
  uint32_t index_;
  uint32_t dim_;
  uint32_t cachedPair_ = ~0u;
  uint32_t cached_[2] = {0, 0};
};

}  // namespace prism::renderer
