// SPDX-License-Identifier: MIT
#pragma once
/// Simulated LiDARs: a spinning 64-beam HDL-64E-like sensor and a Livox MID360-like
/// non-repetitive one. Both cast rays into a sim::World from poses of a sim::Trajectory.
///
/// Conventions shared by both renderers:
/// - the scan starts at t_start (its ground-truth pose is trajectory.pose(t_start));
/// - each point's `time` is its offset in [0, period) from t_start;
/// - with distortion on, a ray is cast from the pose at its own time, and the point is expressed
///   in the sensor frame at that time (what a real sensor reports); with it off, every ray uses
///   the pose at t_start;
/// - range noise is Gaussian along the ray, dropouts are Bernoulli per ray, both from a
///   counter-based RNG keyed by (seed, frame, ray): a render does not depend on the order or the
///   thread that computes it, and two calls with the same arguments give identical bytes;
/// - returns are kept only when the *measured* range lies in [min_range, max_range];
/// - intensity = reflectivity * (0.3 + 0.7 |cos incidence|) + N(0, 0.02), clamped to [0, 1].
#include "sim_rng.hpp"
#include "sim_trajectory.hpp"
#include "sim_world.hpp"

#include <fastlo/core/types.hpp>
#include <fastlo/point/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace fastlo::sim {

inline constexpr double kPi = 3.14159265358979323846;

/// An approximation of the HDL-64E's 64 elevations (deg), top to bottom: an upper block of 32
/// lasers from +2 to -8.33 deg (~1/3 deg apart) and a lower block of 32 from -8.83 to -24.9 deg
/// (~1/2 deg apart), 26.9 deg in all like KITTI's sensor.
inline std::vector<double> hdl64_elevations_deg() {
  std::vector<double> e;
  e.reserve(64);
  for (int i = 0; i < 32; ++i) e.push_back(2.0 - i * (10.333 / 31.0));
  for (int i = 0; i < 32; ++i) e.push_back(-8.833 - i * ((24.9 - 8.833) / 31.0));
  return e;
}

/// The spinning sensor. Column j of a sweep fires all beams at offset j * period / steps with
/// azimuth pi - 2 pi j / steps: the sweep starts and ends behind the sensor and turns clockwise
/// seen from above, so t = 0.5 (-atan2(y, x) / pi + 1) period recovers each point's time, as
/// KISS-ICP assumes for KITTI.
struct SpinningConfig {
  std::vector<double> elevations_deg = hdl64_elevations_deg();
  int azimuth_steps = 2000;
  double min_range = 1.0;     ///< m
  double max_range = 120.0;   ///< m
  double noise_sigma = 0.01;  ///< m, range noise (1 sigma)
  double dropout = 0.02;      ///< probability that a return is lost
  double period = 0.1;        ///< s (10 Hz)
  bool distortion = true;
};

/// The Livox MID360-like sensor: `lasers` beams fire together at points_per_scan / lasers
/// instants spread over the scan; beam l looks at azimuth 2 pi (j / M + l / lasers + phase) (the
/// head spins once per scan, phase = frac(frame * golden ratio)), and its elevation follows a
/// triangle wave between min and max elevation with period sweep_steps instants, an irrational
/// number, running on across scans: the pattern never repeats, like the real sensor's.
struct LivoxConfig {
  int points_per_scan = 20000;  ///< rays per scan (returns are fewer: sky, range)
  int lasers = 4;
  double min_elevation_deg = -7.0;
  double max_elevation_deg = 52.0;
  double min_range = 0.1;
  double max_range = 40.0;
  double noise_sigma = 0.02;
  double dropout = 0.02;
  double period = 0.1;
  double sweep_steps = 118.61803398874989;
  bool distortion = true;
};

namespace detail {

inline void check(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("sim_sensors.hpp: ") + what);
}

/// Cast one sensor-frame unit ray from pose T and turn the hit into a point; false when there is
/// no return (miss, dropout, or measured range outside [rmin, rmax]).
inline bool measure(const World& world, const SE3d& T, const Vec3d& dir_s, double rmin, double rmax,
                    double sigma, double dropout, std::uint64_t key, double time, PointXYZIT& out) {
  if (dropout > 0.0 && unit_from_bits(mix64(key)) < dropout) return false;
  const Vec3d dir_w = T.linear() * dir_s;
  Hit hit;
  if (!world.raycast(T.translation(), dir_w, rmax + 6.0 * sigma, hit)) return false;
  double r = hit.t;
  if (sigma > 0.0)
    r += sigma * normal_from_bits(mix64(key + kGoldenGamma), mix64(key + 2 * kGoldenGamma));
  if (r < rmin || r > rmax) return false;
  const Vec3d p = r * dir_s;
  out.x = static_cast<float>(p.x());
  out.y = static_cast<float>(p.y());
  out.z = static_cast<float>(p.z());
  const double cos_inc = std::abs(hit.normal.dot(dir_w));
  const double inten =
      hit.reflectivity * (0.3 + 0.7 * cos_inc) +
      0.02 * normal_from_bits(mix64(key + 3 * kGoldenGamma), mix64(key + 4 * kGoldenGamma));
  out.intensity = static_cast<float>(std::clamp(inten, 0.0, 1.0));
  out.time = time;
  return true;
}

}  // namespace detail

/// Render one sweep of the spinning sensor starting at t_start. Points come ring by ring (beam 0
/// = highest elevation first), each ring in time order, like KITTI's .bin files. When ray_ids is
/// given it receives, per point, the ray index beam * azimuth_steps + column.
inline std::vector<PointXYZIT> render_spinning(const World& world, const Trajectory& traj,
                                               double t_start, const SpinningConfig& cfg,
                                               std::uint64_t seed, std::uint64_t frame,
                                               std::vector<std::uint32_t>* ray_ids = nullptr) {
  detail::check(!cfg.elevations_deg.empty(), "SpinningConfig: no elevations");
  detail::check(cfg.azimuth_steps > 0, "SpinningConfig: azimuth_steps must be > 0");
  detail::check(cfg.min_range >= 0.0 && cfg.max_range > cfg.min_range,
                "SpinningConfig: need 0 <= min_range < max_range");
  detail::check(
      cfg.noise_sigma >= 0.0 && cfg.dropout >= 0.0 && cfg.dropout <= 1.0 && cfg.period > 0.0,
      "SpinningConfig: noise_sigma >= 0, dropout in [0, 1], period > 0");
  const std::size_t nb = cfg.elevations_deg.size();
  const int na = cfg.azimuth_steps;
  std::vector<double> ce(nb), se(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    const double e = cfg.elevations_deg[b] * kPi / 180.0;
    ce[b] = std::cos(e);
    se[b] = std::sin(e);
  }
  std::vector<std::vector<PointXYZIT>> rings(nb);
  std::vector<std::vector<std::uint32_t>> ids(ray_ids ? nb : 0);
  for (auto& r : rings) r.reserve(static_cast<std::size_t>(na));
  const SE3d T0 = traj.pose(t_start);
  for (int j = 0; j < na; ++j) {
    const double dt = cfg.period * j / na;
    const SE3d T = cfg.distortion ? traj.pose(t_start + dt) : T0;
    const double az = kPi - 2.0 * kPi * j / na;
    const double ca = std::cos(az), sa = std::sin(az);
    for (std::size_t b = 0; b < nb; ++b) {
      const std::uint64_t ray = static_cast<std::uint64_t>(b) * static_cast<std::uint64_t>(na) +
                                static_cast<std::uint64_t>(j);
      PointXYZIT p;
      if (!detail::measure(world, T, Vec3d(ce[b] * ca, ce[b] * sa, se[b]), cfg.min_range,
                           cfg.max_range, cfg.noise_sigma, cfg.dropout,
                           counter_hash(seed, frame, ray, 0), dt, p))
        continue;
      rings[b].push_back(p);
      if (ray_ids) ids[b].push_back(static_cast<std::uint32_t>(ray));
    }
  }
  std::vector<PointXYZIT> out;
  std::size_t total = 0;
  for (const auto& r : rings) total += r.size();
  out.reserve(total);
  if (ray_ids) {
    ray_ids->clear();
    ray_ids->reserve(total);
  }
  for (std::size_t b = 0; b < nb; ++b) {
    out.insert(out.end(), rings[b].begin(), rings[b].end());
    if (ray_ids) ray_ids->insert(ray_ids->end(), ids[b].begin(), ids[b].end());
  }
  return out;
}

/// Render one scan of the Livox-like sensor starting at t_start, points in time order. The
/// pattern depends on `frame` (so consecutive scans cover different directions). ray_ids, when
/// given, receives instant * lasers + laser per point.
inline std::vector<PointXYZIT> render_livox(const World& world, const Trajectory& traj,
                                            double t_start, const LivoxConfig& cfg,
                                            std::uint64_t seed, std::uint64_t frame,
                                            std::vector<std::uint32_t>* ray_ids = nullptr) {
  detail::check(cfg.points_per_scan > 0 && cfg.lasers > 0,
                "LivoxConfig: points_per_scan and lasers must be > 0");
  detail::check(cfg.max_elevation_deg > cfg.min_elevation_deg,
                "LivoxConfig: max_elevation_deg must exceed min_elevation_deg");
  detail::check(cfg.min_range >= 0.0 && cfg.max_range > cfg.min_range,
                "LivoxConfig: need 0 <= min_range < max_range");
  detail::check(cfg.noise_sigma >= 0.0 && cfg.dropout >= 0.0 && cfg.dropout <= 1.0 &&
                    cfg.period > 0.0 && cfg.sweep_steps > 0.0,
                "LivoxConfig: noise_sigma >= 0, dropout in [0, 1], period, sweep_steps > 0");
  const int L = cfg.lasers;
  const int M = (cfg.points_per_scan + L - 1) / L;
  const double e0 = cfg.min_elevation_deg * kPi / 180.0;
  const double de = (cfg.max_elevation_deg - cfg.min_elevation_deg) * kPi / 180.0;
  const double golden = 0.6180339887498949;
  const double fr = static_cast<double>(frame);
  const double phase = fr * golden - std::floor(fr * golden);
  std::vector<PointXYZIT> out;
  out.reserve(static_cast<std::size_t>(cfg.points_per_scan));
  if (ray_ids) {
    ray_ids->clear();
    ray_ids->reserve(static_cast<std::size_t>(cfg.points_per_scan));
  }
  const SE3d T0 = traj.pose(t_start);
  for (int j = 0; j < M; ++j) {
    const double dt = cfg.period * j / M;
    const SE3d T = cfg.distortion ? traj.pose(t_start + dt) : T0;
    const double n = fr * M + j;  // global instant: the elevation wave runs on across scans
    for (int l = 0; l < L; ++l) {
      const int ray = j * L + l;
      if (ray >= cfg.points_per_scan) break;
      const double az =
          2.0 * kPi * (static_cast<double>(j) / M + static_cast<double>(l) / L + phase);
      const double w = n / cfg.sweep_steps + static_cast<double>(l) / L;
      const double tri = 1.0 - std::abs(2.0 * (w - std::floor(w)) - 1.0);
      const double el = e0 + de * tri;
      const double c = std::cos(el);
      PointXYZIT p;
      if (!detail::measure(world, T, Vec3d(c * std::cos(az), c * std::sin(az), std::sin(el)),
                           cfg.min_range, cfg.max_range, cfg.noise_sigma, cfg.dropout,
                           counter_hash(seed, frame, static_cast<std::uint64_t>(ray), 1), dt, p))
        continue;
      out.push_back(p);
      if (ray_ids) ray_ids->push_back(static_cast<std::uint32_t>(ray));
    }
  }
  return out;
}

}  // namespace fastlo::sim
