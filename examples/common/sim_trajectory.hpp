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
#include "sim_world.hpp"

#include <fastlo/core/types.hpp>

#include <cmath>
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

/// One straight (curvature 0) or circular piece of a 2-D path.
struct PathSegment {
  Vec2d start = Vec2d::Zero();
  double heading = 0.0;    ///< rad at the start
  double length = 0.0;     ///< m
  double curvature = 0.0;  ///< 1/m, positive = left turn
  double s0 = 0.0;         ///< arc length at the start of the segment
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
    const std::size_t n = wp.size();
    if (n < 2 || (closed && n < 3))
      throw std::invalid_argument("sim_trajectory.hpp: need >= 2 waypoints (3 when closed)");
    if (!(opt.speed > 0.0) || opt.speed_variation < 0.0 || opt.speed_variation >= 1.0)
      throw std::invalid_argument("sim_trajectory.hpp: speed must be > 0, variation in [0, 1)");
    Trajectory t;
    t.opt_ = opt;
    t.ground_ = world.ground();
    t.closed_ = closed;
    const std::size_t n_edges = closed ? n : n - 1;
    // Tangent length at each waypoint (0 at the ends of an open path).
    std::vector<double> tangent(n, 0.0), turn(n, 0.0);
    for (std::size_t i = 0; i < n; ++i) {
      if (!closed && (i == 0 || i == n - 1)) continue;
      const Vec2d a = wp[(i + n - 1) % n], b = wp[i], c = wp[(i + 1) % n];
      const Vec2d u = (b - a).normalized(), v = (c - b).normalized();
      turn[i] = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
      tangent[i] = opt.corner_radius * std::tan(0.5 * std::abs(turn[i]));
    }
    const auto add = [&t](const Vec2d& start, double heading, double length, double curvature) {
      if (length <= 0.0) return;
      t.segs_.push_back(PathSegment{start, heading, length, curvature, t.length_});
      t.length_ += length;
    };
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
        add(mid, heading, 0.5 * len - tb, 0.0);
      } else {
        add(a + ta * u, heading, len - ta - tb, 0.0);
      }
      if (has_corner && turn[j] != 0.0) {
        add(b - tb * u, heading, opt.corner_radius * std::abs(turn[j]),
            (turn[j] > 0.0 ? 1.0 : -1.0) / opt.corner_radius);
      }
    }
    if (closed) {
      const Vec2d a = wp[0], b = wp[1];
      const double len = (b - a).norm();
      const Vec2d u = (b - a) / len;
      add(a + tangent[0] * u, std::atan2(u.y(), u.x()), 0.5 * len - tangent[0], 0.0);
    }
    t.duration_ = t.length_ / opt.speed;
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

  /// Nominal duration: one lap of a closed path, the end of an open one.
  double duration() const { return duration_; }
  /// Nominal 2-D path length (m).
  double length() const { return length_; }
  bool closed() const { return closed_; }
  const std::vector<PathSegment>& segments() const { return segs_; }
  const DriveOptions& options() const { return opt_; }

  /// Arc length driven at time t. Periodic for closed paths; t in [0, duration] maps to
  /// [0, length] without wrapping.
  double arc_length(double t) const {
    if (fixed_) return 0.0;
    if (closed_ && (t < 0.0 || t > duration_)) t -= std::floor(t / duration_) * duration_;
    const double v = opt_.speed, a = opt_.speed_variation;
    double s = v * t;
    if (a != 0.0 && duration_ > 0.0) {
      const double w = 2.0 * 3.14159265358979323846 * opt_.variation_cycles / duration_;
      s += v * a / w * (1.0 - std::cos(w * t));
    }
    return s;
  }

  /// T_world_sensor at time t.
  SE3d pose(double t) const {
    if (fixed_) return fixed_pose_;
    double s = arc_length(t);
    if (closed_) s = std::clamp(s, 0.0, length_);
    Vec2d p;
    double heading;
    eval(s, p, heading);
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
  /// Position and heading at arc length s; beyond the ends an open path continues along its
  /// end tangents.
  void eval(double s, Vec2d& p, double& heading) const {
    std::size_t k = 0;
    if (s >= length_) {
      k = segs_.size() - 1;
    } else if (s > 0.0) {
      std::size_t lo = 0, hi = segs_.size() - 1;
      while (lo < hi) {  // last segment with s0 <= s
        const std::size_t mid = (lo + hi + 1) / 2;
        if (segs_[mid].s0 <= s)
          lo = mid;
        else
          hi = mid - 1;
      }
      k = lo;
    }
    const PathSegment& g = segs_[k];
    const double ds = s - g.s0;
    if (g.curvature != 0.0 && (ds < 0.0 || ds > g.length)) {  // beyond a bent open end
      const double de = ds < 0.0 ? 0.0 : g.length;
      eval_in(g, de, p, heading);
      p += (ds - de) * Vec2d(std::cos(heading), std::sin(heading));
      return;
    }
    eval_in(g, ds, p, heading);
  }

  static void eval_in(const PathSegment& g, double ds, Vec2d& p, double& heading) {
    if (g.curvature == 0.0) {
      heading = g.heading;
      p = g.start + ds * Vec2d(std::cos(g.heading), std::sin(g.heading));
      return;
    }
    const double k = g.curvature;
    heading = g.heading + k * ds;
    p = g.start + Vec2d((std::sin(heading) - std::sin(g.heading)) / k,
                        (std::cos(g.heading) - std::cos(heading)) / k);
  }

  std::vector<PathSegment> segs_;
  Ground ground_;
  DriveOptions opt_;
  double length_ = 0.0;
  double duration_ = 0.0;
  bool closed_ = false;
  bool fixed_ = false;
  SE3d fixed_pose_ = SE3d::Identity();
};

}  // namespace fastlo::sim
