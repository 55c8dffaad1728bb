// SPDX-License-Identifier: MIT
#pragma once
/// fastlo::sim - a deterministic LiDAR simulator for tests, benchmarks and the README demo.
/// Not part of the library (it lives in examples/common); accuracy of the geometry and
/// determinism matter more than looks.
///
/// API (details in the headers it includes):
///
///   sim_path.hpp
///     struct PathSegment { start, heading, length, curvature, s0 };
///     class Path {                          // lines and arcs, heading continuous
///       void add(start, heading, length, curvature); void extend(length, curvature);
///       void eval(double s, Vec2d& p, double& heading) const;  // exact, any s
///       Path offset(double lateral) const;  // a lane: sideways, arcs re-radiused
///       Path after(double s) const;
///       PathProjection project(const Vec2d&) const;  // nearest s, lateral, distance
///     };
///   sim_world.hpp (layouts in sim_world_highway.hpp, sim_world_campus.hpp)
///     enum class Layout { city, highway, campus };
///     struct WorldConfig { blocks_x, blocks_y, block_size, street_width, margin,
///                          ground_amplitude, ground_wavelength, ground_cell, grid_cell, city,
///                          park_fraction, pole_spacing, car_density, tree_probability, clutter,
///                          clutter_density, layout, highway_length, route_length,
///                          extra_boxes, extra_cylinders, extra_spheres;
///                          static WorldConfig ground_only(double half_size);
///                          static WorldConfig highway(double length);       // road length, m
///                          static WorldConfig campus(double route_length); };  // route, m
///     struct HighwayLayout { road, lanes, level; lane_offset(lane), edge(), rail(),
///                            surface(s) };  // cross-section and road height
///     class World {
///       World(const WorldConfig&, std::uint64_t seed);
///       bool raycast(const Vec3d& o, const Vec3d& dir_unit, double max_range, double& t) const;
///       bool raycast(const Vec3d& o, const Vec3d& dir_unit, double max_range, Hit& h) const;
///       double ground_height(double x, double y) const;
///       Vec2d crossing(int i, int j) const;   // street crossing centre (i P, j P)
///       const HighwayLayout& highway() const;     // Layout::highway
///       const std::vector<Vec2d>& route() const;  // Layout::campus: closed polygon, CCW
///       double street_pitch() const; boxes(), cylinders(), spheres(), ground(), bounds...
///     };
///   sim_trajectory.hpp
///     struct DriveOptions { speed, speed_variation, variation_cycles, sensor_height,
///                           wheelbase, track, corner_radius };
///     double street_corner_radius(double speed);   // 12 m up to 12 m/s, then up to 20 m
///     struct WalkOptions { speed = 1.35, speed_variation, duration, sensor_height = 1.4,
///                          turn_time_min/max, stops, stop_ramp, stop_hold_min/max,
///                          swing_rate_deg, swing_every, bob_amplitude, bob_frequency,
///                          wobble_deg };
///     struct BodyMotion { stops, swings, waves; paused(t), moving(t), yaw(t), roll(t),
///                         pitch(t), bob(t) };  // a carried sensor's motion on its path
///     class Trajectory {
///       SE3d pose(double t) const;            // T_world_sensor, exact, any t
///       double duration() const;              // one lap (closed, stops included) / end, s
///       double length() const;                // nominal 2-D length, m
///       double arc_length(double t) const;
///       static Trajectory loop(world, bi, bj, nbx, nby, opt);  // CCW rectangle, closed
///       static Trajectory loop_up_to(world, max_length, opt);  // largest centred loop
///       static double loop_length(world, nbx, nby, opt);
///       static Trajectory straight(world, i, j, length, opt);
///       static Trajectory zigzag(world, i, j, length, opt);    // staircase, alternating turns
///       static Trajectory highway(world, opt, lane = -1, start = 150);  // along a lane
///       static Trajectory walk(world, WalkOptions, seed);      // hand-held, around route()
///       static Trajectory from_waypoints(world, waypoints, closed, opt);
///       static Trajectory from_waypoints(world, waypoints, closed, radii, opt);
///       static Trajectory along(world, path, opt);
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
///
///   simulator.hpp
///     struct ScenarioOptions { world, trajectory, speed, frames, period, seed };
///     Scenario make_scenario(const ScenarioOptions&);  // {world, trajectory, kind}: what
///         // fastlo_simulate renders, sized to the recording; throws for a trajectory the
///         // world has no path for (city: loop|straight|zigzag, highway: highway,
///         // campus: walk)
#include "sim_rng.hpp"
#include "sim_sensors.hpp"
#include "sim_trajectory.hpp"
#include "sim_world.hpp"

#include <fastlo/core/lie.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace fastlo::sim {

/// What fastlo_simulate renders: a world and a path through it sized to the recording.
struct ScenarioOptions {
  std::string world = "city";  ///< city, highway or campus
  std::string trajectory;      ///< empty: the world's own (city loop, highway, walk)
  double speed = 0.0;          ///< m/s; 0: the trajectory's default (8, 25, 1.35)
  std::size_t frames = 500;    ///< scans the path must last for
  double period = 0.1;         ///< s per scan
  std::uint64_t seed = 1;
};

struct Scenario {
  World world;
  Trajectory trajectory;
  std::string kind;  ///< the trajectory: loop, straight, zigzag, highway or walk
};

namespace detail {

inline Scenario city_scenario(const ScenarioOptions& o, const std::string& kind, double speed) {
  // Size the city to the drive: the loop stays inside a 6 x 6 city, the open paths need room.
  DriveOptions drive;
  drive.speed = speed;
  drive.corner_radius = street_corner_radius(speed);
  const double drive_length = speed * o.period * static_cast<double>(o.frames + 1);
  WorldConfig wc;
  const double pitch = wc.block_size + wc.street_width;
  if (kind == "straight") {
    wc.blocks_x = static_cast<int>(std::ceil((drive_length + 20.0) / pitch)) + 1;
    wc.blocks_y = 2;
  } else if (kind == "zigzag") {
    const int edges = static_cast<int>(std::ceil(drive_length / (pitch - drive.corner_radius)));
    wc.blocks_x = wc.blocks_y = edges / 2 + 3;  // starts at crossing (1, 1)
  }
  World world(wc, o.seed);
  Trajectory traj = kind == "loop" ? Trajectory::loop_up_to(world, drive_length, drive)
                    : kind == "straight"
                        ? Trajectory::straight(world, 0, 1, drive_length + 10.0, drive)
                        : Trajectory::zigzag(world, 1, 1, drive_length + 10.0, drive);
  return Scenario{std::move(world), std::move(traj), kind};
}

/// The road is as long as the drive plus 150 m behind the start and 300 m ahead of the end.
inline Scenario highway_scenario(const ScenarioOptions& o, double speed) {
  DriveOptions drive;
  drive.speed = speed;
  const double drive_length = speed * o.period * static_cast<double>(o.frames + 1);
  World world(WorldConfig::highway(150.0 + drive_length + 300.0), o.seed);
  Trajectory traj = Trajectory::highway(world, drive, -1, 150.0);
  return Scenario{std::move(world), std::move(traj), "highway"};
}

/// The route is sized so that one lap, stops included, lasts the recording, and the walk's speed
/// is fitted to end it exactly at the last scan; a recording too short for a route of 60 m
/// walks part of one at the requested speed.
inline Scenario campus_scenario(const ScenarioOptions& o, double speed) {
  WalkOptions walk;
  walk.speed = speed;
  const double duration = o.period * static_cast<double>(o.frames);
  const double stopped =
      walk.stops * (walk.stop_ramp + 0.5 * (walk.stop_hold_min + walk.stop_hold_max));
  double route = speed * (duration - stopped);
  const int corners = std::clamp(static_cast<int>(std::lround(route / 14.0)), 5, 12);
  route += 0.5 * speed * corners;  // the rounded corners' shortcut, at ~0.5 s each
  if (route >= 60.0) walk.duration = duration;
  World world(WorldConfig::campus(std::max(route, 60.0)), o.seed);
  Trajectory traj = Trajectory::walk(world, walk, o.seed);
  return Scenario{std::move(world), std::move(traj), "walk"};
}

}  // namespace detail

/// The scenario fastlo_simulate renders; std::invalid_argument (with a message for the command
/// line) for a trajectory that the world has no path for, or a speed out of range.
inline Scenario make_scenario(const ScenarioOptions& o) {
  const std::string kind = !o.trajectory.empty()  ? o.trajectory
                           : o.world == "highway" ? "highway"
                           : o.world == "campus"  ? "walk"
                                                  : "loop";
  const bool street = kind == "loop" || kind == "straight" || kind == "zigzag";
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument("--world " + o.world + " --trajectory " + kind + ": " + why);
  };
  if (o.world == "city" && !street) fail("the city has the street paths loop, straight and zigzag");
  if (o.world == "highway" && kind != "highway")
    fail("the highway world drives its own road: use --trajectory highway (its default)");
  if (o.world == "campus" && kind != "walk")
    fail("the campus world is walked: use --trajectory walk (its default)");
  if (o.world != "city" && o.world != "highway" && o.world != "campus") fail("unknown world");
  const double speed = o.speed > 0.0       ? o.speed
                       : kind == "walk"    ? 1.35
                       : kind == "highway" ? 25.0
                                           : 8.0;
  if (kind == "walk" && (speed < 0.5 || speed > 2.5)) fail("a walk's --speed must be 0.5-2.5 m/s");
  if (o.world == "highway") return detail::highway_scenario(o, speed);
  if (o.world == "campus") return detail::campus_scenario(o, speed);
  return detail::city_scenario(o, kind, speed);
}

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
