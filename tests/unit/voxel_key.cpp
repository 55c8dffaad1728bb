// SPDX-License-Identifier: MIT
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/voxel_keys.hpp>
#include <fastlo/point/types.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <unordered_set>
#include <vector>

using namespace fastlo;

TEST_CASE("voxel keys floor, not truncate", "[voxel_key]") {
  const double inv = 1.0 / 0.5;
  CHECK(voxel_key(Eigen::Vector3d(-0.1, 0.1, 0.49), inv) == VoxelKey{-1, 0, 0});
  CHECK(voxel_key(Eigen::Vector3d(-0.5, -0.50001, 0.5), inv) == VoxelKey{-1, -2, 1});
  CHECK(voxel_key(Eigen::Vector3f(3.2f, -7.9f, 0.0f), inv) == VoxelKey{6, -16, 0});
}

TEST_CASE("FloorDivider is floor division, negative keys and int32 extremes included",
          "[voxel_key]") {
  // The reference: integer division, corrected towards minus infinity.
  auto floor_div = [](std::int64_t a, std::int64_t b) {
    const std::int64_t q = a / b;
    return (a % b != 0 && a < 0) ? q - 1 : q;
  };
  std::mt19937 rng(4242);
  std::uniform_int_distribution<std::int32_t> any(std::numeric_limits<std::int32_t>::min(),
                                                  std::numeric_limits<std::int32_t>::max());
  for (std::int32_t b : {1, 2, 3, 5, 7, 16, 49, 64, 1000, 65536}) {
    const FloorDivider div(b);
    INFO("b = " << b);
    // Every a near zero and near the multiples of b (where a rounding error would show), the
    // extremes, and random ones.
    for (std::int32_t a = -5 * b - 3; a <= 5 * b + 3; ++a) REQUIRE(div(a) == floor_div(a, b));
    for (std::int32_t a : {std::numeric_limits<std::int32_t>::min(),
                           std::numeric_limits<std::int32_t>::min() + 1, kKeyMin, kKeyMin - 1,
                           kKeyMax, kKeyMax + 1, std::numeric_limits<std::int32_t>::max() - 1,
                           std::numeric_limits<std::int32_t>::max()})
      REQUIRE(div(a) == floor_div(a, b));
    for (int i = 0; i < 100000; ++i) {
      const std::int32_t a = any(rng);
      REQUIRE(div(a) == floor_div(a, b));
      const std::int32_t m = static_cast<std::int32_t>(a / b * b);  // a multiple of b
      REQUIRE(div(m) == floor_div(m, b));
      if (m > std::numeric_limits<std::int32_t>::min()) REQUIRE(div(m - 1) == floor_div(m - 1, b));
    }
  }
  CHECK(FloorDivider(3)(-1) == -1);
  CHECK(FloorDivider(3)(-3) == -1);
  CHECK(FloorDivider(3)(-4) == -2);
  CHECK(FloorDivider(3)(2) == 0);
  CHECK(FloorDivider(49)(49) == 1);  // 49 * (1.0 / 49) rounds below 1: why the + 1/2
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

namespace {

// The batch key's definition, from the checked primitives: finite, squared range in
// [rmin2, rmax2], every floor(c * inv) in the key range, then pack_key.
template <class P>
std::uint64_t reference_key(const P& p, double inv, double rmin2, double rmax2) {
  const double x = point::x(p), y = point::y(p), z = point::z(p);
  const double r2 = x * x + y * y + z * z;
  if (!(r2 >= rmin2 && r2 <= rmax2)) return kNoVoxelKey;
  const double sx = std::floor(x * inv), sy = std::floor(y * inv), sz = std::floor(z * inv);
  if (!(scaled_coord_in_range(sx) && scaled_coord_in_range(sy) && scaled_coord_in_range(sz)))
    return kNoVoxelKey;
  return pack_key({static_cast<std::int32_t>(sx), static_cast<std::int32_t>(sy),
                   static_cast<std::int32_t>(sz)});
}

// Coordinates that probe every branch of the key: ordinary, on and just off voxel faces,
// signed zeros, the edges of the key range at 0.5 m voxels (+-524,288 m), beyond it, and
// non-finite values.
std::vector<float> hard_coordinates() {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<float> c = {0.0f, -0.0f, 0.5f, -0.5f, 1.0f, -1.0f, 0.25f, -0.25f, 1e-30f, -1e-30f,
                          524287.5f, 524288.0f, -524288.0f, -524288.5f, 1e7f, -1e7f, inf, -inf,
                          nan, std::numeric_limits<float>::denorm_min()};
  for (float v : {0.5f, -0.5f, 3.0f, -3.0f, 100.0f, -100.0f}) {
    c.push_back(std::nextafter(v, inf));
    c.push_back(std::nextafter(v, -inf));
  }
  return c;
}

template <class P>
void check_batch_keys(const std::vector<P>& pts, double inv, double rmin2, double rmax2) {
  std::vector<std::uint64_t> scalar(pts.size()), batch(pts.size());
  const std::size_t bad_scalar =
      detail::voxel_keys_scalar(pts.data(), pts.size(), inv, rmin2, rmax2, scalar.data());
  const std::size_t bad_batch =
      detail::voxel_keys(pts.data(), pts.size(), inv, rmin2, rmax2, batch.data());
  std::size_t bad_reference = 0, mismatches = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const std::uint64_t ref = reference_key(pts[i], inv, rmin2, rmax2);
    bad_reference += ref == kNoVoxelKey ? 1 : 0;
    if (scalar[i] != ref || batch[i] != ref) {
      ++mismatches;
      if (mismatches <= 5) {  // name the first few points that differ
        INFO("point " << i << " (" << point::x(pts[i]) << ", " << point::y(pts[i]) << ", "
                      << point::z(pts[i]) << "): reference " << ref << ", scalar " << scalar[i]
                      << ", batch " << batch[i]);
        CHECK(false);
      }
    }
  }
  CHECK(mismatches == 0);
  CHECK(bad_scalar == bad_reference);
  CHECK(bad_batch == bad_reference);
}

}  // namespace

TEST_CASE("batch voxel keys: the vector path gives the reference keys bit for bit",
          "[voxel_key]") {
  if (!detail::kVoxelKeysSimd)
    WARN("this build has no AVX2: detail::voxel_keys runs its scalar loop only");
  const std::vector<float> hard = hard_coordinates();
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> street(-150.0f, 150.0f);
  std::uniform_int_distribution<std::size_t> pick(0, hard.size() - 1);
  std::uniform_int_distribution<int> kind(0, 3);
  // 4,099 points (not a multiple of four: the scalar tail runs too), a quarter of their
  // coordinates taken from the hard list.
  std::vector<PointXYZI> pts(4099);
  for (PointXYZI& p : pts) {
    float* c[3] = {&p.x, &p.y, &p.z};
    for (float* v : c) *v = kind(rng) == 0 ? hard[pick(rng)] : street(rng);
    p.intensity = street(rng);
  }
  // Every hard coordinate on every axis at least once.
  for (std::size_t i = 0; i < hard.size(); ++i) {
    pts[3 * i] = PointXYZI{hard[i], 1.0f, 2.0f, 0.0f};
    pts[3 * i + 1] = PointXYZI{-3.0f, hard[i], 0.5f, 0.0f};
    pts[3 * i + 2] = PointXYZI{0.25f, 7.0f, hard[i], 0.0f};
  }
  // On the range limits exactly: r2 = 1 and r2 = 10000 are representable.
  pts[100] = PointXYZI{1.0f, 0.0f, 0.0f, 0.0f};
  pts[101] = PointXYZI{0.0f, -100.0f, 0.0f, 0.0f};
  SECTION("0.5 m voxels, range crop [1, 100] m") { check_batch_keys(pts, 2.0, 1.0, 1e4); }
  SECTION("0.5 m voxels, no crop") {
    check_batch_keys(pts, 2.0, 0.0, std::numeric_limits<double>::infinity());
  }
  SECTION("1.5 m voxels, crop [0, 1e9] m (VoxelDownsampler's default)") {
    check_batch_keys(pts, 1.0 / 1.5, 0.0, 1e18);
  }
  SECTION("a point type read through its traits (Eigen::Vector3d)") {
    std::vector<Eigen::Vector3d> v;
    for (const PointXYZI& p : pts) v.emplace_back(p.x, p.y, p.z);
    check_batch_keys(v, 2.0, 1.0, 1e4);
  }
  SECTION("1 m and 0.25 m voxels (edges 1 / 2^k: the float path), crop [1, 100] m") {
    check_batch_keys(pts, 1.0, 1.0, 1e4);
    check_batch_keys(pts, 4.0, 1.0, 1e4);
  }
  SECTION("odd crops: a subnormal lower bound, NaN bounds (the double path decides)") {
    check_batch_keys(pts, 2.0, 1e-40, 1e4);
    check_batch_keys(pts, 2.0, std::numeric_limits<double>::quiet_NaN(), 1e4);
    check_batch_keys(pts, 2.0, 1.0, std::numeric_limits<double>::quiet_NaN());
    check_batch_keys(pts, 2.0, 1e-30, 1e300);
  }
  SECTION("points on the crop spheres to a few ulp: decided in double, as the scalar loop") {
    std::mt19937 g(99);
    std::uniform_real_distribution<float> dir(-1.0f, 1.0f);
    std::uniform_int_distribution<int> ulps(-3, 3);
    std::vector<PointXYZI> shell;
    for (int i = 0; i < 40000; ++i) {
      Eigen::Vector3f d(dir(g), dir(g), dir(g));
      if (d.norm() < 1e-3f) continue;
      d.normalize();
      float r = i % 2 ? 100.0f : 1.0f;
      for (int u = ulps(g); u != 0; u += u > 0 ? -1 : 1)
        r = std::nextafter(r, u > 0 ? 1e9f : 0.0f);
      shell.push_back(PointXYZI{r * d.x(), r * d.y(), r * d.z(), 0.0f});
    }
    // Axis-aligned ones, where the float and double squares agree exactly.
    for (float r : {1.0f, 100.0f})
      for (float v : {std::nextafter(r, 0.0f), r, std::nextafter(r, 1e9f)})
        shell.push_back(PointXYZI{0.0f, 0.0f, -v, 0.0f});
    check_batch_keys(shell, 2.0, 1.0, 1e4);
    check_batch_keys(shell, 4.0, 1.0, 1e4);
    check_batch_keys(shell, 1.0 / 0.3, 1.0, 1e4);
  }
  SECTION("fewer than four points: the scalar tail alone") {
    std::vector<PointXYZI> few(pts.begin(), pts.begin() + 3);
    check_batch_keys(few, 2.0, 1.0, 1e4);
  }
}

TEST_CASE("run starts: the vector path finds every run of equal keys", "[voxel_key]") {
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> len(1, 9), pick(0, 4);
  for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{3}, std::size_t{4},
                        std::size_t{5}, std::size_t{8}, std::size_t{13}, std::size_t{8192}}) {
    // Runs of 1-9 equal keys; a fifth of the runs are "no voxel", and some runs repeat the
    // key of the run before the "no voxel" run (a start after a gap).
    std::vector<std::uint64_t> keys;
    std::uint64_t key = 100;
    while (keys.size() < n) {
      const int kind = pick(rng);
      const std::uint64_t k = kind == 0 ? kNoVoxelKey : kind == 1 ? key : ++key;
      for (int j = len(rng); j > 0 && keys.size() < n; --j) keys.push_back(k);
    }
    std::vector<std::uint32_t> expected;
    for (std::size_t i = 0; i < n; ++i)
      if (keys[i] != kNoVoxelKey && (i == 0 || keys[i] != keys[i - 1]))
        expected.push_back(static_cast<std::uint32_t>(i));
    std::vector<std::uint32_t> starts(n + 3, 0xdeadbeefu);
    const std::size_t m = detail::run_starts(keys.data(), n, starts.data());
    starts.resize(m);
    INFO("n = " << n);
    CHECK(starts == expected);
  }
}
