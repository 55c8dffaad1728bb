// SPDX-License-Identifier: MIT
#pragma once
/// The official KITTI odometry metric (Geiger et al., CVPR 2012; devkit evaluate_odometry.cpp).
///
/// For every start frame in steps of `step` (10) and every segment length L in {100, ..., 800} m,
/// the end frame is the first frame whose ground-truth path distance exceeds dist[start] + L
/// (strictly); a (start, L) with no such frame is skipped. With P the estimate and G the ground
/// truth, the error pose is E = (P_s^-1 P_e)^-1 (G_s^-1 G_e); r_err = acos(clamp((tr R_E - 1)/2))
/// / L in rad/m, t_err = |t_E| / L. The published figure is the plain mean over all segments,
/// pooled over sequences and lengths (t_err in %, r_err in deg/100 m).
///
/// Fidelity to the devkit: the cumulative distances are accumulated in float exactly as the devkit
/// does (so the end frame of every segment is the devkit's), the pose algebra uses general 4x4
/// inverses in double (the devkit's Matrix::inv; KITTI files print rotations with 7 significant
/// digits, so R^T is not the inverse to 1e-6), and by default (KittiPrecision::kDevkit) each
/// segment's errors are rounded the devkit's way: diagonal and translation of E to float, float
/// acos and sqrt, float division by the length. The mean is taken in double. This reproduces the
/// devkit's published figures to ~1e-9 relative; computing the segment errors in double instead
/// moves r_err by up to 3e-5 relative on the fixtures, because float acos near 1 resolves angles
/// only to ~3.5e-4 rad. That quantum is harmless at 100-800 m but coarse for short segments, so
/// KittiPrecision::kDouble is offered for short-horizon evaluation (it is not the official number).
#include <fastlo/core/types.hpp>
#include <fastlo/eval/matching.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace fastlo::eval {

/// The devkit's segment lengths: 100, 200, ..., 800 m.
inline std::vector<double> kitti_lengths() { return {100, 200, 300, 400, 500, 600, 700, 800}; }

/// A short-horizon variant for sequences too short for the official lengths: 10, 20, ..., 80 m.
inline std::vector<double> short_horizon_lengths() { return {10, 20, 30, 40, 50, 60, 70, 80}; }

/// How the per-segment errors are rounded (see the file comment).
enum class KittiPrecision {
  kDevkit,  ///< float, as evaluate_odometry.cpp: the official numbers
  kDouble,  ///< double throughout: finer rotation errors on short segments
};

/// One (start frame, length) segment.
struct SegmentError {
  std::size_t first_frame = 0;  ///< ground-truth frame index of the segment start
  std::size_t last_frame = 0;   ///< ground-truth frame index of the segment end
  double length = 0.0;          ///< nominal segment length (m), one of the requested lengths
  double r_err = 0.0;           ///< rotation error per metre (rad/m)
  double t_err = 0.0;           ///< translation error per metre (fraction; x100 for %)
};

/// Mean errors of the segments of one nominal length.
struct KittiLengthRow {
  double length = 0.0;
  std::size_t segments = 0;
  double t_err_percent = 0.0;
  double r_err_deg_per_100m = 0.0;
};

/// The pooled metric. With no segments the errors are NaN and `segments` is 0.
struct KittiMetric {
  double t_err_percent = std::numeric_limits<double>::quiet_NaN();
  double r_err_deg_per_100m = std::numeric_limits<double>::quiet_NaN();
  double r_err_rad_per_m = std::numeric_limits<double>::quiet_NaN();
  std::size_t segments = 0;
  std::vector<KittiLengthRow> per_length;  ///< ascending length; lengths with no segment omitted
};

/// Cumulative ground-truth path length per frame, accumulated in float like the devkit's
/// trajectoryDistances() (difference in double, rounded to float, float sqrt and sum).
inline std::vector<float> kitti_trajectory_distances(const std::vector<SE3d>& gt) {
  std::vector<float> dist;
  dist.reserve(gt.size());
  if (gt.empty()) return dist;
  dist.push_back(0.0f);
  for (std::size_t i = 1; i < gt.size(); ++i) {
    const Vec3d a = gt[i - 1].translation();
    const Vec3d b = gt[i].translation();
    const float dx = static_cast<float>(a.x() - b.x());
    const float dy = static_cast<float>(a.y() - b.y());
    const float dz = static_cast<float>(a.z() - b.z());
    dist.push_back(dist[i - 1] + std::sqrt(dx * dx + dy * dy + dz * dz));
  }
  return dist;
}

namespace detail {

/// A^-1 B with a general inverse of A, as the devkit's Matrix::inv (KITTI rotations are printed
/// with 7 digits, so R^T is not the inverse to 1e-6).
inline Eigen::Matrix4d relative_general(const SE3d& a, const SE3d& b) {
  return a.matrix().inverse() * b.matrix();
}

inline void check_segment_args(const std::vector<double>& lengths, int step) {
  if (step < 1) {
    throw std::invalid_argument("fastlo::eval::kitti_segment_errors: step must be >= 1, got " +
                                std::to_string(step));
  }
  for (double l : lengths) {
    if (!(l > 0.0) || !std::isfinite(l)) {
      throw std::invalid_argument(
          "fastlo::eval::kitti_segment_errors: segment lengths must be finite and > 0");
    }
  }
}

/// The devkit's calcSequenceErrors over the full ground truth; est_at[i] is the estimate of
/// ground-truth frame i or null when the estimate has no pose there (such segments are skipped).
inline std::vector<SegmentError> segment_errors(const std::vector<SE3d>& gt,
                                                const std::vector<const SE3d*>& est_at,
                                                const std::vector<double>& lengths, int step,
                                                KittiPrecision precision) {
  check_segment_args(lengths, step);
  std::vector<SegmentError> out;
  const std::vector<float> dist = kitti_trajectory_distances(gt);
  const std::size_t n = gt.size();
  for (std::size_t first = 0; first < n; first += static_cast<std::size_t>(step)) {
    for (double len : lengths) {
      const float limit = dist[first] + static_cast<float>(len);
      std::size_t last = n;
      for (std::size_t i = first; i < n; ++i) {
        if (dist[i] > limit) {
          last = i;
          break;
        }
      }
      if (last == n) continue;
      if (est_at[first] == nullptr || est_at[last] == nullptr) continue;
      const Eigen::Matrix4d dg = relative_general(gt[first], gt[last]);
      const Eigen::Matrix4d dp = relative_general(*est_at[first], *est_at[last]);
      const Eigen::Matrix4d e = dp.inverse() * dg;
      if (precision == KittiPrecision::kDevkit) {
        // rotationError() / translationError() of evaluate_odometry.cpp, then r_err / len.
        const float a = static_cast<float>(e(0, 0));
        const float b = static_cast<float>(e(1, 1));
        const float c = static_cast<float>(e(2, 2));
        const float d = static_cast<float>(0.5 * (a + b + c - 1.0));
        const float r = std::acos(std::max(std::min(d, 1.0f), -1.0f));
        const float dx = static_cast<float>(e(0, 3));
        const float dy = static_cast<float>(e(1, 3));
        const float dz = static_cast<float>(e(2, 3));
        const float t = std::sqrt(dx * dx + dy * dy + dz * dz);
        const float flen = static_cast<float>(len);
        out.push_back(SegmentError{first, last, len, static_cast<double>(r / flen),
                                   static_cast<double>(t / flen)});
      } else {
        const double d = 0.5 * (e(0, 0) + e(1, 1) + e(2, 2) - 1.0);
        const double r = std::acos(std::max(std::min(d, 1.0), -1.0));
        const double t = e.block<3, 1>(0, 3).norm();
        out.push_back(SegmentError{first, last, len, r / len, t / len});
      }
    }
  }
  return out;
}

}  // namespace detail

/// The devkit's per-segment errors of one sequence. gt and est must have the same length
/// (frame i of each is the same instant); otherwise std::invalid_argument.
inline std::vector<SegmentError> kitti_segment_errors(
    const std::vector<SE3d>& gt, const std::vector<SE3d>& est,
    const std::vector<double>& lengths = kitti_lengths(), int step = 10,
    KittiPrecision precision = KittiPrecision::kDevkit) {
  if (gt.size() != est.size()) {
    throw std::invalid_argument("fastlo::eval::kitti_segment_errors: ground truth has " +
                                std::to_string(gt.size()) + " poses but the estimate has " +
                                std::to_string(est.size()));
  }
  std::vector<const SE3d*> at(est.size());
  for (std::size_t i = 0; i < est.size(); ++i) at[i] = &est[i];
  return detail::segment_errors(gt, at, lengths, step, precision);
}

/// Per-segment errors when the estimate covers only some ground-truth frames (indexed or
/// time-stamped estimates). Distances, start frames and end frames are those of the full ground
/// truth `gt`, exactly as with a complete estimate; a segment is kept only when the estimate has a
/// pose at both its start and its end frame. With no gaps this equals the plain overload.
/// pairs.gt_index must index into gt, and pairs.gt is not used (gt is the reference).
inline std::vector<SegmentError> kitti_segment_errors(
    const std::vector<SE3d>& gt, const PosePairs& pairs,
    const std::vector<double>& lengths = kitti_lengths(), int step = 10,
    KittiPrecision precision = KittiPrecision::kDevkit) {
  if (pairs.gt_index.size() != pairs.est.size()) {
    throw std::invalid_argument("fastlo::eval::kitti_segment_errors: malformed PosePairs");
  }
  std::vector<const SE3d*> at(gt.size(), nullptr);
  for (std::size_t k = 0; k < pairs.est.size(); ++k) {
    const std::size_t i = pairs.gt_index[k];
    if (i >= gt.size()) {
      throw std::invalid_argument("fastlo::eval::kitti_segment_errors: pair frame index " +
                                  std::to_string(i) + " is outside the ground truth (" +
                                  std::to_string(gt.size()) + " poses)");
    }
    if (at[i] != nullptr) {
      throw std::invalid_argument("fastlo::eval::kitti_segment_errors: ground-truth frame " +
                                  std::to_string(i) + " is paired twice");
    }
    at[i] = &pairs.est[k];
  }
  return detail::segment_errors(gt, at, lengths, step, precision);
}

/// The plain mean over all segments (the devkit's saveStats), plus per-length means.
inline KittiMetric kitti_metric(const std::vector<SegmentError>& segments) {
  constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
  KittiMetric m;
  m.segments = segments.size();
  if (segments.empty()) return m;
  struct Acc {
    std::size_t n = 0;
    double t = 0.0, r = 0.0;
  };
  std::map<double, Acc> rows;
  double t_sum = 0.0, r_sum = 0.0;
  for (const SegmentError& s : segments) {
    t_sum += s.t_err;
    r_sum += s.r_err;
    Acc& a = rows[s.length];
    ++a.n;
    a.t += s.t_err;
    a.r += s.r_err;
  }
  const double n = static_cast<double>(segments.size());
  m.t_err_percent = 100.0 * t_sum / n;
  m.r_err_rad_per_m = r_sum / n;
  m.r_err_deg_per_100m = 100.0 * kRadToDeg * m.r_err_rad_per_m;
  for (const auto& [len, a] : rows) {
    const double k = static_cast<double>(a.n);
    m.per_length.push_back(KittiLengthRow{len, a.n, 100.0 * a.t / k, 100.0 * kRadToDeg * a.r / k});
  }
  return m;
}

/// Pooled over several sequences: the segment lists are concatenated, so long sequences weigh
/// more, as in the KITTI leaderboard.
inline KittiMetric kitti_metric_pooled(const std::vector<std::vector<SegmentError>>& sequences) {
  std::vector<SegmentError> all;
  std::size_t total = 0;
  for (const auto& s : sequences) total += s.size();
  all.reserve(total);
  for (const auto& s : sequences) all.insert(all.end(), s.begin(), s.end());
  return kitti_metric(all);
}

/// Convenience: segment errors and their mean for one complete sequence.
inline KittiMetric kitti_metric(const std::vector<SE3d>& gt, const std::vector<SE3d>& est,
                                const std::vector<double>& lengths = kitti_lengths(),
                                int step = 10,
                                KittiPrecision precision = KittiPrecision::kDevkit) {
  return kitti_metric(kitti_segment_errors(gt, est, lengths, step, precision));
}

}  // namespace fastlo::eval
