// SPDX-License-Identifier: GPL-3.0-or-later
#pragma once
/// @file Deterministic, portable random numbers for campaign expansion: SplitMix64 to derive
/// stream seeds from (campaign seed, index, dimension), xoshiro256** per stream, and
/// distributions written here (not <random>'s, whose algorithms differ between standard
/// libraries), so a campaign draws the same numbers on every machine.

#include <cmath>
#include <cstdint>
#include <numbers>

namespace icestab {

/// SplitMix64 step (Steele, Lea, Flood 2014): a bijective 64-bit mix.
inline std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// xoshiro256** 1.0 (Blackman, Vigna), seeded by SplitMix64 from one 64-bit seed.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    for (std::uint64_t& s : s_) {
      seed = SplitMix64(seed);
      s = seed;
    }
  }
  /// A stream for (seed, a, b): independent streams for each IC index and dimension.
  static Rng Stream(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
    return Rng(SplitMix64(SplitMix64(seed ^ 0x6A09E667F3BCC909ull) ^ SplitMix64(a) * 3 ^
                          SplitMix64(b + 0x3C6EF372FE94F82Bull)));
  }
  std::uint64_t Next() {
    const std::uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }
  /// Uniform in [0, 1) with 53 random bits.
  double Uniform01() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform01(); }
  /// Standard normal by the Box–Muller transform (one of the pair; deterministic).
  double Normal() {
    const double u1 = 1.0 - Uniform01();  // (0, 1]
    const double u2 = Uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  static std::uint64_t Rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

}  // namespace icestab
