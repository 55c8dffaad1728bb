// SPDX-License-Identifier: MIT
#pragma once
/// Absolute and relative trajectory error (Sturm et al., "A Benchmark for the Evaluation of RGB-D
/// SLAM Systems", IROS 2012): ATE = RMSE of positions after a least-squares alignment of the
/// estimate onto the ground truth; RPE = RMSE of the relative-motion error over a fixed frame
/// offset, which needs no alignment. The alignment is Umeyama's closed form ("Least-squares
/// estimation of transformation parameters between two point patterns", PAMI 1991, eqs. 34-43),
/// in SE(3), or Sim(3) for scale-ambiguous (monocular) estimates.
#include <fastlo/core/types.hpp>
#include <fastlo/eval/matching.hpp>

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace fastlo::eval {

/// Which transform aligns the estimate onto the ground truth before the ATE.
enum class Alignment {
  kNone,  ///< compare as is (both start at the same world frame)
  kSE3,   ///< rotation + translation
  kSim3,  ///< rotation + translation + scale
};

/// gt_point ~= scale * T.linear() * est_point + T.translation().
struct AlignResult {
  SE3d T = SE3d::Identity();
  double scale = 1.0;
};

/// Apply an alignment to an estimated pose: rotation R R_i, position s R t_i + t.
inline SE3d apply_alignment(const AlignResult& a, const SE3d& pose) {
  SE3d out = SE3d::Identity();
  out.linear() = a.T.linear() * pose.linear();
  out.translation() = a.scale * (a.T.linear() * pose.translation()) + a.T.translation();
  return out;
}

/// Umeyama's least-squares similarity (or rigid transform) taking `src` onto `dst`
/// (minimises sum |dst_i - (s R src_i + t)|^2). Needs at least one pair. With a rank-deficient
/// spread (collinear points) the rotation about the degenerate axis is one of the minimisers;
/// planar trajectories (rank 2) are handled by Umeyama's sign rule and are unique.
inline AlignResult umeyama(const std::vector<Vec3d>& src, const std::vector<Vec3d>& dst,
                           bool with_scale) {
  if (src.size() != dst.size() || src.empty()) {
    throw std::invalid_argument("fastlo::eval::umeyama: need the same number (>= 1) of source "
                                "and destination points, got " + std::to_string(src.size()) +
                                " and " + std::to_string(dst.size()));
  }
  const double n = static_cast<double>(src.size());
  Vec3d mu_s = Vec3d::Zero(), mu_d = Vec3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) {
    mu_s += src[i];
    mu_d += dst[i];
  }
  mu_s /= n;
  mu_d /= n;
  Mat3d cov = Mat3d::Zero();  // Sigma_xy (eq. 38), dst x src^T
  double var_s = 0.0;         // sigma_x^2 (eq. 36)
  for (std::size_t i = 0; i < src.size(); ++i) {
    const Vec3d a = src[i] - mu_s;
    const Vec3d b = dst[i] - mu_d;
    cov.noalias() += b * a.transpose();
    var_s += a.squaredNorm();
  }
  cov /= n;
  var_s /= n;
  Eigen::JacobiSVD<Mat3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vec3d s = Vec3d::Ones();  // eq. 39/43: S = diag(1, 1, -1) when det(U) det(V) < 0
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) s(2) = -1.0;
  const Mat3d R = svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
  double c = 1.0;
  if (with_scale) {
    if (!(var_s > 0.0)) {
      throw std::invalid_argument("fastlo::eval::umeyama: Sim(3) needs source points that are "
                                  "not all identical");
    }
    c = svd.singularValues().dot(s) / var_s;  // eq. 42
  }
  AlignResult out;
  out.T.linear() = R;
  out.T.translation() = mu_d - c * R * mu_s;  // eq. 41
  out.scale = c;
  return out;
}

/// Alignment of the estimate positions onto the ground-truth positions of matched pairs.
inline AlignResult align_trajectories(const PosePairs& pairs, Alignment mode) {
  if (mode == Alignment::kNone) return AlignResult{};
  std::vector<Vec3d> src, dst;
  src.reserve(pairs.size());
  dst.reserve(pairs.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    src.push_back(pairs.est[i].translation());
    dst.push_back(pairs.gt[i].translation());
  }
  return umeyama(src, dst, mode == Alignment::kSim3);
}

/// Absolute trajectory error (translation only, metres).
struct AteResult {
  AlignResult alignment;
  double rmse = std::numeric_limits<double>::quiet_NaN();
  double mean = std::numeric_limits<double>::quiet_NaN();
  double median = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  std::size_t count = 0;
};

/// ATE over matched pairs after the chosen alignment. Needs at least one pair.
inline AteResult ate(const PosePairs& pairs, Alignment mode = Alignment::kSE3) {
  if (pairs.empty()) throw std::invalid_argument("fastlo::eval::ate: no matched poses");
  AteResult r;
  r.alignment = align_trajectories(pairs, mode);
  const Mat3d R = r.alignment.T.linear();
  const Vec3d t = r.alignment.T.translation();
  std::vector<double> e(pairs.size());
  double sq = 0.0, sum = 0.0;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Vec3d p = r.alignment.scale * (R * pairs.est[i].translation()) + t;
    e[i] = (pairs.gt[i].translation() - p).norm();
    sq += e[i] * e[i];
    sum += e[i];
  }
  const double n = static_cast<double>(e.size());
  r.count = e.size();
  r.rmse = std::sqrt(sq / n);
  r.mean = sum / n;
  r.max = *std::max_element(e.begin(), e.end());
  const std::size_t mid = e.size() / 2;
  std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(mid), e.end());
  r.median = e[mid];
  if (e.size() % 2 == 0) {
    r.median = 0.5 * (r.median + *std::max_element(e.begin(), e.begin() +
                                                                  static_cast<std::ptrdiff_t>(mid)));
  }
  return r;
}

/// ATE of two complete trajectories of the same length (frame i with frame i).
inline AteResult ate(const std::vector<SE3d>& gt, const std::vector<SE3d>& est,
                     Alignment mode = Alignment::kSE3) {
  return ate(pair_all(gt, est), mode);
}

/// Relative pose error over `delta` ground-truth frames.
struct RpeResult {
  double trans_rmse_m = std::numeric_limits<double>::quiet_NaN();
  double rot_rmse_deg = std::numeric_limits<double>::quiet_NaN();
  std::size_t count = 0;  ///< number of frame pairs (i, i + delta) found
  int delta = 1;
};

/// RPE: for every pair i whose ground-truth frame f has a partner at frame f + delta,
/// E = (G_f^-1 G_f+d)^-1 (P_f^-1 P_f+d), errors |t_E| and angle(R_E); RMSE of each. The
/// inverses are general 4x4 inverses, as in the KITTI metric (7-digit rotations). Gaps in an
/// indexed or time-stamped estimate only remove the offsets they break. `scale` multiplies the
/// estimate's translations (use the Sim(3) scale for monocular estimates; 1 otherwise). With no
/// valid offset the result holds NaN and count 0.
inline RpeResult rpe(const PosePairs& pairs, int delta = 1, double scale = 1.0) {
  constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
  if (delta < 1) {
    throw std::invalid_argument("fastlo::eval::rpe: delta must be >= 1, got " +
                                std::to_string(delta));
  }
  for (std::size_t i = 1; i < pairs.gt_index.size(); ++i) {
    if (pairs.gt_index[i] <= pairs.gt_index[i - 1]) {
      throw std::invalid_argument("fastlo::eval::rpe: pairs are not sorted by frame index");
    }
  }
  RpeResult r;
  r.delta = delta;
  double st = 0.0, sr = 0.0;
  std::size_t j = 0;
  const auto d = static_cast<std::size_t>(delta);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const std::size_t want = pairs.gt_index[i] + d;
    if (j < i) j = i;
    while (j < pairs.size() && pairs.gt_index[j] < want) ++j;
    if (j >= pairs.size()) break;
    if (pairs.gt_index[j] != want) continue;
    const Eigen::Matrix4d dg = pairs.gt[i].matrix().inverse() * pairs.gt[j].matrix();
    Eigen::Matrix4d dp = pairs.est[i].matrix().inverse() * pairs.est[j].matrix();
    dp.block<3, 1>(0, 3) *= scale;
    const Eigen::Matrix4d e = dg.inverse() * dp;
    // atan2(sin, cos) rather than acos(cos): per-frame errors are small angles, where acos of a
    // value near 1 loses half the digits (1e-8 rad floor in double).
    const Mat3d R = e.topLeftCorner<3, 3>();
    const double c = 0.5 * (R.trace() - 1.0);
    const double sn = 0.5 * Vec3d(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1)).norm();
    const double ang = std::atan2(sn, c);
    st += e.block<3, 1>(0, 3).squaredNorm();
    sr += ang * ang;
    ++r.count;
  }
  if (r.count > 0) {
    r.trans_rmse_m = std::sqrt(st / static_cast<double>(r.count));
    r.rot_rmse_deg = kRadToDeg * std::sqrt(sr / static_cast<double>(r.count));
  }
  return r;
}

/// RPE of two complete trajectories of the same length.
inline RpeResult rpe(const std::vector<SE3d>& gt, const std::vector<SE3d>& est, int delta = 1,
                     double scale = 1.0) {
  return rpe(pair_all(gt, est), delta, scale);
}

}  // namespace fastlo::eval
