// SPDX-License-Identifier: MIT
#pragma once
/// The campus layout of sim::World (included by sim_world.hpp).
///
/// A closed walking route (route(): a counter-clockwise polygon whose corners turn 50-110 deg,
/// left and right) with, around it, low buildings 4-45 m from it, covered walkways (a roof on
/// posts) over a stretch of its longest edges, and beside its edges trees, bushes, benches, low
/// walls and lamp posts, plus trees and bushes scattered between the buildings. Nothing but the
/// walkways' roofs comes within 1.2 m of the path a walk with rounded corners follows: the
/// clearance is measured to the polygon's edges and to each corner's chord between the points
/// kCornerTangent along its edges (Trajectory::walk keeps its corners' tangents shorter).
#include "sim_world.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <vector>

namespace fastlo::sim {

namespace detail {

inline double point_rect_distance(const Vec2d& p, double xa, double xb, double ya, double yb) {
  const double dx = std::max({xa - p.x(), 0.0, p.x() - xb});
  const double dy = std::max({ya - p.y(), 0.0, p.y() - yb});
  return std::hypot(dx, dy);
}

inline double point_segment_distance(const Vec2d& p, const Vec2d& a, const Vec2d& b) {
  const Vec2d ab = b - a;
  const double u = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + u * ab)).norm();
}

/// Whether segment a-b crosses the rectangle (Liang-Barsky clipping).
inline bool segment_hits_rect(const Vec2d& a, const Vec2d& b, double xa, double xb, double ya,
                              double yb) {
  double t0 = 0.0, t1 = 1.0;
  const Vec2d d = b - a;
  const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
  const double q[4] = {a.x() - xa, xb - a.x(), a.y() - ya, yb - a.y()};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0.0)
      t0 = std::max(t0, t);
    else
      t1 = std::min(t1, t);
  }
  return t0 <= t1;
}

inline double segment_rect_distance(const Vec2d& a, const Vec2d& b, double xa, double xb, double ya,
                                    double yb) {
  if (segment_hits_rect(a, b, xa, xb, ya, yb)) return 0.0;
  double d =
      std::min(point_rect_distance(a, xa, xb, ya, yb), point_rect_distance(b, xa, xb, ya, yb));
  for (const Vec2d& c : {Vec2d(xa, ya), Vec2d(xb, ya), Vec2d(xa, yb), Vec2d(xb, yb)})
    d = std::min(d, point_segment_distance(c, a, b));
  return d;
}

inline double segment_distance(const Vec2d& a, const Vec2d& b, const Vec2d& c, const Vec2d& d) {
  const auto cross = [](const Vec2d& u, const Vec2d& v) { return u.x() * v.y() - u.y() * v.x(); };
  const double d1 = cross(b - a, c - a), d2 = cross(b - a, d - a);
  const double d3 = cross(d - c, a - c), d4 = cross(d - c, b - c);
  if (((d1 > 0) != (d2 > 0)) && ((d3 > 0) != (d4 > 0))) return 0.0;
  return std::min({point_segment_distance(a, c, d), point_segment_distance(b, c, d),
                   point_segment_distance(c, a, b), point_segment_distance(d, a, b)});
}

}  // namespace detail

inline void World::build_route() {
  if (!(cfg_.route_length >= 40.0))
    throw std::invalid_argument("sim_world.hpp: WorldConfig: route_length must be >= 40 m");
  SplitMix64 rng = stream(10, 0, 0);
  const int turns = std::clamp(static_cast<int>(std::lround(cfg_.route_length / 14.0)), 5, 12);
  for (int attempt = 0; attempt < 20000; ++attempt)
    if (try_route(rng, turns)) return;
  throw std::runtime_error("sim_world.hpp: found no campus route");
}

/// One random closed route with `n` corners: turns of 50-110 deg (enough of them right turns
/// that the left ones, rescaled, still lie in that range and all add up to one full turn), edge
/// lengths drawn for all but the last two, which close the polygon. False when the draw fails
/// (an edge too short or long, or two edges closer than half the mean edge).
inline bool World::try_route(SplitMix64& rng, int n) {
  constexpr double deg = 3.14159265358979323846 / 180.0;
  const int n_right = std::max(0, static_cast<int>(std::lround((n * 80.0 - 360.0) / 160.0)));
  std::vector<double> key(static_cast<std::size_t>(n)), turn(static_cast<std::size_t>(n));
  for (auto& k : key) k = rng.uniform();
  std::vector<int> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return key[a] < key[b]; });
  double sum_l = 0.0, sum_r = 0.0;
  for (int i = 0; i < n; ++i) {
    const bool right =
        std::find(order.begin(), order.begin() + n_right, i) != order.begin() + n_right;
    turn[i] = (right ? -1.0 : 1.0) * rng.uniform(50.0, 110.0);
    (right ? sum_r : sum_l) += std::abs(turn[i]);
  }
  const double scale = (360.0 + sum_r) / sum_l;
  for (double& t : turn) {
    if (t > 0.0) t *= scale;
    if (std::abs(t) < 50.0 || std::abs(t) > 110.0) return false;
  }
  const double mean = cfg_.route_length / n;
  std::vector<Vec2d> u(static_cast<std::size_t>(n));
  std::vector<double> len(static_cast<std::size_t>(n));
  double heading = 0.0;
  Vec2d sum = Vec2d::Zero();
  for (int i = 0; i < n; ++i) {
    u[i] = Vec2d(std::cos(heading), std::sin(heading));
    heading += turn[i] * deg;
    if (i < n - 2) {
      len[i] = mean * rng.uniform(0.6, 1.4);
      sum += len[i] * u[i];
    }
  }
  Eigen::Matrix2d m;
  m << u[n - 2], u[n - 1];
  const Vec2d last = m.colPivHouseholderQr().solve(-sum);
  len[n - 2] = last.x();
  len[n - 1] = last.y();
  const double total = std::accumulate(len.begin(), len.end(), 0.0);
  for (double& l : len) {
    l *= cfg_.route_length / total;
    if (!(l >= std::max(8.0, 0.45 * mean)) || l > 2.0 * mean) return false;
  }
  std::vector<Vec2d> v{Vec2d::Zero()};
  for (int i = 0; i + 1 < n; ++i) v.push_back(v.back() + len[i] * u[i]);
  for (int i = 0; i < n; ++i)
    for (int j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;  // adjacent across the start
      if (detail::segment_distance(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]) < 0.5 * mean)
        return false;
    }
  route_ = v;
  return true;
}

/// A lower bound of the distance from the rectangle to the walked path (see the header).
inline double World::route_clearance(double xa, double xb, double ya, double yb) const {
  const std::size_t n = route_.size();
  double d = std::numeric_limits<double>::infinity();
  const Vec2d centre(0.5 * (xa + xb), 0.5 * (ya + yb));
  const auto cross = [](const Vec2d& u, const Vec2d& v) { return u.x() * v.y() - u.y() * v.x(); };
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2d& v = route_[i];
    d = std::min(d, detail::segment_rect_distance(v, route_[(i + 1) % n], xa, xb, ya, yb));
    // The corner's arc lies in the triangle (a, v, b) cut off by the tangent points' chord.
    const Vec2d a = v + kCornerTangent * (route_[(i + n - 1) % n] - v).normalized();
    const Vec2d b = v + kCornerTangent * (route_[(i + 1) % n] - v).normalized();
    d = std::min(d, detail::segment_rect_distance(a, b, xa, xb, ya, yb));
    const double s1 = cross(v - a, centre - a), s2 = cross(b - v, centre - v),
                 s3 = cross(a - b, centre - b);
    if ((s1 > 0) == (s2 > 0) && (s2 > 0) == (s3 > 0)) d = 0.0;
  }
  return d;
}

/// Records the rectangle and returns true when it keeps `clearance` from the path and 0.5 m
/// from everything placed before.
inline bool World::place_if_clear(double xa, double xb, double ya, double yb, double clearance) {
  if (route_clearance(xa, xb, ya, yb) < clearance) return false;
  for (const Box& f : footprints_)
    if (xa < f.hi.x() + 0.5 && xb > f.lo.x() - 0.5 && ya < f.hi.y() + 0.5 && yb > f.lo.y() - 0.5)
      return false;
  footprints_.push_back(Box{Vec3d(xa, ya, 0.0), Vec3d(xb, yb, 0.0), 0.0f});
  return true;
}

inline void World::build_campus() {
  const std::size_t n = route_.size();
  std::vector<std::size_t> by_length(n);
  std::iota(by_length.begin(), by_length.end(), std::size_t{0});
  const auto edge_len = [&](std::size_t e) { return (route_[(e + 1) % n] - route_[e]).norm(); };
  std::sort(by_length.begin(), by_length.end(),
            [&](std::size_t a, std::size_t b) { return edge_len(a) > edge_len(b); });
  for (std::size_t k = 0; k < (n >= 8 ? 2u : 1u); ++k) {
    SplitMix64 rng = stream(13, static_cast<int>(by_length[k]), 0);
    add_walkway(by_length[k], rng);
  }
  add_campus_buildings();
  for (std::size_t e = 0; e < n; ++e) {
    SplitMix64 rng = stream(12, static_cast<int>(e), 0);
    add_route_side(e, rng);
  }
  double xa = route_[0].x(), xb = xa, ya = route_[0].y(), yb = ya;
  for (const Vec2d& v : route_) {
    xa = std::min(xa, v.x() - 45.0);
    xb = std::max(xb, v.x() + 45.0);
    ya = std::min(ya, v.y() - 45.0);
    yb = std::max(yb, v.y() + 45.0);
  }
  const int scattered = static_cast<int>((xb - xa) * (yb - ya) / 120.0);
  for (int k = 0; k < scattered; ++k) {
    SplitMix64 rng = stream(14, k, 0);
    const double x = rng.uniform(xa, xb), y = rng.uniform(ya, yb);
    if (rng.chance(0.6)) {
      if (place_if_clear(x - 2.5, x + 2.5, y - 2.5, y + 2.5, 3.0)) add_tree(x, y, rng);
    } else if (place_if_clear(x - 1.4, x + 1.4, y - 1.4, y + 1.4, 2.0)) {
      add_bush(x, y, rng);
    }
  }
}

/// Low buildings (mostly one or two storeys) whose nearest wall is 4-45 m from the route.
inline void World::add_campus_buildings() {
  double xa = route_[0].x(), xb = xa, ya = route_[0].y(), yb = ya;
  for (const Vec2d& v : route_) {
    xa = std::min(xa, v.x());
    xb = std::max(xb, v.x());
    ya = std::min(ya, v.y());
    yb = std::max(yb, v.y());
  }
  const int attempts = 40 + static_cast<int>((xb - xa + 90.0) * (yb - ya + 90.0) / 150.0);
  for (int k = 0; k < attempts; ++k) {
    SplitMix64 rng = stream(11, k, 0);
    const double cx = rng.uniform(xa - 45.0, xb + 45.0), cy = rng.uniform(ya - 45.0, yb + 45.0);
    const double hx = rng.uniform(5.0, 17.0), hy = rng.uniform(4.0, 11.0);
    const double h = rng.chance(0.2) ? rng.uniform(10.0, 16.0) : rng.uniform(4.0, 9.0);
    const float refl = material(rng, 0.25, 0.6);
    const double bx0 = cx - hx, bx1 = cx + hx, by0 = cy - hy, by1 = cy + hy;
    const double clearance = route_clearance(bx0, bx1, by0, by1);
    if (clearance < 4.0 || clearance > 45.0) continue;
    if (!place_if_clear(bx0 - 2.5, bx1 + 2.5, by0 - 2.5, by1 + 2.5, 1.5)) continue;
    add_standing_box(bx0, bx1, by0, by1, h, refl);
  }
}

/// A covered walkway over a stretch of edge e: a roof 3.4 m wide about 3 m up, on posts 1.6 m
/// either side of the path every 3 m.
inline void World::add_walkway(std::size_t e, SplitMix64& rng) {
  const Vec2d a = route_[e], b = route_[(e + 1) % route_.size()];
  const double len = (b - a).norm();
  const PathSegment g{a, std::atan2(b.y() - a.y(), b.x() - a.x()), len, 0.0, 0.0};
  const double s0 = std::max(4.0, rng.uniform(0.1, 0.3) * len);
  const double s1 = std::min(len - 4.0, s0 + rng.uniform(8.0, 16.0));
  if (s1 - s0 < 4.0) return;
  const double roof = rng.uniform(2.8, 3.2);
  add_band(g, s0, s1, Band{-1.7, 1.7, roof, roof + 0.2, 0.4f, 0.1, 1.0, false});
  for (double s = s0 + 0.2; s < s1; s += 3.0)
    for (const double d : {-1.6, 1.6}) {
      const Vec2d p = on_segment(g, s, d);
      add_pole(p.x(), p.y(), 0.09, roof, 0.45f);
    }
  double xa = std::min(a.x(), b.x()), xb = std::max(a.x(), b.x());
  double ya = std::min(a.y(), b.y()), yb = std::max(a.y(), b.y());
  footprints_.push_back(Box{Vec3d(xa - 2.0, ya - 2.0, 0.0), Vec3d(xb + 2.0, yb + 2.0, 0.0), 0.0f});
}

/// Trees, bushes, benches, low walls and lamp posts along both sides of edge e.
inline void World::add_route_side(std::size_t e, SplitMix64& rng) {
  const Vec2d a = route_[e], b = route_[(e + 1) % route_.size()];
  const double len = (b - a).norm();
  const PathSegment g{a, std::atan2(b.y() - a.y(), b.x() - a.x()), len, 0.0, 0.0};
  for (const double side : {-1.0, 1.0}) {
    for (double s = rng.uniform(1.0, 3.0); s < len - 1.0; s += rng.uniform(2.0, 5.0)) {
      const double kind = rng.uniform();
      if (kind < 0.3) {
        const Vec2d p = on_segment(g, s, side * rng.uniform(5.0, 9.0));
        if (place_if_clear(p.x() - 2.5, p.x() + 2.5, p.y() - 2.5, p.y() + 2.5, 2.0))
          add_tree(p.x(), p.y(), rng);
      } else if (kind < 0.55) {
        const Vec2d p = on_segment(g, s, side * rng.uniform(2.9, 4.5));
        if (place_if_clear(p.x() - 1.4, p.x() + 1.4, p.y() - 1.4, p.y() + 1.4, 1.3))
          add_bush(p.x(), p.y(), rng);
      } else if (kind < 0.65) {
        add_bench(on_segment(g, s, side * 2.3), b - a, rng);
      } else if (kind < 0.77) {
        const double d = side * rng.uniform(2.5, 5.0), l = rng.uniform(5.0, 12.0);
        const double h = rng.uniform(0.5, 1.2);
        const double end = std::min(len, s + l);
        bool clear = true;
        for (double u = s; u <= end + 0.5 && clear; u += 0.5) {
          const Vec2d p = on_segment(g, std::min(u, end), d);
          clear = route_clearance(p.x() - 0.3, p.x() + 0.3, p.y() - 0.3, p.y() + 0.3) >= 1.8;
        }
        if (clear) add_band(g, s, end, Band{d - 0.12, d + 0.12, 0.0, h, 0.45f, 0.05, 2.0, true});
      } else if (kind < 0.85) {
        const Vec2d p = on_segment(g, s, side * 1.9);
        if (place_if_clear(p.x() - 0.1, p.x() + 0.1, p.y() - 0.1, p.y() + 0.1, 1.6))
          add_pole(p.x(), p.y(), 0.07, 4.0, 0.5f);
      }
    }
  }
}

/// A bench (seat and backrest) along the nearer axis to the path's direction, backrest away
/// from the path.
inline void World::add_bench(const Vec2d& c, const Vec2d& along, SplitMix64& rng) {
  const bool along_x = std::abs(along.x()) >= std::abs(along.y());
  const double hl = 0.9, hd = 0.25;
  const double xa = c.x() - (along_x ? hl : hd), xb = c.x() + (along_x ? hl : hd);
  const double ya = c.y() - (along_x ? hd : hl), yb = c.y() + (along_x ? hd : hl);
  if (!place_if_clear(xa, xb, ya, yb, 1.2)) return;
  const float refl = material(rng, 0.3, 0.6);
  add_standing_box(xa, xb, ya, yb, 0.45, refl);
  // The backrest on the side away from the route's nearest edge: try both, keep the farther.
  const double t = 0.06;
  const Box back_a = along_x ? Box{Vec3d(xa, yb - t, 0), Vec3d(xb, yb, 0)}
                             : Box{Vec3d(xb - t, ya, 0), Vec3d(xb, yb, 0)};
  const Box back_b = along_x ? Box{Vec3d(xa, ya, 0), Vec3d(xb, ya + t, 0)}
                             : Box{Vec3d(xa, ya, 0), Vec3d(xa + t, yb, 0)};
  const Box& back =
      route_clearance(back_a.lo.x(), back_a.hi.x(), back_a.lo.y(), back_a.hi.y()) >
              route_clearance(back_b.lo.x(), back_b.hi.x(), back_b.lo.y(), back_b.hi.y())
          ? back_a
          : back_b;
  add_standing_box(back.lo.x(), back.hi.x(), back.lo.y(), back.hi.y(), 0.9, refl);
}

}  // namespace fastlo::sim
