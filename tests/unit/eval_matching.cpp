// SPDX-License-Identifier: MIT
// Matching indexed and time-stamped estimates to ground truth, and the metrics on estimates with
// gaps (every 7th pose dropped), through files written in the indexed and TUM formats.
#include <fastlo/eval/ate.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/eval/matching.hpp>

#include <catch2/catch.hpp>
#include <test_data.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using fastlo::SE3d;
using fastlo::Vec3d;

// Local readers and writers, so this test does not depend on fastlo::io.
std::vector<std::vector<double>> read_rows(const std::filesystem::path& p, std::size_t cols) {
  std::ifstream in(p);
  REQUIRE(in.good());
  std::vector<std::vector<double>> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ss(line);
    std::vector<double> r(cols);
    for (auto& v : r) REQUIRE(static_cast<bool>(ss >> v));
    rows.push_back(r);
  }
  return rows;
}

SE3d from_rows(const double* v) {
  SE3d T = SE3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = v[4 * r + c];
  }
  return T;
}

std::vector<SE3d> read_kitti(const std::filesystem::path& p) {
  std::vector<SE3d> out;
  for (const auto& r : read_rows(p, 12)) out.push_back(from_rows(r.data()));
  return out;
}

struct Indexed {
  long index;
  SE3d pose;
};
struct Stamped {
  double stamp;
  SE3d pose;
};

std::vector<Indexed> read_indexed(const std::filesystem::path& p) {
  std::vector<Indexed> out;
  for (const auto& r : read_rows(p, 13)) {
    out.push_back({static_cast<long>(r[0]), from_rows(r.data() + 1)});
  }
  return out;
}

std::vector<Stamped> read_tum(const std::filesystem::path& p) {
  std::vector<Stamped> out;
  for (const auto& r : read_rows(p, 8)) {
    Eigen::Quaterniond q(r[7], r[4], r[5], r[6]);
    q.normalize();
    SE3d T = SE3d::Identity();
    T.linear() = q.toRotationMatrix();
    T.translation() = Vec3d(r[1], r[2], r[3]);
    out.push_back({r[0], T});
  }
  return out;
}

void write_indexed(const std::filesystem::path& p, const std::vector<Indexed>& v) {
  std::FILE* f = std::fopen(p.string().c_str(), "w");
  REQUIRE(f != nullptr);
  for (const auto& x : v) {
    std::fprintf(f, "%ld", x.index);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) std::fprintf(f, " %.17g", x.pose.matrix()(r, c));
    }
    std::fprintf(f, "\n");
  }
  std::fclose(f);
}

void write_tum(const std::filesystem::path& p, const std::vector<Stamped>& v) {
  std::FILE* f = std::fopen(p.string().c_str(), "w");
  REQUIRE(f != nullptr);
  for (const auto& x : v) {
    Eigen::Quaterniond q(Eigen::Matrix3d(x.pose.linear()));
    q.normalize();
    const Vec3d t = x.pose.translation();
    std::fprintf(f, "%.6f %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", x.stamp, t.x(), t.y(),
                 t.z(), q.x(), q.y(), q.z(), q.w());
  }
  std::fclose(f);
}

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

std::vector<SE3d> line_poses(std::size_t n) {
  std::vector<SE3d> v;
  for (std::size_t i = 0; i < n; ++i) {
    SE3d T = SE3d::Identity();
    T.translation().x() = static_cast<double>(i);
    v.push_back(T);
  }
  return v;
}

}  // namespace

TEST_CASE("match_by_index sorts, pairs and rejects foreign indices", "[eval][matching]") {
  const auto gt = line_poses(10);
  std::vector<Indexed> est = {{5, gt[5]}, {2, gt[2]}, {9, gt[9]}};
  const auto p = fastlo::eval::match_by_index(gt, est);
  REQUIRE(p.size() == 3);
  CHECK(p.gt_index == std::vector<std::size_t>{2, 5, 9});
  CHECK(p.est[1].translation().x() == 5.0);
  CHECK(p.gt[2].translation().x() == 9.0);

  est.push_back({10, gt[0]});
  CHECK_THROWS_AS(fastlo::eval::match_by_index(gt, est), std::invalid_argument);
  est.back() = {-1, gt[0]};
  CHECK_THROWS_AS(fastlo::eval::match_by_index(gt, est), std::invalid_argument);
  est.back() = {5, gt[0]};
  CHECK_THROWS_AS(fastlo::eval::match_by_index(gt, est), std::invalid_argument);
}

TEST_CASE("match_by_stamp: nearest within tolerance, monotone, one partner each",
          "[eval][matching]") {
  std::vector<Stamped> gt, est;
  for (int i = 0; i < 20; ++i) gt.push_back({100.0 + 0.1 * i, line_poses(20)[static_cast<std::size_t>(i)]});
  // Jitter of +-3 ms; frame 4 missing; frame 7 twice (the closer one wins); one stamp far away.
  for (int i = 0; i < 20; ++i) {
    if (i == 4) continue;
    const double jitter = (i % 2 == 0 ? 0.003 : -0.003);
    est.push_back({100.0 + 0.1 * i + jitter, gt[static_cast<std::size_t>(i)].pose});
    if (i == 7) est.push_back({100.0 + 0.1 * i + 0.001, gt[0].pose});
  }
  est.push_back({500.0, gt[0].pose});
  const auto p = fastlo::eval::match_by_stamp(gt, est, 0.01);
  REQUIRE(p.size() == 19);
  CHECK(p.unmatched == 2);  // the duplicate for frame 7 and the far stamp
  for (std::size_t k = 0; k < p.size(); ++k) {
    const std::size_t expect = k < 4 ? k : k + 1;
    CHECK(p.gt_index[k] == expect);
  }
  // Frame 7's partner is the +1 ms pose (which carries gt[0]'s pose).
  CHECK(p.est[6].translation().x() == 0.0);

  // A tolerance below the jitter matches nothing.
  CHECK(fastlo::eval::match_by_stamp(gt, est, 0.0005).empty());
  // Unsorted stamps are rejected.
  std::swap(est[0], est[1]);
  CHECK_THROWS_AS(fastlo::eval::match_by_stamp(gt, est, 0.01), std::invalid_argument);
}

TEST_CASE("Indexed and TUM estimates with every 7th pose dropped give the full-file metric",
          "[eval][matching][kitti]") {
  FASTLO_REQUIRE_DATA(gtp, "kitti/gt_poses/09.txt");
  FASTLO_REQUIRE_DATA(estp, "kitti/metric_fixtures/est_09.txt");
  const auto gt = read_kitti(gtp);
  const auto est = read_kitti(estp);
  REQUIRE(gt.size() == est.size());

  // Write the thinned estimate as indexed KITTI and as TUM (stamps 1000 + 0.1 i), the full GT as
  // TUM, read everything back.
  const auto dir = fastlo_test::tmp_dir("eval_matching");
  std::vector<Indexed> thin;
  std::vector<Stamped> thin_tum, gt_tum;
  for (std::size_t i = 0; i < est.size(); ++i) {
    const double stamp = 1000.0 + 0.1 * static_cast<double>(i);
    gt_tum.push_back({stamp, gt[i]});
    if (i % 7 == 6) continue;
    thin.push_back({static_cast<long>(i), est[i]});
    thin_tum.push_back({stamp, est[i]});
  }
  write_indexed(dir / "est_indexed.txt", thin);
  write_tum(dir / "est_tum.txt", thin_tum);
  write_tum(dir / "gt_tum.txt", gt_tum);
  const auto in_idx = read_indexed(dir / "est_indexed.txt");
  const auto in_tum = read_tum(dir / "est_tum.txt");
  const auto in_gt_tum = read_tum(dir / "gt_tum.txt");
  REQUIRE(in_idx.size() == thin.size());

  const auto full = fastlo::eval::kitti_segment_errors(gt, est);
  REQUIRE(full.size() == 958);
  // The segments whose start and end frames both survive.
  std::vector<fastlo::eval::SegmentError> kept;
  for (const auto& s : full) {
    if (s.first_frame % 7 != 6 && s.last_frame % 7 != 6) kept.push_back(s);
  }

  SECTION("indexed: exactly the surviving segments, bit for bit") {
    const auto pairs = fastlo::eval::match_by_index(gt, in_idx);
    REQUIRE(pairs.size() == thin.size());
    const auto segs = fastlo::eval::kitti_segment_errors(gt, pairs);
    REQUIRE(segs.size() == kept.size());
    for (std::size_t k = 0; k < segs.size(); ++k) {
      CHECK(segs[k].first_frame == kept[k].first_frame);
      CHECK(segs[k].last_frame == kept[k].last_frame);
      CHECK(segs[k].t_err == kept[k].t_err);  // %.17g round-trips doubles exactly
      CHECK(segs[k].r_err == kept[k].r_err);
    }
    // Against the full file: a random-like 70 % subset of the segments, so the means agree to
    // sampling error. Stated tolerance: 2 % relative (observed 0.76 % on t_err, 0.31 % on r_err).
    const auto m = fastlo::eval::kitti_metric(segs);
    const auto mf = fastlo::eval::kitti_metric(full);
    CHECK(m.segments == kept.size());
    CHECK(m.segments > 600);
    CHECK(rel(m.t_err_percent, mf.t_err_percent) < 0.02);
    CHECK(rel(m.r_err_deg_per_100m, mf.r_err_deg_per_100m) < 0.02);

    // ATE of the thinned estimate: the same alignment problem minus 1/7 of the points.
    const auto a = fastlo::eval::ate(pairs);
    const auto af = fastlo::eval::ate(gt, est);
    CHECK(a.count == thin.size());
    CHECK(rel(a.rmse, af.rmse) < 1e-3);  // observed 2.3e-4
    // RPE over 1 frame: only the offsets not touching a dropped frame, all of which are in the
    // full set, so the RMSE changes only by subset sampling (observed ~2 %).
    const auto r = fastlo::eval::rpe(pairs);
    const auto rf = fastlo::eval::rpe(gt, est);
    CHECK(r.count == rf.count - 2 * (est.size() / 7));
    CHECK(rel(r.trans_rmse_m, rf.trans_rmse_m) < 0.05);
    CHECK(rel(r.rot_rmse_deg, rf.rot_rmse_deg) < 0.05);
  }

  SECTION("TUM: the same pairs by time stamp, metric equal to the indexed one") {
    const auto pairs = fastlo::eval::match_by_stamp(in_gt_tum, in_tum, 0.02);
    REQUIRE(pairs.size() == thin.size());
    CHECK(pairs.unmatched == 0);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      REQUIRE(pairs.gt_index[k] == static_cast<std::size_t>(thin[k].index));
    }
    std::vector<SE3d> gt_from_tum;
    for (const auto& s : in_gt_tum) gt_from_tum.push_back(s.pose);
    const auto segs = fastlo::eval::kitti_segment_errors(gt_from_tum, pairs);
    REQUIRE(segs.size() == kept.size());
    const auto m = fastlo::eval::kitti_metric(segs);
    const auto mk = fastlo::eval::kitti_metric(kept);
    // TUM stores a unit quaternion, which re-orthonormalises KITTI's 7-digit GT rotations
    // (~1e-7 change) and passes the estimate through a quaternion (~1e-16). Stated tolerance:
    // 1e-6 relative on t_err (observed 2.7e-8) and 2e-4 on r_err (observed 3.7e-5; the devkit's
    // float acos quantises small angles, so tiny rotation changes move it more).
    CHECK(rel(m.t_err_percent, mk.t_err_percent) < 1e-6);
    CHECK(rel(m.r_err_deg_per_100m, mk.r_err_deg_per_100m) < 2e-4);
    const auto a = fastlo::eval::ate(pairs);
    const auto ak = fastlo::eval::ate(fastlo::eval::match_by_index(gt, in_idx));
    CHECK(rel(a.rmse, ak.rmse) < 1e-6);
  }
}

TEST_CASE("Segment errors from complete pairs equal the plain overload", "[eval][matching]") {
  std::vector<SE3d> gt, est;
  for (int i = 0; i < 400; ++i) {
    SE3d T = SE3d::Identity();
    T.linear() = Eigen::AngleAxisd(0.002 * i, Vec3d::UnitY()).toRotationMatrix();
    T.translation() = Vec3d(std::sin(0.01 * i) * 20.0, 0.0, 1.1 * i);
    gt.push_back(T);
    SE3d P = T;
    P.translation() *= 1.003;
    est.push_back(P);
  }
  const auto a = fastlo::eval::kitti_segment_errors(gt, est);
  const auto b = fastlo::eval::kitti_segment_errors(gt, fastlo::eval::pair_all(gt, est));
  REQUIRE(a.size() == b.size());
  REQUIRE(!a.empty());
  for (std::size_t i = 0; i < a.size(); ++i) {
    CHECK(a[i].first_frame == b[i].first_frame);
    CHECK(a[i].t_err == b[i].t_err);
    CHECK(a[i].r_err == b[i].r_err);
  }
  // A pair pointing outside the ground truth is rejected.
  auto bad = fastlo::eval::pair_all(gt, est);
  bad.gt_index.back() = 400;
  CHECK_THROWS_AS(fastlo::eval::kitti_segment_errors(gt, bad), std::invalid_argument);
}
