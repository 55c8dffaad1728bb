// SPDX-License-Identifier: MIT
#include <fastlo/core/lie.hpp>
#include <fastlo/io/trajectory.hpp>

#include "io_helpers.hpp"
#include "test_data.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace fastlo;
using fastlo_test::require_io_error;
using fastlo_test::write_bytes;

namespace {

/// Random poses, with a few doubles that round-trip badly through fixed precision.
std::vector<SE3d> random_poses(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<SE3d> out;
  for (std::size_t i = 0; i < n; ++i) {
    Vec6d xi;
    for (int k = 0; k < 6; ++k) xi[k] = g(rng) * (k < 3 ? 300.0 : 1.0);
    out.push_back(se3::exp(xi));
  }
  out[0].translation() = Vec3d(0.1, 1.0 / 3.0, -0.0);
  out[1].translation() = Vec3d(1e-300, 5e-324, 1.7976931348623157e308);
  return out;
}

void check_bits_equal(const SE3d& a, const SE3d& b) {
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      CHECK(a.matrix()(r, c) == b.matrix()(r, c));
      CHECK(std::signbit(a.matrix()(r, c)) == std::signbit(b.matrix()(r, c)));
    }
}

}  // namespace

TEST_CASE("KITTI ground-truth poses: counts and exact values", "[io][trajectory]") {
  FASTLO_REQUIRE_DATA(dir, "kitti/gt_poses");
  // From the data README (and `wc -l`).
  const std::size_t counts[] = {4541, 1101, 4661, 801, 271, 2761, 1101, 1101, 4071, 1591, 1201};
  for (int s = 0; s <= 10; ++s) {
    const std::string name = (s < 10 ? "0" : "") + std::to_string(s) + ".txt";
    INFO(name);
    CHECK(io::read_kitti_poses(dir / name).size() == counts[s]);
  }
  const auto p = io::read_kitti_poses(dir / "00.txt");
  // Line 2 of 00.txt: 9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04
  // 9.999992e-01 -1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 9.999971e-01 8.586941e-01
  CHECK(p[1].matrix()(0, 0) == 9.999978e-01);
  CHECK(p[1].matrix()(0, 1) == 5.272628e-04);
  CHECK(p[1].translation() == Vec3d(-4.690294e-02, -2.839928e-02, 8.586941e-01));
  CHECK(p[1].matrix()(2, 2) == 9.999971e-01);
  CHECK(p[1].matrix().row(3) == Eigen::RowVector4d(0, 0, 0, 1));
  CHECK(p[0].translation().z() == -4.440892e-16);
}

TEST_CASE("KITTI poses: write/read round trip is exact", "[io][trajectory]") {
  const auto dir = fastlo_test::tmp_dir("io_traj_kitti");
  const auto poses = random_poses(200, 1);
  io::write_kitti_poses(dir / "p.txt", poses);
  const auto back = io::read_kitti_poses(dir / "p.txt");
  REQUIRE(back.size() == poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) check_bits_equal(back[i], poses[i]);

  std::vector<io::IndexedPose> indexed;
  for (std::size_t i = 0; i < poses.size(); ++i)
    indexed.push_back({static_cast<long>(i * 7) - 3, poses[i]});
  io::write_kitti_indexed_poses(dir / "i.txt", indexed);
  const auto iback = io::read_kitti_indexed_poses(dir / "i.txt");
  REQUIRE(iback.size() == indexed.size());
  for (std::size_t i = 0; i < indexed.size(); ++i) {
    CHECK(iback[i].index == indexed[i].index);
    check_bits_equal(iback[i].pose, indexed[i].pose);
  }
}

TEST_CASE("TUM: write/read round trip", "[io][trajectory]") {
  const auto dir = fastlo_test::tmp_dir("io_traj_tum");
  const auto poses = random_poses(200, 2);
  std::vector<io::StampedPose> stamped;
  for (std::size_t i = 0; i < poses.size(); ++i)
    stamped.push_back({1635236489.369082 + 0.1 * static_cast<double>(i), poses[i]});
  io::write_tum(dir / "t.txt", stamped);
  const auto back = io::read_tum(dir / "t.txt");
  REQUIRE(back.size() == stamped.size());
  for (std::size_t i = 0; i < stamped.size(); ++i) {
    // Stamp and translation are stored as they are: exact. The rotation goes through a
    // quaternion and back, which is exact only to rounding.
    CHECK(back[i].stamp == stamped[i].stamp);
    CHECK(back[i].pose.translation() == stamped[i].pose.translation());
    CHECK((back[i].pose.linear() - stamped[i].pose.linear()).norm() < 2e-15);
  }
}

TEST_CASE("TUM: comments, exact values, quaternion order", "[io][trajectory]") {
  const auto t = io::parse_tum(
      "# timestamp tx ty tz qx qy qz qw\n"
      "1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\n"
      "\n"
      "1305031102.211214 1 2 3 0 0 0.7071067811865476 0.7071067811865476\n",
      "tum");
  REQUIRE(t.size() == 2);
  CHECK(t[0].stamp == 1305031102.175304);
  CHECK(t[0].pose.translation() == Vec3d(1.3405, 0.6266, 1.6575));
  const Eigen::Quaterniond q0(-0.3248, 0.6574, 0.6126, -0.2949);
  CHECK((t[0].pose.linear() - q0.normalized().toRotationMatrix()).norm() < 1e-15);
  // 90 degrees about z.
  CHECK((t[1].pose.linear() * Vec3d::UnitX() - Vec3d::UnitY()).norm() < 1e-15);
  require_io_error([&] { io::parse_tum("1 0 0 0 0 0 0 0\n", "zq"); }, "zq",
                   {"line 1", "quaternion has zero (or non-finite) norm"});
  require_io_error([&] { io::parse_tum("1 0 0 0 1e200 1e200 0 0\n", "big"); }, "big",
                   {"line 1", "non-finite) norm"});
  require_io_error([&] { io::parse_tum("# c\n1 2 3 4 5 6 7\n", "short"); }, "short",
                   {"line 2", "expected 8 numbers", "found 7"});
}

TEST_CASE("Trajectory files: bad lines and missing files throw IoError", "[io][trajectory]") {
  const auto dir = fastlo_test::tmp_dir("io_traj_bad");
  const std::string good = "1 0 0 0 0 1 0 0 0 0 1 0\n";
  const auto eleven = write_bytes(dir / "eleven.txt", good + good + "1 0 0 0 0 1 0 0 0 0 1\n");
  require_io_error([&] { io::read_kitti_poses(eleven); }, eleven,
                   {"line 3", "expected 12 numbers", "found 11"});
  const auto thirteen = write_bytes(dir / "thirteen.txt", good + "1 0 0 0 0 1 0 0 0 0 1 0 9\n");
  require_io_error([&] { io::read_kitti_poses(thirteen); }, thirteen, {"line 2", "found 13"});
  const auto word = write_bytes(dir / "word.txt", "1 0 0 0 0 1 0 0 0 0 1 zero\n");
  require_io_error([&] { io::read_kitti_poses(word); }, word, {"line 1", "'zero' is not a number"});
  require_io_error([&] { io::parse_kitti_poses("1 0 0 0 0 1 0 0 0 0 1 inf\n", "inf"); }, "inf",
                   {"line 1", "value 12 is not finite"});
  require_io_error([&] { io::parse_kitti_indexed_poses("2.5 " + good, "idx"); }, "idx",
                   {"line 1", "frame index is not an integer"});
  require_io_error([&] { io::parse_kitti_indexed_poses(good, "idx12"); }, "idx12",
                   {"expected 13 numbers", "found 12"});
  const auto missing = dir / "missing.txt";
  require_io_error([&] { io::read_kitti_poses(missing); }, missing, {"no such file"});
  require_io_error([&] { io::read_tum(missing); }, missing, {"no such file"});
  require_io_error([&] { io::read_kitti_indexed_poses(missing); }, missing, {"no such file"});
  require_io_error([&] { io::write_kitti_poses(dir / "no/such/dir/p.txt", {}); },
                   dir / "no/such/dir/p.txt", {"cannot open for writing"});

  // Empty and comment-only files are empty trajectories; CRLF and "+" signs are fine.
  CHECK(io::read_kitti_poses(write_bytes(dir / "empty.txt", "")).empty());
  CHECK(io::read_tum(write_bytes(dir / "comments.txt", "# nothing\n\n  \n")).empty());
  const auto crlf = io::parse_kitti_poses("1 0 0 +5 0 1 0 0 0 0 1 0\r\n\r\n", "crlf");
  REQUIRE(crlf.size() == 1);
  CHECK(crlf[0].translation().x() == 5.0);
  const auto idx = io::parse_kitti_indexed_poses("000042 " + good + "7.0 " + good, "i");
  REQUIRE(idx.size() == 2);
  CHECK(idx[0].index == 42);
  CHECK(idx[1].index == 7);
}
