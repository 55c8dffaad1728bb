// SPDX-License-Identifier: MIT
#pragma once
/// A tiny synthetic sequence for the customisation examples and the program tests: a box-shaped
/// room with pillars and crates, scanned by a spinning 32-beam sensor that moves with a constant
/// body-frame twist. Each point is measured from the sensor pose at its own time, so the scans
/// carry real motion distortion and per-point times to remove it.
///
/// Ground truth: scan k starts at T_k = exp(xi)^k and the sensor is at T_k exp(xi t / period)
/// at time t in [0, period). Relative motion between any two equally-timed instants of scans k
/// and k + 1 is exp(xi): that is what odometry should recover per scan.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace fastlo::app::synthetic {

struct Box {
  Vec3d lo, hi;
};

struct Scene {
  Box room;                 ///< the sensor is inside; its walls, floor and ceiling are hit
  std::vector<Box> clutter; ///< solid boxes
};

/// A 24 x 16 x 5 m room with pillars and crates of different sizes (no symmetry that would
/// leave a direction unconstrained).
inline Scene room_scene() {
  Scene s;
  s.room = {Vec3d(-12, -8, -1.8), Vec3d(12, 8, 3.2)};
  s.clutter = {{Vec3d(3, 2.5, -1.8), Vec3d(3.6, 3.1, 3.2)},    // pillars
               {Vec3d(-4, -3.5, -1.8), Vec3d(-3.4, -2.9, 3.2)},
               {Vec3d(7, -5, -1.8), Vec3d(7.5, -4.5, 3.2)},
               {Vec3d(-7, 4, -1.8), Vec3d(-5.5, 5.2, -0.6)},   // crates
               {Vec3d(1, -6, -1.8), Vec3d(2.2, -5.2, -1.0)},
               {Vec3d(9, 3, -1.8), Vec3d(10.5, 6, 0.2)},
               {Vec3d(-10, -6.5, -1.8), Vec3d(-8.8, -4.0, -0.3)}};
  return s;
}

/// Distance along the unit ray o + t d to the first surface (inf if none).
inline double cast(const Scene& s, const Vec3d& o, const Vec3d& d) {
  double t = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] > 0) t = std::min(t, (s.room.hi[a] - o[a]) / d[a]);
    if (d[a] < 0) t = std::min(t, (s.room.lo[a] - o[a]) / d[a]);
  }
  for (const Box& b : s.clutter) {
    double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3 && t0 <= t1; ++a) {
      if (d[a] == 0.0) {
        if (o[a] < b.lo[a] || o[a] > b.hi[a]) t1 = -1.0;
        continue;
      }
      double u = (b.lo[a] - o[a]) / d[a], v = (b.hi[a] - o[a]) / d[a];
      if (u > v) std::swap(u, v);
      t0 = std::max(t0, u);
      t1 = std::min(t1, v);
    }
    if (t0 <= t1 && t0 > 0.0) t = std::min(t, t0);
  }
  return t;
}

struct ScanParams {
  int beams = 32;            ///< elevation rings, evenly from -25 to +25 deg
  int columns = 900;         ///< azimuth steps per turn
  double period = 0.1;       ///< seconds per turn
  double noise = 0.01;       ///< range noise sigma, metres
  double max_range = 50.0;
  /// false: the whole scan is taken from its start pose (no motion distortion).
  bool distort = true;
};

/// Scan k of the sequence moving by xi (rho, phi) per period. emit(x, y, z, t) receives each
/// hit in the sensor frame at its time, t in seconds from the scan start.
template <class Emit>
void scan(const Scene& s, int k, const Vec6d& xi, const ScanParams& p, Emit&& emit) {
  std::mt19937 rng(1234u + static_cast<std::uint32_t>(k));
  std::normal_distribution<double> noise(0.0, p.noise);
  const SE3d start = se3::exp(xi * static_cast<double>(k));
  for (int c = 0; c < p.columns; ++c) {
    const double frac = static_cast<double>(c) / p.columns;
    const double t = frac * p.period;
    const SE3d T = p.distort ? SE3d(start * se3::exp(xi * frac)) : start;
    const double az = 2.0 * M_PI * frac;
    for (int b = 0; b < p.beams; ++b) {
      const double el = (-25.0 + 50.0 * b / (p.beams - 1)) * M_PI / 180.0;
      const Vec3d d_s(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const double r = cast(s, T.translation(), T.linear() * d_s);
      if (!(r < p.max_range)) continue;
      const Vec3d q = d_s * (r + noise(rng));
      emit(static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()), t);
    }
  }
}

}  // namespace fastlo::app::synthetic
