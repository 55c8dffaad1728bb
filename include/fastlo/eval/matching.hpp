// SPDX-License-Identifier: MIT
#pragma once
/// Pairing an estimated trajectory with its ground truth before any metric is computed.
///
/// Every metric in fastlo::eval works on matched pairs (gt_i, est_i) plus the ground-truth frame
/// index of each pair, so that a metric defined on frame offsets (the KITTI segments, RPE over
/// delta frames) stays defined when the estimate has gaps. eval sees poses only: the matchers take
/// plain vectors, or any element type with `index`/`stamp` and `pose` members (such as the records
/// fastlo::io's trajectory readers return), without depending on io.
#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numeric>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace fastlo::eval {

/// Matched pose pairs, sorted by ground-truth frame index, each ground-truth frame used once.
struct PosePairs {
  std::vector<std::size_t> gt_index;  ///< frame of each pair in the full ground-truth sequence
  std::vector<SE3d> gt;
  std::vector<SE3d> est;
  std::size_t unmatched = 0;  ///< estimate poses that found no partner (dropped)

  std::size_t size() const { return gt.size(); }
  bool empty() const { return gt.empty(); }
};

/// Pairs frame i with frame i; both trajectories must have the same length.
inline PosePairs pair_all(const std::vector<SE3d>& gt, const std::vector<SE3d>& est) {
  if (gt.size() != est.size()) {
    throw std::invalid_argument("fastlo::eval::pair_all: ground truth has " +
                                std::to_string(gt.size()) + " poses but the estimate has " +
                                std::to_string(est.size()));
  }
  PosePairs p;
  p.gt_index.resize(gt.size());
  std::iota(p.gt_index.begin(), p.gt_index.end(), std::size_t{0});
  p.gt = gt;
  p.est = est;
  return p;
}

/// Pairs an estimate whose poses carry a frame index with a ground truth whose line i is frame i.
/// The indices may come in any order; an index outside the ground truth or a repeated index is an
/// error (it means the files do not belong together), not something to skip quietly.
inline PosePairs match_by_index(const std::vector<SE3d>& gt, const std::vector<long>& est_index,
                                const std::vector<SE3d>& est) {
  if (est_index.size() != est.size()) {
    throw std::invalid_argument("fastlo::eval::match_by_index: " + std::to_string(est_index.size()) +
                                " indices for " + std::to_string(est.size()) + " poses");
  }
  std::vector<std::size_t> order(est.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return est_index[a] < est_index[b]; });
  PosePairs p;
  p.gt_index.reserve(est.size());
  p.gt.reserve(est.size());
  p.est.reserve(est.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    const long idx = est_index[order[k]];
    if (idx < 0 || static_cast<std::size_t>(idx) >= gt.size()) {
      throw std::invalid_argument("fastlo::eval::match_by_index: estimate frame index " +
                                  std::to_string(idx) + " is outside the ground truth (" +
                                  std::to_string(gt.size()) + " poses)");
    }
    if (k > 0 && est_index[order[k - 1]] == idx) {
      throw std::invalid_argument("fastlo::eval::match_by_index: estimate frame index " +
                                  std::to_string(idx) + " appears twice");
    }
    p.gt_index.push_back(static_cast<std::size_t>(idx));
    p.gt.push_back(gt[static_cast<std::size_t>(idx)]);
    p.est.push_back(est[order[k]]);
  }
  return p;
}

/// Pairs two time-stamped trajectories: each estimate pose takes the ground-truth pose nearest in
/// time when |dt| <= tolerance. The walk is monotone (both inputs must be sorted by stamp), so it
/// is O(n + m) and pairs never cross; when two estimate poses claim the same ground-truth pose the
/// closer one keeps it. (TUM's associate.py matches greedily by |dt| without the order
/// constraint; on sorted inputs with a tolerance below half the frame period both agree.)
inline PosePairs match_by_stamp(const std::vector<double>& gt_stamp, const std::vector<SE3d>& gt,
                                const std::vector<double>& est_stamp, const std::vector<SE3d>& est,
                                double tolerance) {
  if (gt_stamp.size() != gt.size() || est_stamp.size() != est.size()) {
    throw std::invalid_argument("fastlo::eval::match_by_stamp: stamp and pose counts differ");
  }
  if (!(tolerance >= 0.0)) {
    throw std::invalid_argument("fastlo::eval::match_by_stamp: tolerance must be >= 0");
  }
  auto check_sorted = [](const std::vector<double>& s, const char* which) {
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (!std::isfinite(s[i]) || (i > 0 && s[i] < s[i - 1])) {
        throw std::invalid_argument(std::string("fastlo::eval::match_by_stamp: ") + which +
                                    " stamps are not finite and non-decreasing at pose " +
                                    std::to_string(i));
      }
    }
  };
  check_sorted(gt_stamp, "ground-truth");
  check_sorted(est_stamp, "estimate");

  constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::vector<std::size_t> gt_of;   // matched gt index per accepted pair
  std::vector<std::size_t> est_of;  // matched est index per accepted pair
  std::vector<double> dt_of;
  std::size_t g = 0;
  for (std::size_t e = 0; e < est.size(); ++e) {
    const double t = est_stamp[e];
    while (g + 1 < gt.size() && std::abs(gt_stamp[g + 1] - t) <= std::abs(gt_stamp[g] - t)) ++g;
    if (gt.empty()) break;
    const double dt = std::abs(gt_stamp[g] - t);
    if (dt > tolerance) continue;
    const std::size_t last = gt_of.empty() ? kNone : gt_of.back();
    if (last == g) {
      if (dt < dt_of.back()) {
        est_of.back() = e;
        dt_of.back() = dt;
      }
      continue;
    }
    gt_of.push_back(g);
    est_of.push_back(e);
    dt_of.push_back(dt);
  }
  PosePairs p;
  p.gt_index = gt_of;
  p.gt.reserve(gt_of.size());
  p.est.reserve(gt_of.size());
  for (std::size_t k = 0; k < gt_of.size(); ++k) {
    p.gt.push_back(gt[gt_of[k]]);
    p.est.push_back(est[est_of[k]]);
  }
  p.unmatched = est.size() - gt_of.size();
  return p;
}

namespace detail {
template <class T, class = void>
struct HasIndexPose : std::false_type {};
template <class T>
struct HasIndexPose<T, std::void_t<decltype(static_cast<long>(std::declval<const T&>().index)),
                                   decltype(SE3d(std::declval<const T&>().pose))>>
    : std::true_type {};
template <class T, class = void>
struct HasStampPose : std::false_type {};
template <class T>
struct HasStampPose<T, std::void_t<decltype(static_cast<double>(std::declval<const T&>().stamp)),
                                   decltype(SE3d(std::declval<const T&>().pose))>>
    : std::true_type {};
}  // namespace detail

/// match_by_index for records with `index` (integral) and `pose` (SE3d) members.
template <class Indexed>
PosePairs match_by_index(const std::vector<SE3d>& gt, const std::vector<Indexed>& est) {
  static_assert(detail::HasIndexPose<Indexed>::value,
                "fastlo::eval::match_by_index: the element type needs members `index` (integral) "
                "and `pose` (SE3d); see eval/matching.hpp");
  std::vector<long> idx;
  std::vector<SE3d> poses;
  idx.reserve(est.size());
  poses.reserve(est.size());
  for (const auto& r : est) {
    idx.push_back(static_cast<long>(r.index));
    poses.push_back(r.pose);
  }
  return match_by_index(gt, idx, poses);
}

/// match_by_stamp for records with `stamp` (seconds) and `pose` (SE3d) members.
template <class StampedGt, class StampedEst>
PosePairs match_by_stamp(const std::vector<StampedGt>& gt, const std::vector<StampedEst>& est,
                         double tolerance) {
  static_assert(detail::HasStampPose<StampedGt>::value && detail::HasStampPose<StampedEst>::value,
                "fastlo::eval::match_by_stamp: the element types need members `stamp` (double) "
                "and `pose` (SE3d); see eval/matching.hpp");
  std::vector<double> gs, es;
  std::vector<SE3d> gp, ep;
  gs.reserve(gt.size());
  gp.reserve(gt.size());
  es.reserve(est.size());
  ep.reserve(est.size());
  for (const auto& r : gt) {
    gs.push_back(static_cast<double>(r.stamp));
    gp.push_back(r.pose);
  }
  for (const auto& r : est) {
    es.push_back(static_cast<double>(r.stamp));
    ep.push_back(r.pose);
  }
  return match_by_stamp(gs, gp, es, ep, tolerance);
}

}  // namespace fastlo::eval
