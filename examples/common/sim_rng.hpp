// SPDX-License-Identifier: MIT
#pragma once
/// Random numbers for the simulator, identical on every standard library.
///
/// std::*_distribution output is implementation-defined, so the simulator draws raw 64-bit words
/// and turns them into uniforms (53-bit mantissa) and normals (Box-Muller) itself. Two sources:
/// - SplitMix64, a sequential stream (Steele, Lea, Flood, "Fast splittable pseudorandom number
///   generators", OOPSLA 2014), one per world item, seeded by counter_hash;
/// - counter_hash(seed, frame, ray, stream), a stateless counter-based generator: every ray's
///   noise depends only on its key, so renders are identical whatever the thread count or order.
#include <cmath>
#include <cstdint>

namespace fastlo::sim {

/// SplitMix64's finaliser: a bijective 64-bit mixer with full avalanche.
inline std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

inline constexpr std::uint64_t kGoldenGamma = 0x9e3779b97f4a7c15ULL;

/// Uniform double in [0, 1) from the top 53 bits of a word.
inline double unit_from_bits(std::uint64_t bits) {
  return static_cast<double>(bits >> 11) * 0x1.0p-53;
}

/// Standard normal from two words (Box-Muller; u1 in (0, 1] so the log is finite).
inline double normal_from_bits(std::uint64_t a, std::uint64_t b) {
  const double u1 = 1.0 - unit_from_bits(a);
  const double u2 = unit_from_bits(b);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

/// Counter-based hash of a key: chained mixing, so (seed, frame, ray, stream) tuples that differ
/// in any field give unrelated words.
inline std::uint64_t counter_hash(std::uint64_t seed, std::uint64_t frame, std::uint64_t ray,
                                  std::uint64_t stream) {
  std::uint64_t h = mix64(seed + kGoldenGamma);
  h = mix64(h ^ (frame + 2 * kGoldenGamma));
  h = mix64(h ^ (ray + 3 * kGoldenGamma));
  return mix64(h ^ (stream + 4 * kGoldenGamma));
}

/// Sequential generator for world building.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    state_ += kGoldenGamma;
    return mix64(state_);
  }
  /// Uniform in [0, 1).
  double uniform() { return unit_from_bits(next()); }
  /// Uniform in [a, b).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// True with probability p.
  bool chance(double p) { return uniform() < p; }
  /// Integer in [lo, hi] (inclusive); the modulo bias is below 2^-32 for small ranges.
  int integer(int lo, int hi) {
    const std::uint64_t span = static_cast<std::uint64_t>(hi - lo) + 1;
    return lo + static_cast<int>(next() % span);
  }
  double normal() {
    const std::uint64_t a = next();
    return normal_from_bits(a, next());
  }

 private:
  std::uint64_t state_;
};

}  // namespace fastlo::sim
