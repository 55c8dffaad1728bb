// SPDX-License-Identifier: MIT
#pragma once
/// Motion compensation ("deskew") of a sweep under a constant-velocity model.
///
/// A point measured at time tau (seconds after the sweep's reference time) was taken from the
/// sensor pose T_ref * exp(s xi) with s = tau / dt, where xi = log(T_{k-1}^-1 T_k) is the
/// relative motion over one frame period dt (body frame, (rho, phi) as in core/lie.hpp). Its
/// coordinates in the reference frame are therefore exp(s xi) * p.
///
/// Times come from the point type when it has them (point::has_time_v), or, for spinning
/// sensors without per-point time, from the azimuth with KITTI's Velodyne convention (sweep
/// starts and ends behind the sensor, clockwise seen from above):
///   tau = 0.5 * (1 - atan2(y, x) / pi) * period.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace fastlo::preprocess {

/// Time within the sweep from the azimuth of a spinning sensor (see file comment).
inline double azimuth_time(float x, float y, double period) {
  return 0.5 * (1.0 - std::atan2(static_cast<double>(y), static_cast<double>(x)) / M_PI) * period;
}

/// exp(s xi) over a sweep, evaluated exactly at 65 knots spanning [t_lo, t_hi] and interpolated
/// linearly between them: the interpolation error is O((|phi| / 64)^2 |p|), far below a
/// millimetre, at a fraction of the cost of an exp per point.
class SweepInterpolator {
 public:
  static constexpr int kKnots = 64;
  using Affine = Eigen::Matrix<float, 3, 4>;

  /// False (and nothing to do) when the motion is zero or not finite.
  bool init(const SE3d& frame_motion, double frame_period, double t_lo, double t_hi) {
    return fill(Vec6d::Zero(), frame_motion, frame_period, t_lo, t_hi);
  }
  /// The correction from a sweep deskewed with frame motion `from` to the same sweep deskewed
  /// with `to`: exp(s xi_to) exp(s xi_from)^-1 at each time. False (nothing to do) when the two
  /// are equal or either is not finite.
  bool init_change(const SE3d& from, const SE3d& to, double frame_period, double t_lo,
                   double t_hi) {
    return fill(se3::log(from), to, frame_period, t_lo, t_hi);
  }
  /// [R | t] of the sensor at time tau relative to the reference.
  Affine at(double tau) const {
    const double u = (tau - t_lo_) * scale_;
    const int j = std::min(kKnots - 1, std::max(0, static_cast<int>(u)));
    const float f = static_cast<float>(u - j);
    return knots_[j] + f * (knots_[j + 1] - knots_[j]);
  }
  /// p (coordinates at time tau) in the reference frame: at(tau) applied to p.
  Vec3f apply(double tau, const Vec3f& p) const {
    const Affine M = at(tau);
    return M.leftCols<3>() * p + M.col(3);
  }

 private:
  bool fill(const Vec6d& xi_from, const SE3d& to, double frame_period, double t_lo, double t_hi) {
    if (!(frame_period > 0.0)) return false;
    const Vec6d xi = se3::log(to);
    if (!xi.allFinite() || !xi_from.allFinite() || (xi - xi_from).norm() < 1e-12) return false;
    t_lo_ = t_lo;
    const double span = std::max(t_hi - t_lo, 1e-9);
    scale_ = kKnots / span;
    const bool change = xi_from.norm() > 0.0;
    for (int j = 0; j <= kKnots; ++j) {
      const double s = (t_lo + span * j / kKnots) / frame_period;
      SE3d M = se3::exp(xi * s);
      if (change) M = M * se3::inverse(se3::exp(xi_from * s));
      knots_[j] = M.matrix().topRows<3>().cast<float>();
    }
    return true;
  }

  Affine knots_[kKnots + 1];
  double t_lo_ = 0.0, scale_ = 1.0;
};

/// How far re-deskewing a sweep with frame motion `to` instead of `from` moves a point at
/// `lever` metres from the sensor, at most (metres): the larger, over the sweep's two ends
/// t_lo and t_hi (seconds from the reference), of |t| + lever * angle of
/// exp(s xi_to) exp(s xi_from)^-1, s = t / frame_period. Infinite when a motion is not finite.
inline double deskew_change(const SE3d& from, const SE3d& to, double frame_period, double t_lo,
                            double t_hi, double lever) {
  const Vec6d a = se3::log(from), b = se3::log(to);
  if (!a.allFinite() || !b.allFinite() || !(frame_period > 0.0))
    return std::numeric_limits<double>::infinity();
  double worst = 0.0;
  for (const double t : {t_lo, t_hi}) {
    const double s = t / frame_period;
    const SE3d C = se3::exp(b * s) * se3::inverse(se3::exp(a * s));
    worst = std::max(worst, C.translation().norm() + lever * se3::angle(C));
  }
  return worst;
}

/// Deskew pts in place. times[i] is point i's time after the reference (seconds); frame_motion
/// is T_{k-1}^-1 T_k over frame_period seconds.
inline void deskew(Cloud& pts, const std::vector<double>& times, const SE3d& frame_motion,
                   double frame_period) {
  if (pts.empty() || pts.size() != times.size()) return;
  const auto [lo, hi] = std::minmax_element(times.begin(), times.end());
  SweepInterpolator interp;
  if (!interp.init(frame_motion, frame_period, *lo, *hi)) return;
  for (std::size_t i = 0; i < pts.size(); ++i) pts[i] = interp.apply(times[i], pts[i]);
}

}  // namespace fastlo::preprocess
