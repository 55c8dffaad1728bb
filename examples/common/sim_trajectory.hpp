// SPDX-License-Identifier: MIT
#pragma once
/// Sensor trajectories through a sim::World: T_world_sensor(t) for any t.
///
/// A path is a chain of straight lines and circular arcs in the ground plane (street-grid
/// waypoints with rounded corners, so the heading is continuous), driven at a speed that may
/// vary sinusoidally. The sensor (x forward, y left, z up, like the KITTI Velodyne) rides
/// sensor_height above the ground; pitch and roll follow the ground under four contact points
/// (front/rear at +-wheelbase/2, left/right at +-track/2), so the pose is continuous in t and
/// exact (no sampling): pose(t) can be called per ray for motion distortion.
///
/// Closed paths (loop) are periodic with period duration(); pose(duration()) evaluates the end
/// of the last segment, which coincides with the start to rounding (~1e-13 m).
#include "sim_path.hpp"
#include "sim_rng.hpp"
#include "sim_world.hpp"

#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace fastlo::sim {

/// How the vehicle moves along a path.
struct DriveOptions {
  double speed = 8.0;            ///< m/s, mean
  double speed_variation = 0.0;  ///< relative amplitude a in [0, 1): v(t) = v (1 + a sin(...))
  int variation_cycles = 3;      ///< full speed cycles over the path's nominal duration
  double sensor_height = 1.73;   ///< m above the ground (KITTI's Velodyne)
  double wheelbase = 2.7;        ///< m, front-rear contact distance for pitch
  double track = 1.6;            ///< m, left-right contact distance for roll
  double corner_radius = 12.0;   ///< m, for the street-grid paths
};

/// The corner radius of a street-grid path driven at `speed`: 12 m (DriveOptions' default) up
/// to 12 m/s, then growing so that the lateral acceleration stays at 12 m/s^2, up to 20 m: the
/// widest rounded corner that keeps the vehicle clear of the parked cars at a crossing of the
/// default city (16 m streets).
inline double street_corner_radius(double speed) {
  return std::clamp(speed * speed / 12.0, 12.0, 20.0);
}

/// How a walker carries a handheld sensor around a closed route (Trajectory::walk).
struct WalkOptions {
  double speed = 1.35;            ///< m/s, mean while walking
  double speed_variation = 0.17;  ///< relative, smooth: 1.12-1.58 m/s at the default speed
  double duration = 0.0;          ///< s per lap; > 0: the speed is fitted to it (stops included)
  double sensor_height = 1.4;     ///< m above the ground, hand-held
  double turn_time_min = 2.0;     ///< s per corner at the mean speed (the radius follows)
  double turn_time_max = 3.0;
  int stops = 2;               ///< short stops per lap, evenly spread
  double stop_ramp = 1.0;      ///< s to slow down from walking to standing (and back)
  double stop_hold_min = 1.5;  ///< s standing
  double stop_hold_max = 2.5;
  double swing_rate_deg = 90.0;  ///< peak yaw rate of a look-around (deg/s)
  double swing_every = 3.0;      ///< s, mean pause between look-arounds (never in a turn)
  double bob_amplitude = 0.025;  ///< m, vertical, per step
  double bob_frequency = 1.85;   ///< Hz, steps
  double wobble_deg = 2.0;       ///< peak roll and pitch of the hand (deg)
};

/// A carried sensor's motion on top of its path, closed-form in t: stops (the walker's clock
/// stands still), look-around swings of the yaw, a slow yaw sway, the step bob and the hand's
/// roll/pitch wobble. Stops and swings repeat with `period` (a lap); the waves run on.
struct BodyMotion {
  struct Stop {
    double t0 = 0.0, ramp = 1.0, hold = 1.0;  ///< s: slowing starts at t0, standing for hold
  };
  struct Swing {
    double t0 = 0.0, duration = 4.0, amplitude = 0.5, frequency = 0.4;  ///< s, rad, Hz
  };
  struct Wave {
    double amplitude = 0.0, frequency = 1.0, phase = 0.0;  ///< a sin(2 pi f t + phase)
    double at(double t) const {
      return amplitude * std::sin(2.0 * 3.14159265358979323846 * frequency * t + phase);
    }
  };
  std::vector<Stop> stops;
  std::vector<Swing> swings;
  Wave sway, roll_a, roll_b, pitch_a, pitch_b, bob_wave;
  double height = 1.4;
  double period = 0.0;  ///< s, 0: no repetition

  /// Time not walked before t: the integral of the stops' slow-down profiles (raised-cosine
  /// ramps from 1 to 0 and back), so the walker's clock t - paused(t) is smooth.
  double paused(double t) const {
    t = in_lap(t);
    constexpr double pi = 3.14159265358979323846;
    double sum = 0.0;
    for (const Stop& st : stops) {
      const double u = t - st.t0, r = st.ramp;
      if (u <= 0.0) continue;
      if (u < r) {
        sum += 0.5 * (u - r / pi * std::sin(pi * u / r));
      } else if (u < r + st.hold) {
        sum += 0.5 * r + (u - r);
      } else if (u < 2.0 * r + st.hold) {
        const double v = u - r - st.hold;
        sum += 0.5 * r + st.hold + 0.5 * (v + r / pi * std::sin(pi * v / r));
      } else {
        sum += r + st.hold;
      }
    }
    return sum;
  }

  /// 1 while walking, 0 while standing: d(walker's clock)/dt.
  double moving(double t) const {
    t = in_lap(t);
    constexpr double pi = 3.14159265358979323846;
    double m = 1.0;
    for (const Stop& st : stops) {
      const double u = t - st.t0, r = st.ramp;
      if (u <= 0.0 || u >= 2.0 * r + st.hold) continue;
      if (u < r)
        m -= 0.5 * (1.0 - std::cos(pi * u / r));
      else if (u < r + st.hold)
        m -= 1.0;
      else
        m -= 0.5 * (1.0 + std::cos(pi * (u - r - st.hold) / r));
    }
    return m;
  }

  /// Yaw relative to the path heading: swings (a sinusoid under a sin^2 window) plus the sway.
  double yaw(double t) const {
    const double tl = in_lap(t);
    constexpr double pi = 3.14159265358979323846;
    double y = sway.at(t);
    for (const Swing& sw : swings) {
      const double u = tl - sw.t0;
      if (u <= 0.0 || u >= sw.duration) continue;
      const double w = std::sin(pi * u / sw.duration);
      y += w * w * sw.amplitude * std::sin(2.0 * pi * sw.frequency * u);
    }
    return y;
  }
  double roll(double t) const { return roll_a.at(t) + roll_b.at(t); }
  double pitch(double t) const { return pitch_a.at(t) + pitch_b.at(t); }
  /// The step bob: only while walking.
  double bob(double t) const { return moving(t) * bob_wave.at(t); }

 private:
  double in_lap(double t) const {
    if (period > 0.0 && (t < 0.0 || t > period)) t -= std::floor(t / period) * period;
    return t;
  }
};

class Trajectory {
 public:
  /// A sensor that never moves.
  static Trajectory fixed(const SE3d& pose) {
    Trajectory t;
    t.fixed_ = true;
    t.fixed_pose_ = pose;
    t.duration_ = 0.0;
    return t;
  }

  /// A path through 2-D waypoints with corners rounded to opt.corner_radius. A closed path
  /// starts (and ends) in the middle of its first edge, waypoints[0] -> waypoints[1].
  static Trajectory from_waypoints(const World& world, const std::vector<Vec2d>& wp, bool closed,
                                   const DriveOptions& opt) {
    return from_waypoints(world, wp, closed, std::vector<double>(wp.size(), opt.corner_radius),
                          opt);
  }

  /// As above with its own corner radius at each waypoint (the ends of an open path have none).
  static Trajectory from_waypoints(const World& world, const std::vector<Vec2d>& wp, bool closed,
                                   const std::vector<double>& radius, const DriveOptions& opt) {
    const std::size_t n = wp.size();
    if (n < 2 || (closed && n < 3) || radius.size() != n)
      throw std::invalid_argument(
          "sim_trajectory.hpp: need >= 2 waypoints (3 when closed), one radius each");
    check_speed(opt);
    Trajectory t;
    t.opt_ = opt;
    t.ground_ = world.ground();
    t.closed_ = closed;
    t.path_ = rounded_path(wp, closed, radius);
    t.set_duration(0.0);
    return t;
  }

  /// Drives along a given path (open), from its start.
  static Trajectory along(const World& world, const Path& path, const DriveOptions& opt) {
    if (path.empty()) throw std::invalid_argument("sim_trajectory.hpp: empty path");
    check_speed(opt);
    Trajectory t;
    t.opt_ = opt;
    t.ground_ = world.ground();
    t.path_ = path;
    t.set_duration(0.0);
    return t;
  }

  /// A counter-clockwise rectangle around blocks [bi, bi + nbx) x [bj, bj + nby) of the street
  /// grid, starting mid-way along its southern street heading east. Nominal length
  /// 2 (nbx + nby) P - 4 R (2 - pi/2).
  static Trajectory loop(const World& world, int bi, int bj, int nbx, int nby,
                         const DriveOptions& opt = {}) {
    const WorldConfig& c = world.config();
    if (!c.city || nbx < 1 || nby < 1 || bi < 0 || bj < 0 || bi + nbx > c.blocks_x ||
        bj + nby > c.blocks_y)
      throw std::invalid_argument("sim_trajectory.hpp: loop outside the world's street grid");
    return from_waypoints(world,
                          {world.crossing(bi, bj), world.crossing(bi + nbx, bj),
                           world.crossing(bi + nbx, bj + nby), world.crossing(bi, bj + nby)},
                          true, opt);
  }

  /// Nominal length of loop(world, ., ., nbx, nby, opt).
  static double loop_length(const World& world, int nbx, int nby, const DriveOptions& opt = {}) {
    return 2.0 * (nbx + nby) * world.street_pitch() -
           4.0 * opt.corner_radius * (2.0 - 0.5 * 3.14159265358979323846);
  }

  /// The largest centred rectangular loop not longer than max_length (at least one block).
  static Trajectory loop_up_to(const World& world, double max_length,
                               const DriveOptions& opt = {}) {
    const WorldConfig& c = world.config();
    int best_x = 1, best_y = 1;
    double best_len = loop_length(world, 1, 1, opt);
    for (int nx = 1; nx <= c.blocks_x; ++nx)
      for (int ny = 1; ny <= c.blocks_y; ++ny) {
        const double len = loop_length(world, nx, ny, opt);
        if (len <= max_length && (len > best_len || (len == best_len && nx == ny))) {
          best_len = len;
          best_x = nx;
          best_y = ny;
        }
      }
    return loop(world, (c.blocks_x - best_x) / 2, (c.blocks_y - best_y) / 2, best_x, best_y, opt);
  }

  /// Straight east along street row j from crossing (i, j), `length` metres.
  static Trajectory straight(const World& world, int i, int j, double length,
                             const DriveOptions& opt = {}) {
    const Vec2d a = world.crossing(i, j);
    return from_waypoints(world, {a, a + Vec2d(length, 0.0)}, false, opt);
  }

  /// A staircase from crossing (i, j): one block east, one block north, and so on (turns
  /// alternate left and right), at least `length` metres long.
  static Trajectory zigzag(const World& world, int i, int j, double length,
                           const DriveOptions& opt = {}) {
    const double P = world.street_pitch();
    const int edges = std::max(1, static_cast<int>(std::ceil(length / (P - opt.corner_radius))));
    std::vector<Vec2d> wp{world.crossing(i, j)};
    for (int e = 0; e < edges; ++e) {
      wp.push_back(wp.back() + (e % 2 == 0 ? Vec2d(P, 0.0) : Vec2d(0.0, P)));
    }
    return from_waypoints(world, wp, false, opt);
  }

  /// Along the highway world's road in lane `lane` (-1: the middle lane of three, the outer
  /// of two) of the carriageway for increasing arc length, from `start` metres along the road
  /// (on its first straight). The lane is the road's centre line offset sideways, so the
  /// heading stays continuous and the sensor on the carriageway at any speed.
  static Trajectory highway(const World& world, const DriveOptions& opt = {}, int lane = -1,
                            double start = 150.0) {
    const HighwayLayout& hw = world.highway();
    if (hw.road.empty())
      throw std::invalid_argument("sim_trajectory.hpp: highway() needs a highway world");
    if (lane < 0) lane = std::min(1, hw.lanes - 1);
    if (lane >= hw.lanes)
      throw std::invalid_argument("sim_trajectory.hpp: the highway has " +
                                  std::to_string(hw.lanes) + " lanes each way");
    if (!(start >= 0.0) || start >= hw.road.segments().front().length)
      throw std::invalid_argument(
          "sim_trajectory.hpp: highway start must be on the first straight");
    return along(world, hw.road.offset(hw.lane_offset(lane)).after(start), opt);
  }

  /// A hand-held walk once around the campus world's route (closed: it ends where it starts),
  /// with corners of 2-3 s, smooth speed changes, short stops, look-around swings, step bob and
  /// hand wobble (WalkOptions); everything random comes from `seed`.
  static Trajectory walk(const World& world, const WalkOptions& opt = {}, std::uint64_t seed = 1) {
    const std::vector<Vec2d>& wp = world.route();
    if (wp.size() < 3)
      throw std::invalid_argument("sim_trajectory.hpp: walk() needs a campus world's route");
    if (!(opt.speed > 0.0) || opt.speed_variation < 0.0 || opt.speed_variation >= 1.0 ||
        opt.stops < 0 || !(opt.turn_time_min > 0.0) || opt.turn_time_max < opt.turn_time_min)
      throw std::invalid_argument("sim_trajectory.hpp: bad WalkOptions");
    SplitMix64 rng(counter_hash(seed, 0x77616c6bULL, 0, 0));
    const std::size_t n = wp.size();
    std::vector<double> theta(n), turn_time(n), radius(n);
    double perimeter = 0.0, shortcut = 0.0;  // shortcut: seconds the rounding saves per m/s
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2d u = (wp[i] - wp[(i + n - 1) % n]).normalized();
      const Vec2d v = (wp[(i + 1) % n] - wp[i]).normalized();
      theta[i] = std::abs(std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v)));
      turn_time[i] = rng.uniform(opt.turn_time_min, opt.turn_time_max);
      perimeter += (wp[(i + 1) % n] - wp[i]).norm();
      shortcut += turn_time[i] * (2.0 * std::tan(0.5 * theta[i]) - theta[i]) / theta[i];
    }
    std::vector<BodyMotion::Stop> stops(static_cast<std::size_t>(opt.stops));
    double stopped = 0.0;
    for (auto& st : stops) {
      st.ramp = opt.stop_ramp;
      st.hold = rng.uniform(opt.stop_hold_min, opt.stop_hold_max);
      stopped += st.ramp + st.hold;
    }
    DriveOptions d;
    d.speed = opt.speed;
    d.speed_variation = opt.speed_variation;
    if (opt.duration > 0.0) {
      if (!(opt.duration > stopped + 10.0))
        throw std::invalid_argument("sim_trajectory.hpp: walk duration too short for its stops");
      d.speed = perimeter / (opt.duration - stopped + shortcut);
    }
    for (std::size_t i = 0; i < n; ++i)  // the corner's tangent stays within the campus's bound
      radius[i] = std::min(d.speed * turn_time[i] / theta[i],
                           0.99 * World::kCornerTangent / std::tan(0.5 * theta[i]));
    Trajectory t = from_waypoints(world, wp, true, radius, d);
    t.carried_ = true;
    t.opt_.variation_cycles = std::max(1, static_cast<int>(std::lround(t.nominal_ / 15.0)));
    t.set_duration(stopped);
    t.body_ = walk_body(opt, rng, t.duration_);
    for (std::size_t k = 0; k < stops.size(); ++k) {  // evenly spread, a little jitter
      const double mid = t.duration_ * (k + 1.0) / (stops.size() + 1.0);
      stops[k].t0 =
          mid - stops[k].ramp - 0.5 * stops[k].hold + rng.uniform(-0.03, 0.03) * t.duration_;
    }
    t.body_.stops = stops;
    t.body_.swings = t.place_swings(opt, rng);
    return t;
  }

  /// Nominal duration: one lap of a closed path (with its stops), the end of an open one.
  double duration() const { return duration_; }
  /// Nominal 2-D path length (m).
  double length() const { return path_.length(); }
  bool closed() const { return closed_; }
  const Path& path() const { return path_; }
  const std::vector<PathSegment>& segments() const { return path_.segments(); }
  const DriveOptions& options() const { return opt_; }
  /// The carried sensor's motion on top of the path (empty unless walk()).
  const BodyMotion& body() const { return body_; }

  /// Arc length travelled at time t. Periodic for closed paths; t in [0, duration] maps to
  /// [0, length] without wrapping.
  double arc_length(double t) const {
    if (fixed_) return 0.0;
    if (closed_ && (t < 0.0 || t > duration_)) t -= std::floor(t / duration_) * duration_;
    if (carried_) t -= body_.paused(t);  // walking time: it stands still while stopped
    const double v = opt_.speed, a = opt_.speed_variation;
    double s = v * t;
    if (a != 0.0 && nominal_ > 0.0) {
      const double w = 2.0 * 3.14159265358979323846 * opt_.variation_cycles / nominal_;
      s += v * a / w * (1.0 - std::cos(w * t));
    }
    return s;
  }

  /// T_world_sensor at time t.
  SE3d pose(double t) const {
    if (fixed_) return fixed_pose_;
    double s = arc_length(t);
    if (closed_) s = std::clamp(s, 0.0, path_.length());
    Vec2d p;
    double heading;
    path_.eval(s, p, heading);
    if (carried_) return carried_pose(t, p, heading);
    const Vec2d f(std::cos(heading), std::sin(heading));
    const Vec2d l(-f.y(), f.x());
    const double hw = 0.5 * opt_.wheelbase, ht = 0.5 * opt_.track;
    const Vec2d pf = p + hw * f, pr = p - hw * f, pl = p + ht * l, pri = p - ht * l;
    const double zf = ground_.height(pf.x(), pf.y()), zr = ground_.height(pr.x(), pr.y());
    const double zl = ground_.height(pl.x(), pl.y()), zri = ground_.height(pri.x(), pri.y());
    const Vec3d fwd = Vec3d(f.x(), f.y(), (zf - zr) / opt_.wheelbase).normalized();
    const Vec3d left0(l.x(), l.y(), (zl - zri) / opt_.track);
    const Vec3d up = fwd.cross(left0).normalized();
    const Vec3d left = up.cross(fwd);
    SE3d T = SE3d::Identity();
    T.linear().col(0) = fwd;
    T.linear().col(1) = left;
    T.linear().col(2) = up;
    T.translation() = Vec3d(p.x(), p.y(), 0.25 * (zf + zr + zl + zri) + opt_.sensor_height);
    return T;
  }

 private:
  static void check_speed(const DriveOptions& opt) {
    if (!(opt.speed > 0.0) || opt.speed_variation < 0.0 || opt.speed_variation >= 1.0)
      throw std::invalid_argument("sim_trajectory.hpp: speed must be > 0, variation in [0, 1)");
  }

  /// Nominal durations: moving (length / speed) and in all (plus the time spent stopped).
  void set_duration(double stopped) {
    nominal_ = path_.length() / opt_.speed;
    duration_ = nominal_ + stopped;
  }

  /// Lines between the waypoints joined by arcs of radius[i] tangent to both edges.
  static Path rounded_path(const std::vector<Vec2d>& wp, bool closed,
                           const std::vector<double>& radius) {
    const std::size_t n = wp.size();
    const std::size_t n_edges = closed ? n : n - 1;
    // Tangent length at each waypoint (0 at the ends of an open path).
    std::vector<double> tangent(n, 0.0), turn(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      if (!closed && (i == 0 || i == n - 1)) continue;
      const Vec2d a = wp[(i + n - 1) % n], b = wp[i], c = wp[(i + 1) % n];
      const Vec2d u = (b - a).normalized(), v = (c - b).normalized();
      turn[i] = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
      tangent[i] = radius[i] * std::tan(0.5 * std::abs(turn[i]));
    }
    Path path;
    for (std::size_t e = 0; e < n_edges; ++e) {
      const Vec2d a = wp[e], b = wp[(e + 1) % n];
      const double len = (b - a).norm();
      const Vec2d u = (b - a) / len;
      const double heading = std::atan2(u.y(), u.x());
      const double ta = tangent[e], tb = tangent[(e + 1) % n];
      if (ta + tb > len + 1e-9)
        throw std::invalid_argument("sim_trajectory.hpp: corner_radius too large for edge " +
                                    std::to_string(e));
      const std::size_t j = (e + 1) % n;
      const bool has_corner = closed || j != n - 1;
      if (closed && e == 0) {
        const Vec2d mid = a + 0.5 * len * u;
        path.add(mid, heading, 0.5 * len - tb, 0.0);
      } else {
        path.add(a + ta * u, heading, len - ta - tb, 0.0);
      }
      if (has_corner && turn[j] != 0.0) {
        path.add(b - tb * u, heading, radius[j] * std::abs(turn[j]),
                 (turn[j] > 0.0 ? 1.0 : -1.0) / radius[j]);
      }
    }
    if (closed) {
      const Vec2d a = wp[0], b = wp[1];
      const double len = (b - a).norm();
      const Vec2d u = (b - a) / len;
      path.add(a + tangent[0] * u, std::atan2(u.y(), u.x()), 0.5 * len - tangent[0], 0.0);
    }
    return path;
  }

  /// The walk's waves (sway, wobble, bob): frequencies fixed, phases random.
  static BodyMotion walk_body(const WalkOptions& opt, SplitMix64& rng, double period) {
    constexpr double deg = 3.14159265358979323846 / 180.0, two_pi = 6.283185307179586;
    BodyMotion b;
    b.height = opt.sensor_height;
    b.period = period;
    const double w = opt.wobble_deg * deg;
    b.sway = {5.0 * deg, 0.21, rng.uniform(0.0, two_pi)};
    b.roll_a = {0.55 * w, 0.5 * opt.bob_frequency, rng.uniform(0.0, two_pi)};
    b.roll_b = {0.4 * w, 0.37, rng.uniform(0.0, two_pi)};
    b.pitch_a = {0.45 * w, opt.bob_frequency, rng.uniform(0.0, two_pi)};
    b.pitch_b = {0.5 * w, 0.29, rng.uniform(0.0, two_pi)};
    b.bob_wave = {opt.bob_amplitude, opt.bob_frequency, rng.uniform(0.0, two_pi)};
    return b;
  }

  /// Time at which the walk reaches arc length s (bisection: s(t) never decreases).
  double time_at(double s) const {
    double lo = 0.0, hi = duration_;
    for (int k = 0; k < 60; ++k) {
      const double mid = 0.5 * (lo + hi);
      (arc_length(mid) < s ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }

  /// Look-around swings, one after another with pauses, never during a corner: their yaw rate
  /// adds to the turn's only through the slow sway.
  std::vector<BodyMotion::Swing> place_swings(const WalkOptions& opt, SplitMix64& rng) const {
    constexpr double deg = 3.14159265358979323846 / 180.0;
    std::vector<std::pair<double, double>> corners;
    for (const PathSegment& g : path_.segments())
      if (g.curvature != 0.0)
        corners.emplace_back(time_at(g.s0) - 0.3, time_at(g.s0 + g.length) + 0.3);
    std::vector<BodyMotion::Swing> out;
    double t = rng.uniform(1.0, 3.0);
    while (t < duration_) {
      BodyMotion::Swing sw;
      sw.duration = rng.uniform(3.5, 5.0);
      sw.amplitude = rng.uniform(25.0, 35.0) * deg;
      const double rate = rng.uniform(0.85, 1.0) * opt.swing_rate_deg * deg;
      sw.frequency = rate / (2.0 * 3.14159265358979323846 * sw.amplitude);
      if (t + sw.duration > duration_ - 0.5) break;
      bool moved = false;
      for (const auto& c : corners)
        if (t < c.second && t + sw.duration > c.first) {
          t = c.second;
          moved = true;
        }
      if (moved) continue;
      sw.t0 = t;
      out.push_back(sw);
      t += sw.duration + opt.swing_every * rng.uniform(0.5, 1.5);
    }
    return out;
  }

  /// The carried sensor: at body_.height (plus the step bob) above the ground, level but for
  /// the wobble, looking along the path heading plus the look-around yaw.
  SE3d carried_pose(double t, const Vec2d& p, double heading) const {
    const double yaw = heading + body_.yaw(t);
    const double roll = body_.roll(t), pitch = body_.pitch(t);
    SE3d T = SE3d::Identity();
    T.linear() =
        (Eigen::AngleAxisd(yaw, Vec3d::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3d::UnitY()) *
         Eigen::AngleAxisd(roll, Vec3d::UnitX()))
            .toRotationMatrix();
    T.translation() =
        Vec3d(p.x(), p.y(), ground_.height(p.x(), p.y()) + body_.height + body_.bob(t));
    return T;
  }

  Path path_;
  Ground ground_;
  DriveOptions opt_;
  BodyMotion body_;
  double nominal_ = 0.0;
  double duration_ = 0.0;
  bool closed_ = false;
  bool fixed_ = false;
  bool carried_ = false;
  SE3d fixed_pose_ = SE3d::Identity();
};

}  // namespace fastlo::sim
