// SPDX-License-Identifier: MIT
// Umeyama alignment, ATE and RPE.
#include <fastlo/core/lie.hpp>
#include <fastlo/eval/ate.hpp>

#include <fastlo/io/trajectory.hpp>

#include <catch2/catch.hpp>
#include <test_data.hpp>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using fastlo::Mat3d;
using fastlo::SE3d;
using fastlo::Vec3d;
using fastlo::Vec6d;

/// KITTI pose files through the library's reader (tested in io_trajectory.cpp).
std::vector<SE3d> read_kitti(const std::filesystem::path& p) { return fastlo::io::read_kitti_poses(p); }

/// A synthetic 3-D trajectory (a climbing, weaving loop) with orthonormal rotations.
std::vector<SE3d> synthetic(std::size_t n) {
  std::vector<SE3d> v;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = 0.01 * static_cast<double>(i);
    Vec6d xi;
    xi << 30.0 * std::cos(t), 20.0 * std::sin(2.0 * t), 0.5 * t, 0.05 * std::sin(t),
        0.03 * std::cos(3 * t), t;
    SE3d T = fastlo::se3::exp(xi);
    T.translation() = Vec3d(30.0 * std::cos(t), 20.0 * std::sin(2.0 * t), 0.5 * t);
    v.push_back(T);
  }
  return v;
}

SE3d known_transform() {
  Vec6d xi;
  xi << 12.0, -3.5, 40.0, 0.3, -1.1, 2.4;
  return fastlo::se3::exp(xi);
}

}  // namespace

TEST_CASE("ATE: an SE(3)-moved trajectory aligns back exactly", "[eval][ate]") {
  const auto gt = synthetic(2000);
  const SE3d A = known_transform();
  std::vector<SE3d> est;
  for (const SE3d& T : gt) est.push_back(A * T);  // the estimate lives in another world frame

  const auto r = fastlo::eval::ate(gt, est, fastlo::eval::Alignment::kSE3);
  CHECK(r.count == 2000);
  CHECK(r.rmse < 1e-9);
  CHECK(r.max < 1e-9);
  CHECK(r.alignment.scale == 1.0);
  // The alignment is A^-1.
  const SE3d back = r.alignment.T * A;
  CHECK((back.linear() - Mat3d::Identity()).norm() < 1e-12);
  CHECK(back.translation().norm() < 1e-9);

  // Without alignment the error is large and exactly the displacement A makes.
  const auto none = fastlo::eval::ate(gt, est, fastlo::eval::Alignment::kNone);
  CHECK(none.rmse > 10.0);
  const auto aligned = fastlo::eval::apply_alignment(r.alignment, est[123]);
  CHECK((aligned.matrix() - gt[123].matrix()).norm() < 1e-9);
}

TEST_CASE("ATE: a Sim(3)-moved trajectory aligns back exactly", "[eval][ate]") {
  const auto gt = synthetic(1500);
  const SE3d A = known_transform();
  const double s = 0.37;  // monocular-style scale
  std::vector<SE3d> est;
  for (const SE3d& T : gt) {
    SE3d P = A * T;
    P.translation() = s * (A.linear() * T.translation()) + A.translation();
    est.push_back(P);
  }
  const auto sim = fastlo::eval::ate(gt, est, fastlo::eval::Alignment::kSim3);
  CHECK(sim.rmse < 1e-9);
  CHECK(sim.alignment.scale == Approx(1.0 / s).epsilon(1e-12));
  // SE(3) alone cannot absorb the scale.
  const auto rigid = fastlo::eval::ate(gt, est, fastlo::eval::Alignment::kSE3);
  CHECK(rigid.rmse > 1.0);
}

TEST_CASE("ATE: planar trajectory (rank-2 spread) is aligned uniquely", "[eval][ate]") {
  // A flat circle: Umeyama's sign rule must still give a proper rotation and zero error.
  std::vector<SE3d> gt;
  for (int i = 0; i < 360; ++i) {
    SE3d T = SE3d::Identity();
    const double a = i * 3.14159265358979323846 / 180.0;
    T.translation() = Vec3d(50.0 * std::cos(a), 50.0 * std::sin(a), 0.0);
    gt.push_back(T);
  }
  const SE3d A = known_transform();
  std::vector<SE3d> est;
  for (const SE3d& T : gt) est.push_back(A * T);
  const auto r = fastlo::eval::ate(gt, est);
  CHECK(r.rmse < 1e-9);
  CHECK(r.alignment.T.linear().determinant() == Approx(1.0).epsilon(1e-12));
}

TEST_CASE("ATE: noisy positions give an ATE at the noise level", "[eval][ate]") {
  FASTLO_REQUIRE_DATA(p, "kitti/gt_poses/00.txt");
  const auto gt = read_kitti(p);
  REQUIRE(gt.size() == 4541);
  const SE3d A = known_transform();
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0.0, 0.05);  // 5 cm per axis
  std::vector<SE3d> est;
  for (const SE3d& T : gt) {
    SE3d P = A * T;
    P.translation() += Vec3d(noise(rng), noise(rng), noise(rng));
    est.push_back(P);
  }
  const auto r = fastlo::eval::ate(gt, est);
  // E|n|^2 = 3 sigma^2; 4541 samples put the RMSE within ~1.5 % (1 sigma) of sigma sqrt(3);
  // aligning 6 DOF removes a negligible 6 / (3 * 4541) of the variance.
  const double expected = 0.05 * std::sqrt(3.0);
  CHECK(r.rmse == Approx(expected).epsilon(0.05));
  // The mean of a Maxwell-distributed norm is sigma sqrt(8 / pi).
  CHECK(r.mean == Approx(0.05 * std::sqrt(8.0 / 3.14159265358979323846)).epsilon(0.05));
  CHECK(r.median < r.max);
  CHECK(r.median > 0.0);
  // The alignment is still A^-1 to about sigma / sqrt(n) in translation.
  const SE3d back = r.alignment.T * A;
  CHECK(back.translation().norm() < 0.02);
  CHECK(fastlo::se3::angle(back) < 1e-4);
}

TEST_CASE("RPE: a constant per-frame motion error is recovered exactly", "[eval][rpe]") {
  const auto gt = synthetic(800);
  Vec6d xi;
  xi << 0.01, -0.02, 0.005, 0.001, 0.002, -0.0015;
  const SE3d D = fastlo::se3::exp(xi);
  std::vector<SE3d> est{gt[0]};
  for (std::size_t i = 1; i < gt.size(); ++i) {
    est.push_back(est.back() * (fastlo::se3::inverse(gt[i - 1]) * gt[i]) * D);
  }
  // E = (G_i^-1 G_i+1)^-1 (P_i^-1 P_i+1) = D for every i.
  const auto r = fastlo::eval::rpe(gt, est);
  CHECK(r.count == 799);
  CHECK(r.delta == 1);
  CHECK(r.trans_rmse_m == Approx(D.translation().norm()).epsilon(1e-9));
  CHECK(r.rot_rmse_deg ==
        Approx(fastlo::se3::angle(D) * 180.0 / 3.14159265358979323846).epsilon(1e-6));

  // Identical trajectories: zero.
  const auto z = fastlo::eval::rpe(gt, gt, 5);
  CHECK(z.count == 795);
  CHECK(z.trans_rmse_m < 1e-12);
  CHECK(z.rot_rmse_deg < 1e-9);

  // Scale: a Sim(3)-scaled copy has a translation RPE unless the scale is undone.
  std::vector<SE3d> scaled = gt;
  for (auto& T : scaled) T.translation() *= 2.0;
  CHECK(fastlo::eval::rpe(gt, scaled).trans_rmse_m > 1e-3);
  CHECK(fastlo::eval::rpe(gt, scaled, 1, 0.5).trans_rmse_m < 1e-12);
}

TEST_CASE("RPE: gaps remove only the offsets they break", "[eval][rpe]") {
  const auto gt = synthetic(100);
  std::vector<long> idx;
  std::vector<SE3d> est;
  for (long i = 0; i < 100; ++i) {
    if (i % 7 == 6) continue;
    idx.push_back(i);
    est.push_back(gt[static_cast<std::size_t>(i)]);
  }
  const auto pairs = fastlo::eval::match_by_index(gt, idx, est);
  // Offsets (i, i+1) with both present: 99 minus those touching one of the 14 dropped frames
  // (6, 13, ..., 97: each kills two offsets).
  CHECK(fastlo::eval::rpe(pairs).count == 99 - 2 * 14);
  // Offsets (i, i+7), i <= 92: the dropped frames are 7 apart, so i is dropped exactly when
  // i + 7 is (13 starts: 6, ..., 90).
  CHECK(fastlo::eval::rpe(pairs, 7).count == 93 - 13);
}

TEST_CASE("ATE/RPE: argument errors", "[eval][ate]") {
  const auto gt = synthetic(10);
  std::vector<SE3d> short_est(gt.begin(), gt.begin() + 9);
  CHECK_THROWS_AS(fastlo::eval::ate(gt, short_est), std::invalid_argument);
  CHECK_THROWS_AS(fastlo::eval::rpe(gt, short_est), std::invalid_argument);
  CHECK_THROWS_AS(fastlo::eval::rpe(gt, gt, 0), std::invalid_argument);
  CHECK_THROWS_AS(fastlo::eval::ate(fastlo::eval::PosePairs{}), std::invalid_argument);
  CHECK_THROWS_AS(fastlo::eval::umeyama({}, {}, false), std::invalid_argument);
  // Sim(3) of identical points has no scale.
  const std::vector<Vec3d> same(5, Vec3d(1, 2, 3));
  CHECK_THROWS_AS(fastlo::eval::umeyama(same, same, true), std::invalid_argument);
  // A single pair: a pure translation.
  const auto one = fastlo::eval::umeyama({Vec3d(1, 2, 3)}, {Vec3d(4, 6, 8)}, false);
  CHECK((one.T.translation() - Vec3d(3, 4, 5)).norm() < 1e-15);
}
