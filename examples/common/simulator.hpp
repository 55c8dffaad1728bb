// SPDX-License-Identifier: MIT
#pragma once
/// fastlo::sim - a deterministic LiDAR simulator for tests, benchmarks and the README demo.
/// Not part of the library (it lives in examples/common); accuracy of the geometry and
/// determinism matter more than looks.
///
/// API (details in the headers it includes):
///
///   sim_world.hpp
///     struct WorldConfig { blocks_x, blocks_y, block_size, street_width, margin,
///                          ground_amplitude, ground_wavelength, ground_cell, grid_cell, city,
///                          park_fraction, pole_spacing, car_density, tree_probability, clutter,
///                          clutter_density, extra_boxes, extra_cylinders, extra_spheres;
///                          static WorldConfig ground_only(double half_size); };
///     class World {
///       World(const WorldConfig&, std::uint64_t seed);
///       bool raycast(const Vec3d& o, const Vec3d& dir_unit, double max_range, double& t) const;
///       bool raycast(const Vec3d& o, const Vec3d& dir_unit, double max_range, Hit& h) const;
///       double ground_height(double x, double y) const;
///       Vec2d crossing(int i, int j) const;   // street crossing centre (i P, j P)
///       double street_pitch() const; boxes(), cylinders(), spheres(), ground(), bounds...
///     };
///   sim_trajectory.hpp
///     struct DriveOptions { speed, speed_variation, variation_cycles, sensor_height,
///                           wheelbase, track, corner_radius };
///     class Trajectory {
///       SE3d pose(double t) const;            // T_world_sensor, exact, any t
///       double duration() const;              // one lap (closed) / end (open), s
///       double length() const;                // nominal 2-D length, m
///       static Trajectory loop(world, bi, bj, nbx, nby, opt);  // CCW rectangle, closed
///       static Trajectory loop_up_to(world, max_length, opt);  // largest centred loop
///       static double loop_length(world, nbx, nby, opt);
///       static Trajectory straight(world, i, j, length, opt);
///       static Trajectory zigzag(world, i, j, length, opt);    // staircase, alternating turns
///       static Trajectory from_waypoints(world, waypoints, closed, opt);
///       static Trajectory fixed(const SE3d&);
///     };
///   sim_sensors.hpp
///     struct SpinningConfig { elevations_deg (HDL-64E-like, 64), azimuth_steps = 2000,
///                             min_range = 1, max_range = 120, noise_sigma = 0.01,
///                             dropout = 0.02, period = 0.1, distortion = true };
///     struct LivoxConfig { points_per_scan = 20000, lasers = 4, elevation -7..52 deg,
///                          0.1-40 m, noise_sigma = 0.02, dropout = 0.02, period = 0.1, ... };
///     std::vector<PointXYZIT> render_spinning(const World&, const Trajectory&, double t_start,
///         const SpinningConfig&, std::uint64_t seed, std::uint64_t frame,
///         std::vector<std::uint32_t>* ray_ids = nullptr);
///     std::vector<PointXYZIT> render_livox(...same arguments with LivoxConfig...);
///
/// Scan k of a drive starts at t_k = k * period; point times are offsets in [0, period) from
/// t_k; points are in the sensor frame at their own time. Its ground-truth pose is the sensor's
/// pose at the time the odometry's pose refers to: the middle of the sweep, t_k + period / 2,
/// when the scan is distorted (fastlo::Odometry deskews to the middle of the sweep, as KITTI's
/// poses refer to it), and t_k when it is not (every ray is cast from pose(t_k)). scan_poses()
/// takes that offset.
/// relative_to_first() gives poses with the first scan's sensor frame as world (pose 0 = I).
#include "sim_rng.hpp"
#include "sim_sensors.hpp"
#include "sim_trajectory.hpp"
#include "sim_world.hpp"

#include <fastlo/core/lie.hpp>

#include <vector>

namespace fastlo::sim {

/// Ground-truth poses of scans 0..n-1 (scan k starts at k * period) at offset seconds into
/// each scan, in the world frame.
inline std::vector<SE3d> scan_poses(const Trajectory& traj, std::size_t n, double period = 0.1,
                                    double offset = 0.0) {
  std::vector<SE3d> out;
  out.reserve(n);
  for (std::size_t k = 0; k < n; ++k)
    out.push_back(traj.pose(period * static_cast<double>(k) + offset));
  return out;
}

/// The same poses with the first one's frame as world: T_0^-1 T_k.
inline std::vector<SE3d> relative_to_first(const std::vector<SE3d>& poses) {
  std::vector<SE3d> out;
  out.reserve(poses.size());
  if (poses.empty()) return out;
  const SE3d inv0 = se3::inverse(poses.front());
  out.push_back(SE3d::Identity());  // exactly, not inv0 * T0 rounded
  for (std::size_t k = 1; k < poses.size(); ++k) out.push_back(inv0 * poses[k]);
  return out;
}

}  // namespace fastlo::sim
