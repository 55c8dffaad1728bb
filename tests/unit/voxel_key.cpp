// SPDX-License-Identifier: MIT
#include <fastlo/core/voxel_key.hpp>

#include <catch2/catch.hpp>

#include <limits>
#include <unordered_set>

using namespace fastlo;

TEST_CASE("voxel keys floor, not truncate", "[voxel_key]") {
  const double inv = 1.0 / 0.5;
  CHECK(voxel_key(Eigen::Vector3d(-0.1, 0.1, 0.49), inv) == VoxelKey{-1, 0, 0});
  CHECK(voxel_key(Eigen::Vector3d(-0.5, -0.50001, 0.5), inv) == VoxelKey{-1, -2, 1});
  CHECK(voxel_key(Eigen::Vector3f(3.2f, -7.9f, 0.0f), inv) == VoxelKey{6, -16, 0});
}

TEST_CASE("pack/unpack round trip over the full range", "[voxel_key]") {
  for (std::int32_t v : {kKeyMin, kKeyMin + 1, -1, 0, 1, 12345, kKeyMax - 1, kKeyMax}) {
    const VoxelKey k{v, -v - 1 >= kKeyMin ? -v - 1 : v, v / 2};
    REQUIRE(key_in_range(k));
    CHECK(unpack_key(pack_key(k)) == k);
  }
  CHECK(pack_key({0, 0, 1}) == 1u);
  CHECK(pack_key({0, 1, 0}) == (1u << 21));
  CHECK(pack_key({0, 0, -1}) == ((1u << 21) - 1));
}

TEST_CASE("pack rejects keys outside the range with a message", "[voxel_key]") {
  CHECK_THROWS_WITH(pack_key({kKeyMax + 1, 0, 0}), Catch::Contains("outside the 21-bit range"));
  CHECK_THROWS_AS(pack_key({0, kKeyMin - 1, 0}), std::out_of_range);
  // A 1e7 m coordinate at 0.5 m voxels and NaN both map outside.
  CHECK_FALSE(key_in_range(voxel_key(Eigen::Vector3d(1e7, 0, 0), 2.0)));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(key_in_range(voxel_key(Eigen::Vector3d(nan, 0, 0), 2.0)));
  CHECK_FALSE(scaled_coord_in_range(nan));
  CHECK(scaled_coord_in_range(-1048576.0));
  CHECK_FALSE(scaled_coord_in_range(1048576.0));
}

TEST_CASE("hash spreads a street-like block of keys over low bits", "[voxel_key]") {
  // 64 x 64 x 4 keys (z barely varies): the low 12 bits of the hash should hit most buckets.
  std::unordered_set<std::size_t> buckets;
  VoxelKeyHash h;
  for (int x = 0; x < 64; ++x)
    for (int y = 0; y < 64; ++y)
      for (int z = 0; z < 4; ++z) buckets.insert(h({x, y, z}) & 4095u);
  CHECK(buckets.size() > 3500);  // 16384 keys into 4096 buckets: nearly all used
}
