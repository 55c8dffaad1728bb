// SPDX-License-Identifier: MIT
#include <fastlo/io/pcd.hpp>
#include <fastlo/io/ply.hpp>

#include "io_helpers.hpp"
#include "test_data.hpp"

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace fastlo;
using fastlo_test::require_io_error;
using fastlo_test::write_bytes;

namespace {

/// Appends v's bytes, most significant first when big.
template <class T>
void put(std::string& s, T v, bool big = false) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big != !io::detail::host_is_little_endian())
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
  s.append(b, sizeof(T));
}

std::vector<PointXYZIT> random_points(std::size_t n) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-150.f, 150.f);
  std::uniform_real_distribution<double> t(0.0, 0.1);
  std::vector<PointXYZIT> pts(n);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng), u(rng), 1635236489.0 + t(rng)};
  pts[0] = {-0.0f, std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::max(),
            1.17549435e-38f, 5e-324};
  pts[1] = {0.1f, 1.f / 3.f, -1e-30f, 255.f, -0.0};
  return pts;
}

void check_same(const std::vector<PointXYZIT>& a, const std::vector<PointXYZIT>& b) {
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    INFO("point " << i);
    CHECK(std::memcmp(&a[i].x, &b[i].x, 16) == 0);
    CHECK(std::memcmp(&a[i].time, &b[i].time, 8) == 0);
  }
}

const std::string kHead = "ply\nformat ascii 1.0\n";

}  // namespace

TEST_CASE("PLY real scans: exact counts, first and last points", "[io][ply]") {
  FASTLO_REQUIRE_DATA(dir, "pairs/small_gicp");
  io::ReadStats st;
  const auto src = io::read_ply<PointXYZI>(dir / "source.ply", {}, &st);
  REQUIRE(src.size() == 69792);
  CHECK(st.points_in_file == 69792);
  CHECK(st.dropped_nonfinite == 0);
  // Decoded from the file with Python's struct module (header ends at the "end_header\n").
  CHECK(src.front().x == 0.0040451093f);
  CHECK(src.front().y == 2.5751946f);
  CHECK(src.front().z == -1.5272174f);
  CHECK(src.front().intensity == 70.f);  // from scalar_intensity
  CHECK(src.back().x == -0.004093722f);
  CHECK(src.back().y == 1.8042507f);
  CHECK(src.back().z == 0.33993924f);
  CHECK(src.back().intensity == 36.f);
  const auto tgt = io::read_ply(dir / "target.ply");
  REQUIRE(tgt.size() == 69088);
  CHECK(tgt.front().x == 0.0031398917f);
  CHECK(tgt.back().z == 0.3628981f);
  CHECK(tgt.back().time == 0.0);  // no time field
}

TEST_CASE("PLY and PCD copies of the small_gicp / fast_gicp pair hold the same points",
          "[io][ply][pcd]") {
  FASTLO_REQUIRE_DATA(ply_dir, "pairs/small_gicp");
  FASTLO_REQUIRE_DATA(pcd_dir, "pairs/fast_gicp");
  // source.ply is 251371071.pcd and target.ply is 251370668.pcd: same points, same order, bit
  // for bit (x y z and intensity).
  const std::pair<const char*, const char*> pairs[] = {{"source.ply", "251371071.pcd"},
                                                       {"target.ply", "251370668.pcd"}};
  for (const auto& [ply, pcd] : pairs) {
    INFO(ply << " vs " << pcd);
    const auto a = io::read_ply<PointXYZI>(ply_dir / ply);
    const auto b = io::read_pcd<PointXYZI>(pcd_dir / pcd);
    REQUIRE(a.size() == b.size());
    CHECK(std::memcmp(a.data(), b.data(), a.size() * sizeof(PointXYZI)) == 0);
  }
}

TEST_CASE("PLY: binary and ascii round trips are exact", "[io][ply]") {
  const auto dir = fastlo_test::tmp_dir("io_ply_rt");
  const auto pts = random_points(5000);
  for (bool binary : {true, false}) {
    INFO((binary ? "binary" : "ascii"));
    const auto p = dir / (binary ? "b.ply" : "a.ply");
    io::write_ply(p, pts, binary);
    check_same(io::read_ply(p), pts);
  }
  // Only the fields the point type has are written.
  io::write_ply(dir / "xyz.ply", std::vector<PointXYZ>{{1.f, 2.f, 3.f}}, false);
  const auto text = io::detail::FileBytes::read(dir / "xyz.ply");
  CHECK_THAT(std::string(text.view()), !Catch::Contains("intensity") &&
                                           !Catch::Contains("timestamp") &&
                                           Catch::EndsWith("end_header\n1 2 3\n"));
  io::write_ply(dir / "empty.ply", std::vector<PointXYZIT>{});
  CHECK(io::read_ply(dir / "empty.ply").empty());
}

TEST_CASE("PLY: big-endian doubles, any property order, other elements", "[io][ply]") {
  const auto dir = fastlo_test::tmp_dir("io_ply_be");
  std::string s =
      "ply\r\nformat binary_big_endian 1.0\r\ncomment made by hand\r\n"
      "element camera 2\r\nproperty list uchar float params\r\nproperty short id\r\n"
      "element vertex 2\r\nproperty uchar reflectivity\r\nproperty double z\r\n"
      "property double y\r\nproperty list ushort int junk\r\nproperty double x\r\n"
      "property uint offset_time\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n";
  // Two camera records before the vertices: 3 params + id, then 0 params + id.
  put<std::uint8_t>(s, 3, true);
  for (float f : {1.f, 2.f, 3.f}) put(s, f, true);
  put<std::int16_t>(s, 7, true);
  put<std::uint8_t>(s, 0, true);
  put<std::int16_t>(s, 8, true);
  const double xs[2] = {-12.345678901234, 1e-3}, ys[2] = {0.5, 70.25}, zs[2] = {3.25, -1.0};
  for (int i = 0; i < 2; ++i) {
    put<std::uint8_t>(s, static_cast<std::uint8_t>(200 + i), true);
    put(s, zs[i], true);
    put(s, ys[i], true);
    put<std::uint16_t>(s, static_cast<std::uint16_t>(i), true);  // i junk ints
    for (int k = 0; k < i; ++k) put<std::int32_t>(s, -1, true);
    put(s, xs[i], true);
    put<std::uint32_t>(s, 50'000'000u * static_cast<std::uint32_t>(i + 1), true);
  }
  put<std::uint8_t>(s, 3, true);  // the face
  for (int k = 0; k < 3; ++k) put<std::int32_t>(s, k % 2, true);
  const auto p = write_bytes(dir / "be.ply", s);
  const auto pts = io::read_ply(p);
  REQUIRE(pts.size() == 2);
  for (int i = 0; i < 2; ++i) {
    CHECK(pts[i].x == static_cast<float>(xs[i]));
    CHECK(pts[i].y == static_cast<float>(ys[i]));
    CHECK(pts[i].z == static_cast<float>(zs[i]));
    CHECK(pts[i].intensity == 200.f + static_cast<float>(i));
    CHECK(pts[i].time == 0.05 * (i + 1));  // uint32 nanoseconds -> seconds
  }
}

TEST_CASE("PLY ascii: types, name preferences, faces after the vertices", "[io][ply]") {
  const auto pts = io::parse_ply<PointXYZIT>(
      kHead +
          "element vertex 3\nproperty float reflectivity\nproperty int16 x\nproperty float64 y\n"
          "property int8 z\nproperty float intensity\nproperty double timestamp\n"
          "property float t\n"
          "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
          "9 1 0.25 -3 0.5 100.125 7\n"
          "9 -2 1e2 4 0.75 +100.25 7\n"
          "9 3 -0 5\n   1.5 100.5 7\n"
          "3 0 1 2\n3 2 1 0\n",
      "ascii.ply");
  REQUIRE(pts.size() == 3);
  CHECK(pts[0].x == 1.f);
  CHECK(pts[1].y == 100.f);
  CHECK(pts[2].z == 5.f);
  CHECK(pts[0].intensity == 0.5f);  // "intensity" wins over "reflectivity"
  CHECK(pts[2].intensity == 1.5f);
  CHECK(pts[1].time == 100.25);  // "timestamp" wins over "t", seconds as a double
}

TEST_CASE("PLY: NaN and Inf points are dropped and counted", "[io][ply]") {
  io::ReadStats st;
  const auto pts = io::parse_ply(kHead +
                                     "element vertex 5\nproperty float x\nproperty float y\n"
                                     "property float z\nproperty float intensity\nend_header\n"
                                     "1 2 3 4\nnan 0 0 0\n0 inf 0 0\n0 0 0 -nan\n5 6 7 8\n",
                                 "nan.ply", {}, &st);
  REQUIRE(pts.size() == 2);
  CHECK(st.points_in_file == 5);
  CHECK(st.dropped_nonfinite == 3);
  CHECK(pts[1].x == 5.f);

  std::string b =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\n"
      "property double y\nproperty double z\nend_header\n";
  for (double v : {1.0, 2.0, 3.0, 1e300, 0.0, 0.0, 4.0, 5.0, 6.0}) put(b, v);  // 1e300: inf as float
  const auto bp = io::parse_ply<PointXYZ>(b, "b.ply", {}, &st);
  REQUIRE(bp.size() == 2);
  CHECK(st.dropped_nonfinite == 1);
  CHECK(bp[1].z == 6.f);
}

TEST_CASE("PLY: bad files throw IoError naming the file and the problem", "[io][ply]") {
  const auto dir = fastlo_test::tmp_dir("io_ply_bad");
  const std::string vtx = "property float x\nproperty float y\nproperty float z\n";

  std::string bin = "ply\nformat binary_little_endian 1.0\nelement vertex 5\n" + vtx +
                    "end_header\n";
  for (int i = 0; i < 4 * 3; ++i) put(bin, 1.f);  // 4 vertices of the 5 promised
  const auto shortbin = write_bytes(dir / "short_binary.ply", bin);
  require_io_error([&] { io::read_ply(shortbin); }, shortbin,
                   {"claims 5 vertices", "only 48 bytes follow the header"});

  const auto shortasc = write_bytes(dir / "short_ascii.ply", kHead + "element vertex 3\n" + vtx +
                                                                 "end_header\n1.0 2.0 3.0\n4 5 6\n");
  require_io_error([&] { io::read_ply(shortasc); }, shortasc,
                   {"ascii data ends early, after line 9", "vertex 2 (of 3) property 'x' is missing"});
  // Too few bytes for even one character and a separator per value: caught before parsing.
  const auto tinyasc = write_bytes(dir / "tiny_ascii.ply",
                                   kHead + "element vertex 3\n" + vtx + "end_header\n1 2 3\n4 5 6\n");
  require_io_error([&] { io::read_ply(tinyasc); }, tinyasc,
                   {"claims 3 vertices of at least 6 bytes", "only 12 bytes follow"});

  // 2^31 vertices in a tiny file: rejected before any allocation, by max_points or, when that
  // is lifted, by the file size.
  const auto huge = write_bytes(dir / "huge.ply", "ply\nformat binary_little_endian 1.0\n"
                                                  "element vertex 2147483648\n" +
                                                      vtx + "end_header\n0123456789ab");
  require_io_error([&] { io::read_ply(huge); }, huge,
                   {"2147483648 vertices", "max_points (20000000)"});
  io::ReadOptions unlimited;
  unlimited.max_points = std::numeric_limits<std::size_t>::max();
  require_io_error([&] { io::read_ply(huge, unlimited); }, huge,
                   {"2147483648 vertices", "only 12 bytes follow"});
  const auto huge_asc = write_bytes(
      dir / "huge_ascii.ply", kHead + "element vertex 18446744073709551615\n" + vtx +
                                  "end_header\n1 2 3\n");
  require_io_error([&] { io::read_ply(huge_asc, unlimited); }, huge_asc,
                   {"18446744073709551615 vertices", "bytes follow"});

  const auto badtype = write_bytes(dir / "type.ply", kHead + "element vertex 1\nproperty float x\n"
                                                             "property half y\nend_header\n");
  require_io_error([&] { io::read_ply(badtype); }, badtype,
                   {"header line 5", "property 'y' has unknown type 'half'"});
  require_io_error(
      [&] { io::parse_ply(kHead + "element face 1\nproperty list float int v\nend_header\n", "l"); },
      "l", {"list property 'v'", "count type 'float'"});

  const auto noxyz = write_bytes(dir / "noz.ply", kHead + "element vertex 1\nproperty float x\n"
                                                          "property float y\nend_header\n1 2\n");
  require_io_error([&] { io::read_ply(noxyz); }, noxyz, {"no 'z' property"});
  require_io_error([&] { io::parse_ply("PLY\n", "magic"); }, "magic", {"not a PLY file"});
  require_io_error([&] { io::parse_ply(kHead + "element vertex 1\n" + vtx, "eoh"); }, "eoh",
                   {"no 'end_header'"});
  require_io_error([&] { io::parse_ply("ply\nformat xml 1.0\nend_header\n", "fmt"); }, "fmt",
                   {"unknown format 'xml'"});
  require_io_error([&] { io::parse_ply("ply\nend_header\n", "nofmt"); }, "nofmt",
                   {"no 'format' line"});
  require_io_error([&] { io::parse_ply(kHead + "element face 0\nend_header\n", "nov"); }, "nov",
                   {"no 'vertex' element"});
  require_io_error(
      [&] { io::parse_ply(kHead + "element vertex 1\n" + vtx + "end_header\n1 x 3\n", "tok"); },
      "tok", {"line 8", "vertex 0 (of 1) property 'y'", "'x' is not a number"});
  require_io_error([&] { io::parse_ply(kHead + "bogus line\nend_header\n", "kw"); }, "kw",
                   {"header line 3", "unexpected 'bogus line'"});

  std::string lst = "ply\nformat binary_little_endian 1.0\nelement face 1\n"
                    "property list uint int v\nelement vertex 1\n" + vtx + "end_header\n";
  put<std::uint32_t>(lst, 1000000);
  const auto longlist = write_bytes(dir / "list.ply", lst + std::string(12, '\0'));
  require_io_error([&] { io::read_ply(longlist); }, longlist,
                   {"face 0 (of 1) property 'v'", "a list of 1000000 items does not fit"});
  require_io_error([&] { io::read_ply(dir / "missing.ply"); }, dir / "missing.ply",
                   {"no such file"});
}
