// SPDX-License-Identifier: MIT
#include <fastlo/io/kitti.hpp>

#include "io_helpers.hpp"
#include "test_data.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace fastlo;
using fastlo_test::require_io_error;
using fastlo_test::write_bytes;

namespace {

struct ScanFacts {
  const char* file;
  std::size_t points;
  float first[4];
  float last[4];
};

// Counted and decoded straight from the files (size / 16; float32 little-endian at offset 0 and
// size - 16) with Python's struct module, independently of the reader under test.
const ScanFacts kReal6[] = {
    {"000000.bin", 124668, {52.89794f, 0.022989739f, 1.9979945f, 0.08f},
     {4.0923753f, -1.5071962f, -1.8955611f, 0.0f}},
    {"000001.bin", 124605, {52.305943f, 0.022989707f, 1.9779946f, 0.0f},
     {3.863128f, -1.4142324f, -1.7805853f, 0.0f}},
    {"000002.bin", 124478, {52.575943f, 0.02298984f, 1.9869945f, 0.0f},
     {3.8445337f, -1.4203051f, -1.7736268f, 0.0f}},
    {"000003.bin", 124167, {69.86689f, 0.5877604f, 2.57187f, 0.0f},
     {3.8571146f, -1.4114213f, -1.7776905f, 0.05f}},
    {"000004.bin", 123969, {69.12951f, 0.25589645f, 2.5469437f, 0.0f},
     {3.8671293f, -1.4155133f, -1.7827417f, 0.0f}},
    {"000005.bin", 123924, {67.9763f, 0.3578561f, 2.5079217f, 0.0f},
     {3.8533237f, -1.4165986f, -1.7767899f, 0.0f}},
};

void check_point(const PointXYZI& p, const float (&v)[4]) {
  CHECK(p.x == v[0]);
  CHECK(p.y == v[1]);
  CHECK(p.z == v[2]);
  CHECK(p.intensity == v[3]);
}

std::string floats_as_bytes(const float* v, std::size_t n) {
  std::string s(n * 4, '\0');
  std::memcpy(s.data(), v, s.size());
  return s;
}
std::string floats_as_bytes(std::initializer_list<float> v) {
  return floats_as_bytes(v.begin(), v.size());
}
std::string floats_as_bytes(const std::vector<float>& v) {
  return floats_as_bytes(v.data(), v.size());
}

}  // namespace

TEST_CASE("KITTI real scans: exact counts, first and last points", "[io][kitti]") {
  FASTLO_REQUIRE_DATA(dir, "kitti/real6/velodyne");
  for (const ScanFacts& f : kReal6) {
    INFO(f.file);
    io::ReadStats stats;
    const auto pts = io::read_kitti_bin(dir / f.file, {}, &stats);
    REQUIRE(pts.size() == f.points);
    CHECK(stats.points_in_file == f.points);
    CHECK(stats.dropped_nonfinite == 0);
    check_point(pts.front(), f.first);
    check_point(pts.back(), f.last);
  }
}

TEST_CASE("KITTI: appending overload reuses capacity and matches the buffer parser",
          "[io][kitti]") {
  FASTLO_REQUIRE_DATA(dir, "kitti/real6/velodyne");
  std::vector<PointXYZI> buf;
  io::read_kitti_bin(dir / "000000.bin", buf);
  io::read_kitti_bin(dir / "000001.bin", buf);
  REQUIRE(buf.size() == 124668u + 124605u);
  check_point(buf[124668], kReal6[1].first);
  const PointXYZI* storage = buf.data();
  buf.clear();
  io::read_kitti_bin(dir / "000002.bin", buf);
  CHECK(buf.data() == storage);  // no reallocation: a smaller scan fits the old capacity
  CHECK(buf.size() == 124478u);

  const auto bytes = io::detail::FileBytes::read(dir / "000002.bin");
  const auto parsed = io::parse_kitti_bin(bytes.view(), "scan");
  REQUIRE(parsed.size() == buf.size());
  CHECK(std::memcmp(parsed.data(), buf.data(), buf.size() * sizeof(PointXYZI)) == 0);

  const auto xyz = io::read_kitti_bin<PointXYZ>(dir / "000000.bin");
  const auto eig = io::read_kitti_bin<Eigen::Vector3f>(dir / "000000.bin");
  REQUIRE(xyz.size() == 124668u);
  REQUIRE(eig.size() == 124668u);
  CHECK(xyz.back().z == kReal6[0].last[2]);
  CHECK(eig.front() == Eigen::Vector3f(kReal6[0].first[0], kReal6[0].first[1], kReal6[0].first[2]));
}

TEST_CASE("KITTI vertical correction matches the KISS-ICP rotation", "[io][kitti]") {
  const auto dir = fastlo_test::tmp_dir("io_kitti_vc");
  const std::vector<PointXYZI> in = {{10.f, 0.f, 0.f, 1.f},  {3.f, -4.f, 1.5f, 2.f},
                                     {-20.f, 7.f, -2.f, 0.f}, {0.f, 0.f, 5.f, 3.f},
                                     {0.5f, 0.25f, -0.1f, 0.f}};
  io::write_kitti_bin(dir / "s.bin", in);
  io::ReadOptions opt;
  opt.vertical_correction_deg = 0.205;
  const auto out = io::read_kitti_bin(dir / "s.bin", opt);
  REQUIRE(out.size() == in.size());
  const double angle = 0.205 * M_PI / 180.0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const Vec3d p(in[i].x, in[i].y, in[i].z);
    const Vec3d q(out[i].x, out[i].y, out[i].z);
    CHECK(out[i].intensity == in[i].intensity);
    const Vec3d axis = p.cross(Vec3d::UnitZ());
    if (axis.norm() == 0.0) {  // on the z axis: no horizontal direction, left alone
      CHECK(q == p);
      continue;
    }
    // KISS-ICP (and CT-ICP): AngleAxis(0.205 deg, (p x e_z).normalized()) * p.
    const Vec3d ref = Eigen::AngleAxisd(angle, axis.normalized()) * p;
    CHECK((q - ref).norm() < 2e-6 * p.norm());
    CHECK(q.norm() == Approx(p.norm()).epsilon(1e-6));
    const double elev_in = std::atan2(p.z(), p.head<2>().norm());
    const double elev_out = std::atan2(q.z(), q.head<2>().norm());
    CHECK(elev_out - elev_in == Approx(angle).margin(1e-6));
    CHECK(std::atan2(q.y(), q.x()) == Approx(std::atan2(p.y(), p.x())).margin(1e-6));
  }
  // A finite point near FLT_MAX would leave float range when rotated: dropped and counted
  // (found by fuzz_kitti_bin).
  const float big = 3.4e38f;
  const auto edge = write_bytes(dir / "edge.bin", floats_as_bytes({big, big, big, 0, 1, 2, 3, 4}));
  io::ReadStats st;
  const auto kept = io::read_kitti_bin(edge, opt, &st);
  REQUIRE(kept.size() == 1);
  CHECK(st.points_in_file == 2);
  CHECK(st.dropped_nonfinite == 1);
  CHECK(io::read_kitti_bin(edge).size() == 2);
  // The same among eight or more points (the vector paths): the others are kept, in order.
  std::vector<float> many;
  for (int i = 0; i < 11; ++i) {
    const float v = i == 5 ? big : static_cast<float>(i + 1);
    many.insert(many.end(), {v, v, v, static_cast<float>(i)});
  }
  const auto edge8 = write_bytes(dir / "edge8.bin", floats_as_bytes(many));
  const auto kept8 = io::read_kitti_bin(edge8, opt, &st);
  REQUIRE(kept8.size() == 10);
  CHECK(st.dropped_nonfinite == 1);
  CHECK(kept8[4].intensity == 4.0f);
  CHECK(kept8[5].intensity == 6.0f);
  const auto kept8t = io::read_kitti_bin<PointXYZIT>(edge8, opt);
  REQUIRE(kept8t.size() == 10);
  CHECK(kept8t[5].z == kept8[5].z);
  // Off by default: bit-for-bit what was stored.
  const auto raw = io::read_kitti_bin(dir / "s.bin");
  for (std::size_t i = 0; i < in.size(); ++i) CHECK(raw[i].z == in[i].z);
}

TEST_CASE("KITTI vertical correction: the block path and the point path give the same bits",
          "[io][kitti]") {
  // An all-finite scan is corrected eight points at a time with AVX2 (VerticalCorrection::
  // apply8: on PointXYZI records directly, for other point types on coordinate arrays); one
  // with a non-finite record goes through the compacting loop, a point at a time (apply). The
  // points they share must come out identical, whatever the build's SIMD.
  const auto dir = fastlo_test::tmp_dir("io_kitti_vc_paths");
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u(-80.f, 80.f);
  std::vector<PointXYZI> in(1003);  // not a multiple of 4 or of the block: the scalar tails too
  for (std::size_t i = 0; i < in.size(); ++i) {
    in[i] = {u(rng), u(rng), 0.05f * u(rng), static_cast<float>(i)};
    if (i % 97 == 0) in[i].x = in[i].y = 0.0f;            // on the z axis: kept as it is
    if (i % 89 == 0) in[i].x = 1e-30f, in[i].y = -2e-30f;  // h tiny but not zero
  }
  io::write_kitti_bin(dir / "finite.bin", in);
  std::vector<PointXYZI> with_nan = in;
  with_nan.insert(with_nan.begin() + 500,
                  PointXYZI{std::numeric_limits<float>::quiet_NaN(), 0.f, 0.f, 0.f});
  io::write_kitti_bin(dir / "nan.bin", with_nan);
  io::ReadOptions opt;
  opt.vertical_correction_deg = 0.205;
  const auto a = io::read_kitti_bin(dir / "finite.bin", opt);
  const auto b = io::read_kitti_bin(dir / "nan.bin", opt);
  REQUIRE(a.size() == in.size());
  REQUIRE(b.size() == in.size());
  std::size_t moved = 0, differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    differ += std::memcmp(&a[i], &b[i], sizeof(PointXYZI)) != 0;
    moved += a[i].z != in[i].z;
  }
  CHECK(differ == 0);
  CHECK(moved > 900);  // the correction did run on both
  // PointXYZI records are corrected eight at a time in place of the coordinate-array blocks
  // another point type goes through: the same bits.
  const auto c = io::read_kitti_bin<PointXYZIT>(dir / "finite.bin", opt);
  REQUIRE(c.size() == in.size());
  std::size_t differ_type = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    differ_type += std::memcmp(&a[i], &c[i], 3 * sizeof(float)) != 0 ||
                   c[i].intensity != in[i].intensity;
  CHECK(differ_type == 0);
  CHECK(a[97].z == in[97].z);
  CHECK(a[97].x == 0.0f);
}

TEST_CASE("KITTI: write/read round trip is exact", "[io][kitti]") {
  const auto dir = fastlo_test::tmp_dir("io_kitti_rt");
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-120.f, 120.f);
  std::vector<PointXYZI> pts(10000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng), u(rng)};
  pts[0] = {-0.0f, std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::max(),
            std::numeric_limits<float>::lowest()};
  io::write_kitti_bin(dir / "rt.bin", pts);
  CHECK(std::filesystem::file_size(dir / "rt.bin") == pts.size() * 16);
  const auto back = io::read_kitti_bin(dir / "rt.bin");
  REQUIRE(back.size() == pts.size());
  CHECK(std::memcmp(back.data(), pts.data(), pts.size() * sizeof(PointXYZI)) == 0);
  CHECK(std::signbit(back[0].x));

  // A point type without intensity writes 0 there.
  io::write_kitti_bin(dir / "xyz.bin", std::vector<PointXYZ>{{1.f, 2.f, 3.f}});
  const auto one = io::read_kitti_bin(dir / "xyz.bin");
  REQUIRE(one.size() == 1);
  CHECK(one[0].x == 1.f);
  CHECK(one[0].intensity == 0.f);

  io::write_kitti_bin(dir / "empty.bin", std::vector<PointXYZI>{});
  io::ReadStats st{7, 7};
  CHECK(io::read_kitti_bin(dir / "empty.bin", {}, &st).empty());
  CHECK(st.points_in_file == 0);
  CHECK(st.dropped_nonfinite == 0);
  // From memory too (a pipe's bytes), with and without the correction: an empty buffer's null
  // data is never passed on (found by fuzz_kitti_bin under UBSan).
  io::ReadOptions vc;
  vc.vertical_correction_deg = 0.205;
  CHECK(io::parse_kitti_bin<PointXYZI>(std::string_view{}, "empty", {}).empty());
  CHECK(io::parse_kitti_bin<PointXYZI>(std::string_view{}, "empty", vc).empty());
  CHECK(io::parse_kitti_bin<PointXYZIT>(std::string_view{}, "empty", vc).empty());
}

TEST_CASE("KITTI: NaN and Inf points are dropped and counted", "[io][kitti]") {
  const auto dir = fastlo_test::tmp_dir("io_kitti_nan");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const auto p = write_bytes(dir / "nan.bin", floats_as_bytes({1, 2, 3, 4,      nan, 0, 0, 0,
                                                                5, 6, 7, 8,      0, -inf, 0, 0,
                                                                0, 0, 0, nan,    9, 10, 11, 12}));
  for (int reuse = 0; reuse < 2; ++reuse) {
    io::ReadStats st;
    std::vector<PointXYZI> pts;
    if (reuse) io::read_kitti_bin(p, pts, {}, &st);
    else pts = io::parse_kitti_bin(io::detail::FileBytes::read(p).view(), p.string(), {}, &st);
    REQUIRE(pts.size() == 3);
    CHECK(st.points_in_file == 6);
    CHECK(st.dropped_nonfinite == 3);
    CHECK(pts[0].x == 1.f);
    CHECK(pts[1].intensity == 8.f);
    CHECK(pts[2].z == 11.f);
  }
}

TEST_CASE("KITTI: bad files throw IoError naming the file and the problem", "[io][kitti]") {
  const auto dir = fastlo_test::tmp_dir("io_kitti_bad");
  const auto odd = write_bytes(dir / "odd.bin", std::string(33, '\0'));
  require_io_error([&] { io::read_kitti_bin(odd); }, odd,
                   {"33 bytes", "not a multiple of 16"});
  require_io_error([&] { io::parse_kitti_bin(std::string(17, 'x'), "buf"); }, "buf",
                   {"17 bytes"});
  const auto missing = dir / "missing.bin";
  require_io_error([&] { io::read_kitti_bin(missing); }, missing, {"no such file"});
  require_io_error([&] { io::read_kitti_bin(dir); }, dir, {"is a directory"});
  const auto big = write_bytes(dir / "big.bin", std::string(16 * 10, '\0'));
  io::ReadOptions opt;
  opt.max_points = 9;
  require_io_error([&] { io::read_kitti_bin(big, opt); }, big, {"10 points", "max_points (9)"});
}

TEST_CASE("KITTI calib: Tr from odometry, object and raw calibration files", "[io][kitti]") {
  const auto dir = fastlo_test::tmp_dir("io_kitti_calib");
  // Laid out like an odometry calib.txt (values made up, in its notation).
  const auto odo = write_bytes(dir / "calib.txt",
                               "P0: 7.0e+02 0 6.0e+02 0 0 7.0e+02 1.8e+02 0 0 0 1 0\n"
                               "P1: 7.0e+02 0 6.0e+02 -3.8e+02 0 7.0e+02 1.8e+02 0 0 0 1 0\n"
                               "Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 "
                               "-1.2e-02 -7.2e-03 8.0e-03 -9.999413164504e-01 -5.4e-02 "
                               "9.999738645903e-01 4.8e-04 -7.2e-03 -2.921968648686e-01\n");
  const SE3d tr = io::read_kitti_calib(odo);
  CHECK(tr.matrix()(0, 0) == 4.276802385584e-04);
  CHECK(tr.matrix()(0, 1) == -9.999672484946e-01);
  CHECK(tr.translation().x() == -1.2e-02);
  CHECK(tr.matrix()(1, 2) == -9.999413164504e-01);
  CHECK(tr.translation().z() == -2.921968648686e-01);
  CHECK(tr.matrix().row(3) == Eigen::RowVector4d(0, 0, 0, 1));

  const SE3d obj = io::parse_kitti_calib(
      "P2: 1 2 3 4 5 6 7 8 9 10 11 12\r\nTr_velo_to_cam: 1 0 0 0.5 0 1 0 -0.25 0 0 1 2\r\n",
      "object");
  CHECK(obj.translation() == Vec3d(0.5, -0.25, 2));

  const SE3d raw = io::parse_kitti_calib(
      "calib_time: 15-Mar-2012 11:37:16\nR: 0 -1 0 0 0 -1 1 0 0\nT: -0.004 -0.076 -0.27\n"
      "delta_f: 0 0\n",
      "raw");
  CHECK(raw.linear() == (Mat3d() << 0, -1, 0, 0, 0, -1, 1, 0, 0).finished());
  CHECK(raw.translation() == Vec3d(-0.004, -0.076, -0.27));

  const auto nokey = write_bytes(dir / "nokey.txt", "P0: 1 2 3 4 5 6 7 8 9 10 11 12\n");
  require_io_error([&] { io::read_kitti_calib(nokey); }, nokey, {"no 'Tr:'"});
  const auto shortline = write_bytes(dir / "short.txt", "P0: 1\nTr: 1 2 3 4 5 6 7 8 9 10 11\n");
  require_io_error([&] { io::read_kitti_calib(shortline); }, shortline,
                   {"line 2", "needs 12 numbers, found 11"});
  require_io_error([&] { io::parse_kitti_calib("Tr: 1 2 3 4 5 6 7 8 9 10 11 x\n", "b"); }, "b",
                   {"line 1", "'x' is not a number"});
  require_io_error([&] { io::read_kitti_calib(dir / "none.txt"); }, dir / "none.txt",
                   {"no such file"});
}

TEST_CASE("KITTI times.txt", "[io][kitti]") {
  const auto dir = fastlo_test::tmp_dir("io_kitti_times");
  const auto p = write_bytes(dir / "times.txt", "0.000000e+00\n1.037359e-01\n\n2.073381e-01\n");
  CHECK(io::read_times(p) == std::vector<double>{0.0, 1.037359e-01, 2.073381e-01});
  CHECK(io::read_times(write_bytes(dir / "empty.txt", "")).empty());
  const auto bad = write_bytes(dir / "bad.txt", "0.0\n0.1 0.2\n");
  require_io_error([&] { io::read_times(bad); }, bad, {"line 2", "found 2"});
  require_io_error([&] { io::parse_times("0.0\nnan\n", "t"); }, "t", {"line 2", "not finite"});
  require_io_error([&] { io::read_times(dir / "none.txt"); }, dir / "none.txt", {"no such file"});
}
