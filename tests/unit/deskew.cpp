// SPDX-License-Identifier: MIT
// Deskew primitives: the sweep interpolator, the change from one deskew motion to another, and
// the bound on how far that change moves a point.
#include <fastlo/core/lie.hpp>
#include <fastlo/preprocess/deskew.hpp>
#include <fastlo/preprocess/voxel_downsample.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

using namespace fastlo;

namespace {

SE3d motion(double vx, double vy, double yaw_deg, double roll_deg) {
  Vec6d xi;
  xi << vx, vy, 0.02, roll_deg * M_PI / 180.0, 0.0, yaw_deg * M_PI / 180.0;
  return se3::exp(xi);
}

/// Random points 1-60 m away and times in [-0.05, 0.05] s (a 10 Hz sweep about its middle).
void sweep(Cloud& pts, std::vector<double>& times, int n) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0), r(1.0, 60.0), t(-0.05, 0.05);
  for (int i = 0; i < n; ++i) {
    const Vec3d d = Vec3d(u(rng), u(rng), 0.3 * u(rng)).normalized() * r(rng);
    pts.push_back(d.cast<float>());
    times.push_back(t(rng));
  }
}

}  // namespace

TEST_CASE("deskew: re-deskewing with the change of motion equals deskewing with the new one",
          "[deskew]") {
  const SE3d a = motion(0.8, 0.0, 0.0, 0.0), b = motion(0.75, 0.05, -3.8, 0.2);
  Cloud raw;
  std::vector<double> times;
  sweep(raw, times, 2000);
  Cloud via_a = raw, direct = raw;
  preprocess::deskew(via_a, times, a, 0.1);
  preprocess::deskew(direct, times, b, 0.1);
  preprocess::SweepInterpolator change;
  REQUIRE(change.init_change(a, b, 0.1, -0.05, 0.05));
  double worst = 0.0, moved = 0.0;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const preprocess::SweepInterpolator::Affine M = change.at(times[i]);
    const Eigen::Vector3f p = M.leftCols<3>() * via_a[i] + M.col(3);
    worst = std::max(worst, double((p - direct[i]).norm()));
    moved = std::max(moved, double((via_a[i] - direct[i]).norm()));
  }
  INFO("largest difference " << worst << " m; the two deskews differ by up to " << moved << " m");
  CHECK(moved > 1.0);     // the change is not a no-op: 3.8 deg a frame at 60 m
  CHECK(worst < 2e-4);    // float and the 64-knot interpolation, nothing else
  // From no deskew (the identity) the change is the deskew itself.
  Cloud from_raw = raw;
  REQUIRE(change.init_change(SE3d::Identity(), b, 0.1, -0.05, 0.05));
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const preprocess::SweepInterpolator::Affine M = change.at(times[i]);
    from_raw[i] = M.leftCols<3>() * raw[i] + M.col(3);
  }
  for (std::size_t i = 0; i < raw.size(); ++i) REQUIRE((from_raw[i] - direct[i]).norm() < 2e-4);
  // Nothing to do for equal or non-finite motions.
  CHECK_FALSE(change.init_change(b, b, 0.1, -0.05, 0.05));
  SE3d bad = b;
  bad.translation().x() = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(change.init_change(a, bad, 0.1, -0.05, 0.05));
}

TEST_CASE("deskew: deskew_change bounds how far a point at the lever moves", "[deskew]") {
  // A yaw rate of 4 deg a frame against none: at the sweep's ends (+-0.05 s of 0.1 s) the
  // sensor is 2 deg off, so a point 10 m away moves 10 m * 2 deg = 0.349 m.
  const SE3d straight = motion(0.8, 0.0, 0.0, 0.0), turning = motion(0.8, 0.0, 4.0, 0.0);
  const double c = preprocess::deskew_change(straight, turning, 0.1, -0.05, 0.05, 10.0);
  const SE3d end = se3::exp(se3::log(turning) * 0.5) * se3::inverse(se3::exp(se3::log(straight) * 0.5));
  CHECK(c == Approx(end.translation().norm() + 10.0 * 2.0 * M_PI / 180.0).epsilon(1e-9));
  CHECK(c == Approx(0.349).margin(0.01));
  CHECK(preprocess::deskew_change(turning, turning, 0.1, -0.05, 0.05, 10.0) < 1e-12);
  // Symmetric in the two motions, and larger at the longer end of an uneven sweep.
  CHECK(preprocess::deskew_change(turning, straight, 0.1, -0.05, 0.05, 10.0) == Approx(c));
  CHECK(preprocess::deskew_change(straight, turning, 0.1, -0.02, 0.08, 10.0) > c);
  SE3d bad = turning;
  bad.linear()(0, 0) = std::numeric_limits<double>::infinity();
  CHECK(std::isinf(preprocess::deskew_change(straight, bad, 0.1, -0.05, 0.05, 10.0)));
}

TEST_CASE("deskew: the source voxel pass names each registered point's frame voxel",
          "[deskew][voxel]") {
  // Odometry moves the registered points by their frame voxel's time: the index the
  // downsampler reports must name, for every output point, the input point it is.
  Cloud in;
  std::vector<double> times;
  sweep(in, times, 5000);
  in.push_back(Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f));  // dropped
  in.push_back(in[17]);  // a repeat: its voxel's first point is in[17]
  preprocess::VoxelDownsampler ds;
  Cloud out;
  std::vector<std::uint32_t> index{99, 98};  // cleared by the call
  ds.apply(in, 1.5, out, preprocess::VoxelMode::kFirst, &index);
  REQUIRE(index.size() == out.size());
  REQUIRE(out.size() > 1000);
  REQUIRE(out.size() < in.size() - 2);
  for (std::size_t i = 0; i < out.size(); ++i) {
    REQUIRE(index[i] < in.size());
    REQUIRE(out[i] == in[index[i]]);
    if (i > 0) REQUIRE(index[i] > index[i - 1]);  // voxels in the order they were first hit
  }
  // The same output as without an index.
  Cloud plain;
  ds.apply(in, 1.5, plain);
  CHECK(plain == out);
}
