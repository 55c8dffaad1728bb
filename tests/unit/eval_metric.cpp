// SPDX-License-Identifier: MIT
// The KITTI odometry metric against the official devkit's numbers (../shared/data/README.md).
#include <fastlo/eval/kitti_metric.hpp>

#include <fastlo/io/trajectory.hpp>

#include <catch2/catch.hpp>
#include <test_data.hpp>

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using fastlo::SE3d;

/// KITTI pose files through the library's reader (tested in io_trajectory.cpp).
std::vector<SE3d> read_kitti(const std::filesystem::path& p) { return fastlo::io::read_kitti_poses(p); }

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

/// A straight line along x, 1 m per frame.
std::vector<SE3d> straight(std::size_t n, double step = 1.0) {
  std::vector<SE3d> v;
  for (std::size_t i = 0; i < n; ++i) {
    SE3d T = SE3d::Identity();
    T.translation().x() = step * static_cast<double>(i);
    v.push_back(T);
  }
  return v;
}

}  // namespace

TEST_CASE("KITTI metric matches the devkit on the published fixtures", "[eval][kitti]") {
  FASTLO_REQUIRE_DATA(gt09p, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(gt10p, "kitti/gt_poses/10.txt");
  FASTLO_REQUIRE_DATA(est09p, "kitti/metric_fixtures/est_09.txt");
  FASTLO_REQUIRE_DATA(est10p, "kitti/metric_fixtures/est_10.txt");
  const auto gt09 = read_kitti(gt09p), gt10 = read_kitti(gt10p);
  const auto est09 = read_kitti(est09p), est10 = read_kitti(est10p);
  REQUIRE(gt09.size() == 1591);
  REQUIRE(gt10.size() == 1201);
  REQUIRE(est09.size() == 1591);
  REQUIRE(est10.size() == 1201);

  const auto s09 = fastlo::eval::kitti_segment_errors(gt09, est09);
  const auto s10 = fastlo::eval::kitti_segment_errors(gt10, est10);
  CHECK(s09.size() == 958);
  CHECK(s10.size() == 464);

  const auto m09 = fastlo::eval::kitti_metric(s09);
  const auto m10 = fastlo::eval::kitti_metric(s10);
  CHECK(m09.segments == 958);
  // The brief's bound is 1e-4; with the devkit's float rounding per segment we land within
  // ~1e-9, so 1e-6 leaves room only for FMA contraction differences.
  CHECK(rel(m09.t_err_percent, 2.606842942) < 1e-6);
  CHECK(rel(m09.r_err_deg_per_100m, 0.287709457) < 1e-6);
  CHECK(rel(m10.t_err_percent, 2.293174120) < 1e-6);
  CHECK(rel(m10.r_err_deg_per_100m, 0.369345380) < 1e-6);

  // Double-precision segment errors: the same segments, means within 1e-4 (float acos near 1
  // quantises the devkit's angles; observed ~3e-5 relative on r_err).
  const auto d09 = fastlo::eval::kitti_metric(fastlo::eval::kitti_segment_errors(
      gt09, est09, fastlo::eval::kitti_lengths(), 10, fastlo::eval::KittiPrecision::kDouble));
  CHECK(d09.segments == 958);
  CHECK(rel(d09.t_err_percent, 2.606842942) < 1e-4);
  CHECK(rel(d09.r_err_deg_per_100m, 0.287709457) < 1e-4);
  CHECK(d09.r_err_deg_per_100m != m09.r_err_deg_per_100m);

  const auto pooled = fastlo::eval::kitti_metric_pooled({s09, s10});
  CHECK(pooled.segments == 1422);
  CHECK(rel(pooled.t_err_percent, 2.50449013) < 1e-4);
  CHECK(rel(pooled.r_err_rad_per_m, 5.48639655e-05) < 1e-4);
  // deg/100 m and rad/m are the same number in two units.
  CHECK(rel(pooled.r_err_deg_per_100m, pooled.r_err_rad_per_m * 100.0 * 180.0 / 3.14159265358979323846) < 1e-12);

  // Per-length rows: all eight lengths, counts add up, and their segment-weighted mean is the
  // pooled mean.
  REQUIRE(m09.per_length.size() == 8);
  std::size_t n = 0;
  double t = 0.0;
  for (std::size_t i = 0; i < 8; ++i) {
    CHECK(m09.per_length[i].length == Approx(100.0 * static_cast<double>(i + 1)));
    n += m09.per_length[i].segments;
    t += m09.per_length[i].t_err_percent * static_cast<double>(m09.per_length[i].segments);
  }
  CHECK(n == 958);
  CHECK(rel(t / 958.0, m09.t_err_percent) < 1e-12);

  // The convenience overload is the same computation.
  const auto direct = fastlo::eval::kitti_metric(gt10, est10);
  CHECK(direct.segments == 464);
  CHECK(direct.t_err_percent == m10.t_err_percent);
}

TEST_CASE("KITTI metric: ground truth against itself is zero with the devkit's counts",
          "[eval][kitti]") {
  const std::vector<std::pair<std::string, std::size_t>> seqs = {
      {"00", 3283}, {"01", 676}, {"02", 3453}, {"03", 184}, {"04", 43}, {"09", 958}, {"10", 464}};
  std::vector<std::vector<fastlo::eval::SegmentError>> first_five;
  for (const auto& [seq, count] : seqs) {
    FASTLO_REQUIRE_DATA(p, "kitti/gt_poses/" + seq + ".txt");
    const auto gt = read_kitti(p);
    const auto segs = fastlo::eval::kitti_segment_errors(gt, gt);
    const auto dsegs = fastlo::eval::kitti_segment_errors(gt, gt, fastlo::eval::kitti_lengths(),
                                                          10, fastlo::eval::KittiPrecision::kDouble);
    INFO("sequence " << seq);
    CHECK(segs.size() == count);
    CHECK(dsegs.size() == count);
    double tmax = 0.0, rmax = 0.0;
    for (const auto& s : segs) {
      tmax = std::max(tmax, s.t_err);
      rmax = std::max(rmax, s.r_err);
    }
    CHECK(tmax < 1e-12);
    CHECK(rmax == 0.0);  // float trace rounds to exactly 3
    double dtmax = 0.0, drmax = 0.0;
    for (const auto& s : dsegs) {
      dtmax = std::max(dtmax, s.t_err);
      drmax = std::max(drmax, s.r_err);
    }
    CHECK(dtmax < 1e-12);
    CHECK(drmax < 1e-9);  // acos of 1 - O(eps) is O(1e-8) rad, over >= 100 m
    if (seq <= "04") first_five.push_back(segs);
  }
  CHECK(fastlo::eval::kitti_metric_pooled(first_five).segments == 7639);
}

TEST_CASE("KITTI metric: segment end is the first frame strictly beyond the length",
          "[eval][kitti]") {
  // 150 frames 1 m apart: dist[100] == 100 exactly, so the 100 m segment from frame 0 must end at
  // frame 101 (strict >). Starts 0..40 fit (40 + 101 = 141 < 150), 50 does not.
  const auto gt = straight(150);
  const auto est = straight(150, 1.01);  // 1 % too long
  const auto segs = fastlo::eval::kitti_segment_errors(gt, est);
  REQUIRE(segs.size() == 5);
  for (std::size_t i = 0; i < segs.size(); ++i) {
    CHECK(segs[i].first_frame == 10 * i);
    CHECK(segs[i].last_frame == 10 * i + 101);
    CHECK(segs[i].length == 100.0);
    // |t_E| = 0.01 * 101 m over the nominal 100 m.
    CHECK(segs[i].t_err == Approx(0.0101).epsilon(1e-6));  // float, as the devkit
    CHECK(segs[i].r_err == 0.0);
  }
  const auto m = fastlo::eval::kitti_metric(segs);
  CHECK(m.t_err_percent == Approx(1.01).epsilon(1e-6));
  REQUIRE(m.per_length.size() == 1);
  CHECK(m.per_length[0].segments == 5);

  // Step 1 instead of 10: starts 0..48 (48 + 101 = 149).
  CHECK(fastlo::eval::kitti_segment_errors(gt, est, {100.0}, 1).size() == 49);
}

TEST_CASE("KITTI metric: a constant yaw rate error gives the expected r_err", "[eval][kitti]") {
  // The estimate turns by an extra 1e-4 rad per frame about the vertical axis (camera y), while
  // staying on the same positions: over any segment the rotation error is (last - first) * 1e-4.
  const std::size_t n = 400;
  auto gt = straight(n);
  std::vector<SE3d> est = gt;
  for (std::size_t i = 0; i < n; ++i) {
    est[i].linear() = Eigen::AngleAxisd(1e-4 * static_cast<double>(i), fastlo::Vec3d::UnitY())
                          .toRotationMatrix();
  }
  const auto segs = fastlo::eval::kitti_segment_errors(gt, est, {100.0, 200.0}, 10,
                                                       fastlo::eval::KittiPrecision::kDouble);
  REQUIRE(!segs.empty());
  for (const auto& s : segs) {
    const double angle = 1e-4 * static_cast<double>(s.last_frame - s.first_frame);
    CHECK(s.r_err * s.length == Approx(angle).epsilon(1e-6));
  }
  // The devkit's float acos resolves ~3.5e-4 rad near zero: ~1e-2 rad is within a few %.
  const auto fsegs = fastlo::eval::kitti_segment_errors(gt, est, {100.0, 200.0});
  REQUIRE(fsegs.size() == segs.size());
  for (std::size_t i = 0; i < segs.size(); ++i) {
    CHECK(fsegs[i].r_err == Approx(segs[i].r_err).epsilon(0.05));
  }
}

TEST_CASE("KITTI metric: short-horizon lengths follow the same rule", "[eval][kitti]") {
  FASTLO_REQUIRE_DATA(gtp, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(estp, "kitti/metric_fixtures/est_09.txt");
  const auto gt = read_kitti(gtp), est = read_kitti(estp);
  const auto lengths = fastlo::eval::short_horizon_lengths();
  REQUIRE(lengths.size() == 8);
  CHECK(lengths.front() == 10.0);
  CHECK(lengths.back() == 80.0);
  const auto segs = fastlo::eval::kitti_segment_errors(gt, est, lengths);
  // Every start frame 0, 10, ... has all 8 short lengths except near the end.
  CHECK(segs.size() > 8 * 150);
  CHECK(segs.size() <= 8 * 160);
  // Independent check of the end-frame rule with double distances (float rounding can only move
  // a boundary by ~1e-4 m at these path lengths).
  std::vector<double> d(gt.size(), 0.0);
  for (std::size_t i = 1; i < gt.size(); ++i) {
    d[i] = d[i - 1] + (gt[i].translation() - gt[i - 1].translation()).norm();
  }
  for (const auto& s : segs) {
    CHECK(s.first_frame % 10 == 0);
    CHECK(d[s.last_frame] - d[s.first_frame] > s.length - 1e-3);
    CHECK(d[s.last_frame - 1] - d[s.first_frame] <= s.length + 1e-3);
  }
  const auto m = fastlo::eval::kitti_metric(segs);
  CHECK(m.per_length.size() == 8);
  CHECK(std::isfinite(m.t_err_percent));
}

TEST_CASE("KITTI metric: argument errors and empty input", "[eval][kitti]") {
  const auto gt = straight(50), est = straight(49);
  CHECK_THROWS_AS(fastlo::eval::kitti_segment_errors(gt, est), std::invalid_argument);
  try {
    (void)fastlo::eval::kitti_segment_errors(gt, est);
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("50") != std::string::npos);
    CHECK(std::string(e.what()).find("49") != std::string::npos);
  }
  CHECK_THROWS_AS(fastlo::eval::kitti_segment_errors(gt, gt, {100.0}, 0), std::invalid_argument);
  CHECK_THROWS_AS(fastlo::eval::kitti_segment_errors(gt, gt, {-1.0}), std::invalid_argument);

  // Too short for any 100 m segment: no segments, NaN means.
  const auto segs = fastlo::eval::kitti_segment_errors(gt, gt);
  CHECK(segs.empty());
  const auto m = fastlo::eval::kitti_metric(segs);
  CHECK(m.segments == 0);
  CHECK(std::isnan(m.t_err_percent));
  CHECK(m.per_length.empty());
  CHECK(fastlo::eval::kitti_segment_errors(std::vector<SE3d>{}, std::vector<SE3d>{}).empty());
}

TEST_CASE("KITTI metric: float distances reproduce the devkit's accumulation", "[eval][kitti]") {
  // 0.1 m steps: float accumulation drifts from the exact value, and must equal a plain float sum.
  const auto gt = straight(2001, 0.1);
  const auto d = fastlo::eval::kitti_trajectory_distances(gt);
  REQUIRE(d.size() == 2001);
  float acc = 0.0f;
  for (std::size_t i = 1; i < gt.size(); ++i) {
    const float dx = static_cast<float>(gt[i - 1].translation().x() - gt[i].translation().x());
    acc = acc + std::sqrt(dx * dx);
    REQUIRE(d[i] == acc);
  }
  CHECK(std::abs(static_cast<double>(d.back()) - 200.0) < 1e-2);
}
