// SPDX-License-Identifier: MIT
#pragma once
/// Integer voxel keys, their 64-bit packing and a hash that mixes all bits.
///
/// A key is floor(p / voxel_size) per axis (floor, not truncation: -0.1 m lands in voxel -1).
/// Packing stores each axis in 21 bits, two's complement, so every axis must lie in
/// [kKeyMin, kKeyMax] = [-2^20, 2^20 - 1]; at 0.5 m voxels that is +-524 km around the origin.
#include <cmath>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

namespace fastlo {

inline constexpr std::int32_t kKeyBits = 21;
inline constexpr std::int32_t kKeyMin = -(1 << (kKeyBits - 1));
inline constexpr std::int32_t kKeyMax = (1 << (kKeyBits - 1)) - 1;
/// Never a packed key (packed keys use 3 * kKeyBits = 63 bits): the voxel passes' and tables'
/// marker for "no voxel" (an invalid point, an empty slot).
inline constexpr std::uint64_t kNoVoxelKey = ~std::uint64_t{0};

struct VoxelKey {
  std::int32_t x = 0, y = 0, z = 0;
  friend bool operator==(const VoxelKey& a, const VoxelKey& b) {
    return a.x == b.x && a.y == b.y && a.z == b.z;
  }
  friend bool operator!=(const VoxelKey& a, const VoxelKey& b) { return !(a == b); }
};

/// True when every axis of k fits the 21-bit packing.
inline bool key_in_range(const VoxelKey& k) {
  return k.x >= kKeyMin && k.x <= kKeyMax && k.y >= kKeyMin && k.y <= kKeyMax && k.z >= kKeyMin &&
         k.z <= kKeyMax;
}

/// True when coordinate c (already divided by the voxel size) gives an in-range key. Also false
/// for NaN and Inf.
inline bool scaled_coord_in_range(double c) {
  return c >= static_cast<double>(kKeyMin) && c < static_cast<double>(kKeyMax) + 1.0;
}

/// Key of point p for voxels of edge 1 / inv_size. The caller guarantees the range (see
/// scaled_coord_in_range); out-of-range input gives an unspecified key, never UB.
template <class Derived>
inline VoxelKey voxel_key(const Eigen::MatrixBase<Derived>& p, double inv_size) {
  auto f = [inv_size](double c) {
    const double s = std::floor(c * inv_size);
    if (!(s >= kKeyMin && s <= kKeyMax)) return kKeyMin - 1;  // outside: caught by key_in_range
    return static_cast<std::int32_t>(s);
  };
  return {f(static_cast<double>(p[0])), f(static_cast<double>(p[1])), f(static_cast<double>(p[2]))};
}

/// floor(a / b) for a divisor b >= 1 fixed up front (voxels per cell, per chunk), without an
/// integer division in the hot loops: floor((a + 1/2) / b) computed as (a + 1/2) * (1 / b) in
/// double. Exact for every int32 a: (a + 1/2) / b lies at least 1/(2b) from an integer, and the
/// two roundings move it by less than 2^31 / b * 2^-52.
class FloorDivider {
 public:
  explicit FloorDivider(std::int32_t b = 1) : inv_(1.0 / static_cast<double>(b)) {}
  std::int32_t operator()(std::int32_t a) const {
    return static_cast<std::int32_t>(std::floor((static_cast<double>(a) + 0.5) * inv_));
  }

 private:
  double inv_;
};

/// Pack an in-range key (no check; hot loops filter with scaled_coord_in_range first).
inline std::uint64_t pack_key_unchecked(std::int32_t x, std::int32_t y, std::int32_t z) {
  constexpr std::uint64_t m = (std::uint64_t{1} << kKeyBits) - 1;
  return ((static_cast<std::uint64_t>(static_cast<std::uint32_t>(x)) & m) << (2 * kKeyBits)) |
         ((static_cast<std::uint64_t>(static_cast<std::uint32_t>(y)) & m) << kKeyBits) |
         (static_cast<std::uint64_t>(static_cast<std::uint32_t>(z)) & m);
}

/// Pack a key into 63 bits (x high, z low). Throws std::out_of_range outside [kKeyMin, kKeyMax].
inline std::uint64_t pack_key(const VoxelKey& k) {
  if (!key_in_range(k)) {
    throw std::out_of_range("fastlo::pack_key: voxel key (" + std::to_string(k.x) + ", " +
                            std::to_string(k.y) + ", " + std::to_string(k.z) +
                            ") is outside the 21-bit range [-1048576, 1048575] per axis");
  }
  return pack_key_unchecked(k.x, k.y, k.z);
}

/// Inverse of pack_key.
inline VoxelKey unpack_key(std::uint64_t v) {
  constexpr std::uint64_t m = (std::uint64_t{1} << kKeyBits) - 1;
  auto sx = [](std::uint64_t u) {
    // sign-extend 21 bits
    const std::int64_t s = static_cast<std::int64_t>(u << (64 - kKeyBits)) >> (64 - kKeyBits);
    return static_cast<std::int32_t>(s);
  };
  return {sx((v >> (2 * kKeyBits)) & m), sx((v >> kKeyBits) & m), sx(v & m)};
}

/// splitmix64's finaliser: every input bit affects every output bit, so power-of-two bucket
/// tables see well-spread low bits even though z varies least in street scenes.
inline std::uint64_t mix64(std::uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}

/// Hash functor for packed keys (pack_key): mix64 of the key. The identity hash that
/// std::hash gives an integer would leave a power-of-two table with the low bits of z only.
struct PackedKeyHash {
  std::size_t operator()(std::uint64_t k) const noexcept {
    return static_cast<std::size_t>(mix64(k));
  }
};

/// Hash functor for VoxelKey (usable with std::unordered_map and tsl::robin_map).
struct VoxelKeyHash {
  std::size_t operator()(const VoxelKey& k) const noexcept {
    const std::uint64_t v = (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.x)) << 42) ^
                            (static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.y)) << 21) ^
                            static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.z));
    return static_cast<std::size_t>(mix64(v));
  }
};

}  // namespace fastlo
