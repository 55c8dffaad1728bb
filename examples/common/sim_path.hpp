// SPDX-License-Identifier: MIT
#pragma once
/// A 2-D path of straight lines and circular arcs, parameterised by arc length: the shape that
/// sim::Trajectory drives along and that the highway world lays its road on.
///
/// The heading is continuous where the segments join (each starts with the previous one's end
/// heading); the curvature may step. eval() is exact (closed form per segment), so a pose built
/// on it can be evaluated per ray.
#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace fastlo::sim {

using Vec2d = Eigen::Vector2d;

/// One straight (curvature 0) or circular piece of a 2-D path.
struct PathSegment {
  Vec2d start = Vec2d::Zero();
  double heading = 0.0;    ///< rad at the start
  double length = 0.0;     ///< m
  double curvature = 0.0;  ///< 1/m, positive = left turn
  double s0 = 0.0;         ///< arc length at the start of the segment
};

/// Where a point lies relative to a path: the nearest path point's arc length, the signed
/// lateral offset (positive = left of the direction of travel) and the distance.
struct PathProjection {
  double s = 0.0;
  double lateral = 0.0;
  double distance = std::numeric_limits<double>::infinity();
};

class Path {
 public:
  /// Appends a segment (ignored when its length is not positive); the caller keeps the heading
  /// continuous.
  void add(const Vec2d& start, double heading, double length, double curvature) {
    if (length <= 0.0) return;
    segs_.push_back(PathSegment{start, heading, length, curvature, length_});
    length_ += length;
  }

  /// Appends a segment that starts where the path ends, with its end heading.
  void extend(double length, double curvature) {
    if (segs_.empty()) {
      add(Vec2d::Zero(), 0.0, length, curvature);
      return;
    }
    Vec2d p;
    double h;
    eval_in(segs_.back(), segs_.back().length, p, h);
    add(p, h, length, curvature);
  }

  bool empty() const { return segs_.empty(); }
  double length() const { return length_; }
  const std::vector<PathSegment>& segments() const { return segs_; }

  /// The path shifted sideways by `lateral` (positive = left): lines stay lines, an arc of
  /// curvature k becomes one of curvature k / (1 - k lateral), and its length scales by
  /// (1 - k lateral). Needs |lateral| below every arc's radius.
  Path offset(double lateral) const {
    Path out;
    for (const PathSegment& g : segs_) {
      const double scale = 1.0 - g.curvature * lateral;
      const Vec2d left(-std::sin(g.heading), std::cos(g.heading));
      out.add(g.start + lateral * left, g.heading, g.length * scale, g.curvature / scale);
    }
    return out;
  }

  /// The part of the path beyond arc length s, starting at arc length 0.
  Path after(double s) const {
    Path out;
    for (const PathSegment& g : segs_) {
      if (g.s0 + g.length <= s) continue;
      const double cut = std::max(0.0, s - g.s0);
      Vec2d p;
      double h;
      eval_in(g, cut, p, h);
      out.add(p, h, g.length - cut, g.curvature);
    }
    return out;
  }

  /// Position and heading at arc length s; beyond the ends the path continues along its end
  /// tangents.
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

  /// Index of the segment that holds arc length s (clamped to the ends).
  std::size_t segment_at(double s) const {
    std::size_t k = 0;
    while (k + 1 < segs_.size() && segs_[k + 1].s0 <= s) ++k;
    return k;
  }

  /// The nearest point of the path (its ends included, no extension beyond them).
  PathProjection project(const Vec2d& q) const {
    PathProjection best;
    for (const PathSegment& g : segs_) {
      const double ds = std::clamp(local_s(g, q), 0.0, g.length);
      Vec2d p;
      double h;
      eval_in(g, ds, p, h);
      const Vec2d r = q - p;
      const double dist = r.norm();
      if (dist < best.distance) {
        best.distance = dist;
        best.s = g.s0 + ds;
        best.lateral = -std::sin(h) * r.x() + std::cos(h) * r.y();
      }
    }
    return best;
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

 private:
  /// Arc length within g of the point of g's line or circle nearest to q (unclamped; on a
  /// circle, the angle is taken in (-pi, pi] around the segment's middle so that clamping picks
  /// the nearer end).
  static double local_s(const PathSegment& g, const Vec2d& q) {
    const Vec2d f(std::cos(g.heading), std::sin(g.heading));
    if (g.curvature == 0.0) return (q - g.start).dot(f);
    const double r = 1.0 / g.curvature;  // signed: the centre is r to the left
    const Vec2d c = g.start + r * Vec2d(-f.y(), f.x());
    const Vec2d a = g.start - c, b = q - c;
    const double ang = std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));  // CCW from start
    const double sweep = g.length * g.curvature;                             // signed turn
    const double rel = std::remainder(ang - 0.5 * sweep, 2.0 * 3.14159265358979323846);
    return (rel + 0.5 * sweep) / g.curvature;
  }

  std::vector<PathSegment> segs_;
  double length_ = 0.0;
};

}  // namespace fastlo::sim
