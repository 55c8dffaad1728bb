// SPDX-License-Identifier: MIT
#pragma once
/// The highway layout of sim::World (included by sim_world.hpp; see HighwayLayout there).
///
/// The road starts at the origin heading east and alternates long straights with 90 deg curves
/// of 400-800 m radius (left, right, right, left, ...: it winds but keeps heading east), so every
/// straight is axis-aligned: its rails, median and verges are single boxes, as smooth along the
/// road as the real ones, and a scan of a straight constrains the motion along it only through
/// posts, lamps, signs, gantries and overpasses. On the curves, bands (rails, median) are
/// staircases of axis-aligned boxes whose steps are at most 5 cm.
#include "sim_world.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace fastlo::sim {

inline void World::layout_bounds(double& xa, double& xb, double& ya, double& yb) const {
  xa = ya = std::numeric_limits<double>::infinity();
  xb = yb = -xa;
  const auto grow = [&](const Vec2d& p) {
    xa = std::min(xa, p.x());
    xb = std::max(xb, p.x());
    ya = std::min(ya, p.y());
    yb = std::max(yb, p.y());
  };
  double margin = cfg_.margin;
  if (cfg_.layout == Layout::highway) {
    const Path& road = highway_.road;
    for (double s = 0.0; s < road.length() + 10.0; s += 10.0) {
      Vec2d p;
      double h;
      road.eval(std::min(s, road.length()), p, h);
      grow(p);
    }
  } else {
    for (const Vec2d& v : route_) grow(v);
    margin += kCampusReach;
  }
  xa -= margin;
  ya -= margin;
  xb += margin;
  yb += margin;
}

inline void World::build_road() {
  SplitMix64 rng = stream(5, 0, 0);
  highway_.lanes = rng.chance(0.5) ? 3 : 2;
  Path& road = highway_.road;
  road.add(Vec2d::Zero(), 0.0, rng.uniform(500.0, 900.0), 0.0);
  const double turn[4] = {1.0, -1.0, -1.0, 1.0};
  for (int k = 0; road.length() < cfg_.highway_length; ++k) {
    const double radius = rng.uniform(400.0, 800.0);
    road.extend(radius * 0.5 * 3.14159265358979323846, turn[k % 4] / radius);
    road.extend(rng.uniform(500.0, 1400.0), 0.0);
  }
}

/// Road levels: each straight 0.5 m above the highest land along it (an embankment, never a
/// cutting), each curve from one straight's level to the next.
template <class Land>
inline void World::set_road_levels(const Land& land) {
  const auto& segs = highway_.road.segments();
  highway_.level.assign(2 * segs.size(), 0.0);
  for (std::size_t k = 0; k < segs.size(); k += 2) {  // straights: even indices
    double top = -std::numeric_limits<double>::infinity();
    for (double s = 0.0; s <= segs[k].length; s += 10.0) {
      Vec2d p;
      double h;
      Path::eval_in(segs[k], s, p, h);
      top = std::max(top, land(p.x(), p.y()));
    }
    highway_.level[2 * k] = highway_.level[2 * k + 1] = top + 0.5;
  }
  for (std::size_t k = 1; k + 1 < segs.size(); k += 2) {
    highway_.level[2 * k] = highway_.level[2 * k - 1];
    highway_.level[2 * k + 1] = highway_.level[2 * k + 2];
  }
}

/// Ground height beside the road: the road level out to the verge, the embankment down at 1:2
/// to the land, a 0.7 m ditch 4 m wide, then the land (blended over 20 m where the embankment
/// had to be raised to its minimum of 0.3 m).
inline double World::road_profile(double x, double y, double land) const {
  const PathProjection pr = highway_.road.project(Vec2d(x, y));
  const double r = pr.distance;
  const double zr = highway_.surface(pr.s);
  const double flat = highway_.edge() + 2.0;
  if (r <= flat) return zr;
  const double h = std::max(zr - land, 0.3);
  const double toe = flat + 2.0 * h;
  if (r <= toe) return zr - 0.5 * (r - flat);
  const double ditch = toe + 4.0;
  if (r <= ditch) return zr - h - 0.7 * std::sin(3.14159265358979323846 * (r - toe) / 4.0);
  const double w = std::min(1.0, (r - ditch) / 20.0);
  const double ws = w * w * (3.0 - 2.0 * w);
  return (1.0 - ws) * (zr - h) + ws * land;
}

inline void World::add_band(const PathSegment& g, double sa, double sb, const Band& b) {
  double s = sa;
  while (s < sb - 1e-9) {
    Vec2d p;
    double h;
    Path::eval_in(g, s, p, h);
    const double minor = std::min(std::abs(std::cos(h)), std::abs(std::sin(h)));
    double ds = std::min(sb - s, b.max_piece);
    if (minor > 1e-9) ds = std::min(ds, b.step / minor);
    double xa = std::numeric_limits<double>::infinity(), xb = -xa, ya = xa, yb = -xa;
    for (const double u : {s, s + ds}) {
      Vec2d q;
      double hq;
      Path::eval_in(g, u, q, hq);
      const Vec2d left(-std::sin(hq), std::cos(hq));
      for (const double d : {b.da, b.db}) {
        const Vec2d c = q + d * left;
        xa = std::min(xa, c.x());
        xb = std::max(xb, c.x());
        ya = std::min(ya, c.y());
        yb = std::max(yb, c.y());
      }
    }
    if (b.standing) {
      add_standing_box(xa, xb, ya, yb, b.z1, b.refl);
    } else {
      const double g0 = ground_.height(0.5 * (xa + xb), 0.5 * (ya + yb));
      boxes_.push_back(Box{Vec3d(xa, ya, g0 + b.z0), Vec3d(xb, yb, g0 + b.z1), b.refl});
    }
    s += ds;
  }
}

/// A point of segment g at local arc length s and lateral offset d.
inline Vec2d World::on_segment(const PathSegment& g, double s, double d) {
  Vec2d p;
  double h;
  Path::eval_in(g, s, p, h);
  return p + d * Vec2d(-std::sin(h), std::cos(h));
}

/// Guard rails (beam and posts) on both edges and the median barrier along segment k.
inline void World::add_rails(std::size_t k) {
  const PathSegment& g = highway_.road.segments()[k];
  const double rail = highway_.rail();
  const double piece = g.curvature != 0.0 ? 1.0 : 1e9;  // a straight's bands: one box each
  for (const double side : {-1.0, 1.0}) {
    add_band(g, 0.0, g.length,
             Band{side * rail - 0.05, side * rail + 0.05, 0.45, 0.8, 0.55f, 0.05, piece, false});
    for (double s = 2.0; s < g.length; s += 4.0) {
      const Vec2d p = on_segment(g, s, side * (rail + 0.12));
      add_pole(p.x(), p.y(), 0.06, 0.75, 0.5f);
    }
  }
  add_band(g, 0.0, g.length, Band{-0.25, 0.25, -0.3, 0.81, 0.35f, 0.05, piece, false});
}

/// Gantries, overpasses and signs along straight k (every few hundred metres).
inline void World::add_straight_features(std::size_t k, SplitMix64& rng) {
  const PathSegment& g = highway_.road.segments()[k];
  double s = k == 0 ? rng.uniform(200.0, 400.0) : rng.uniform(80.0, 300.0);
  while (s < g.length - 80.0) {
    const double kind = rng.uniform();
    if (kind < 0.55) {
      add_gantry(g, s, rng);
    } else {
      add_overpass(g, s);
    }
    s += rng.uniform(400.0, 900.0);
  }
  for (double u = rng.uniform(60.0, 250.0); u < g.length - 20.0; u += rng.uniform(250.0, 500.0)) {
    add_sign(g, u, -1);
    add_sign(g, u + 30.0, 1);
  }
}

/// A beam across the road on two posts beyond the rails, with sign panels over each
/// carriageway facing its traffic.
inline void World::add_gantry(const PathSegment& g, double s, SplitMix64& rng) {
  const double w = highway_.rail() + 1.0;
  const double road = HighwayLayout::kInner + HighwayLayout::kLaneWidth * highway_.lanes;
  for (const double side : {-1.0, 1.0})
    add_band(g, s - 0.3, s + 0.3,
             Band{side * w - 0.3, side * w + 0.3, 0.0, 7.6, 0.45f, 0.05, 1e9, true});
  add_band(g, s - 0.4, s + 0.4, Band{-w - 0.3, w + 0.3, 6.6, 7.6, 0.45f, 0.05, 1e9, false});
  const double split = rng.uniform(0.4, 0.6);
  const double a = HighwayLayout::kInner, m = a + split * (road - a);
  for (const double side : {-1.0, 1.0}) {
    const double face = side < 0.0 ? s - 0.55 : s + 0.43;  // the side its traffic comes from
    add_band(g, face, face + 0.12, Band{side * a, side * (m - 0.3), 5.3, 7.5, 0.8f});
    add_band(g, face, face + 0.12, Band{side * (m + 0.3), side * road, 5.3, 7.5, 0.8f});
  }
}

/// A bridge deck crossing above the road, 12 m wide, on columns in the median and beyond the
/// rails, with solid abutments further out and parapets along its edges.
inline void World::add_overpass(const PathSegment& g, double s) {
  const double rail = highway_.rail(), half = rail + 40.0;
  add_band(g, s - 6.0, s + 6.0, Band{-half, half, 5.6, 6.7, 0.35f});
  add_band(g, s - 6.0, s - 5.7, Band{-half, half, 6.7, 7.7, 0.35f});
  add_band(g, s + 5.7, s + 6.0, Band{-half, half, 6.7, 7.7, 0.35f});
  for (const double d : {-(rail + 2.5), 0.0, rail + 2.5})
    for (const double u : {s - 3.5, s + 3.5})
      add_band(g, u - 0.4, u + 0.4, Band{d - 0.4, d + 0.4, 0.0, 5.6, 0.35f, 0.05, 1e9, true});
  for (const double side : {-1.0, 1.0})
    add_band(g, s - 6.0, s + 6.0,
             Band{side * (rail + 12.0), side * half, 0.0, 5.6, 0.3f, 0.05, 1e9, true});
}

/// A sign beyond the rail on one side (-1: right of the direction of increasing arc length),
/// facing that side's traffic, on two posts.
inline void World::add_sign(const PathSegment& g, double s, int side) {
  const double a = side * (highway_.rail() + 1.5), b = side * (highway_.rail() + 4.0);
  const double face = side < 0 ? s : s - 0.1;
  add_band(g, face, face + 0.1, Band{std::min(a, b), std::max(a, b), 2.0, 3.6, 0.8f});
  for (const double d : {a, b}) {
    const Vec2d p = on_segment(g, s, d);
    add_pole(p.x(), p.y(), 0.06, 3.6, 0.5f);
  }
}

/// Sparse lamp posts beyond the rails, alternating sides; on a straight each has an arm over
/// the shoulder.
inline void World::add_lamps(std::size_t k, SplitMix64& rng) {
  const PathSegment& g = highway_.road.segments()[k];
  const double rail = highway_.rail();
  double side = rng.chance(0.5) ? 1.0 : -1.0;
  for (double s = rng.uniform(20.0, 120.0); s < g.length; s += rng.uniform(80.0, 160.0)) {
    const Vec2d p = on_segment(g, s, side * (rail + 1.5));
    add_pole(p.x(), p.y(), 0.1, 10.0, 0.5f);
    if (g.curvature == 0.0) {
      const double a = side * (rail - 1.5), b = side * (rail + 1.4);
      add_band(g, s - 0.08, s + 0.08, Band{std::min(a, b), std::max(a, b), 9.8, 10.0, 0.5f});
    }
    side = -side;
  }
}

/// Open land beside 100 m of road: now and then a tree far from it, rarely a farm building.
inline void World::add_highway_scenery(SplitMix64& rng, int chunk) {
  const Path& road = highway_.road;
  const double rail = highway_.rail();
  const auto beside = [&](double lateral) {
    const double s = std::min(road.length(), 100.0 * chunk + rng.uniform(0.0, 100.0));
    const double side = rng.chance(0.5) ? 1.0 : -1.0;
    const std::size_t k = road.segment_at(s);
    return on_segment(road.segments()[k], s - road.segments()[k].s0, side * lateral);
  };
  if (rng.chance(0.4)) {
    const Vec2d p = beside(rng.uniform(rail + 25.0, rail + 100.0));
    if (road.project(p).distance > rail + 20.0) add_tree(p.x(), p.y(), rng);
  }
  if (rng.chance(0.06)) {
    const Vec2d c = beside(rng.uniform(60.0, 90.0));
    const double hx = rng.uniform(6.0, 20.0), hy = rng.uniform(5.0, 15.0);
    const double h = rng.uniform(5.0, 12.0);
    const float refl = material(rng, 0.2, 0.6);
    if (road.project(c).distance - std::hypot(hx, hy) > rail + 25.0)
      add_standing_box(c.x() - hx, c.x() + hx, c.y() - hy, c.y() + hy, h, refl);
  }
}

inline void World::build_highway() {
  const auto& segs = highway_.road.segments();
  for (std::size_t k = 0; k < segs.size(); ++k) {
    add_rails(k);
    SplitMix64 features = stream(7, static_cast<int>(k), 0);
    if (segs[k].curvature == 0.0) add_straight_features(k, features);
    SplitMix64 lamps = stream(8, static_cast<int>(k), 0);
    add_lamps(k, lamps);
  }
  const int chunks = static_cast<int>(std::ceil(highway_.road.length() / 100.0));
  for (int c = 0; c < chunks; ++c) {
    SplitMix64 rng = stream(9, c, 0);
    add_highway_scenery(rng, c);
  }
}

}  // namespace fastlo::sim
