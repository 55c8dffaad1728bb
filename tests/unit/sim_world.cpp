// SPDX-License-Identifier: MIT
// The simulator's world: analytic ray hits, the grid against brute force, ground surfaces,
// determinism of world building.
#include <simulator.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>

using namespace fastlo;
using namespace fastlo::sim;

namespace {

/// Nearest hit by testing every primitive and every ground cell (no grid).
bool brute_force(const World& w, const Vec3d& o, const Vec3d& d, double max_range, Hit& hit) {
  double best = max_range;
  Vec3d n = Vec3d::UnitZ();
  float refl = 0.0f;
  bool found = false;
  const Ground& g = w.ground();
  for (int j = 0; j < g.ny(); ++j)
    for (int i = 0; i < g.nx(); ++i) found |= g.intersect_cell(i, j, o, d, best, n);
  const Vec3d inv(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());
  for (const Box& b : w.boxes()) found |= intersect(b, o, d, inv, best, n, refl);
  for (const Cylinder& c : w.cylinders()) found |= intersect(c, o, d, best, n, refl);
  for (const Sphere& s : w.spheres()) found |= intersect(s, o, d, best, n, refl);
  hit.t = best;
  hit.normal = n;
  return found;
}

}  // namespace

TEST_CASE("sim: analytic hits on a box, a cylinder, a sphere and the ground", "[sim]") {
  WorldConfig cfg = WorldConfig::ground_only(60.0);
  cfg.extra_boxes.push_back(Box{Vec3d(30, -2, -1), Vec3d(31, 2, 10), 0.5f});
  cfg.extra_cylinders.push_back(Cylinder{0.0, 10.0, 0.5, -1.0, 6.0, 0.5f});
  cfg.extra_spheres.push_back(Sphere{Vec3d(-20, 0, 5), 2.0, 0.2f});
  const World w(cfg, 3);
  Hit h;
  const Vec3d o(0, 0, 5);
  REQUIRE(w.raycast(o, Vec3d::UnitX(), 100.0, h));
  CHECK(h.t == Approx(30.0).margin(1e-12));
  CHECK((h.normal - Vec3d(-1, 0, 0)).norm() < 1e-12);
  REQUIRE(w.raycast(o, Vec3d::UnitY(), 100.0, h));
  CHECK(h.t == Approx(9.5).margin(1e-12));
  CHECK((h.normal - Vec3d(0, -1, 0)).norm() < 1e-12);
  REQUIRE(w.raycast(o, -Vec3d::UnitX(), 100.0, h));
  CHECK(h.t == Approx(18.0).margin(1e-12));
  CHECK((h.normal - Vec3d(1, 0, 0)).norm() < 1e-12);
  // Straight down onto the cylinder's top cap, and onto the ground beside it.
  REQUIRE(w.raycast(Vec3d(0.2, 10.0, 8.0), -Vec3d::UnitZ(), 100.0, h));
  CHECK(h.t == Approx(2.0).margin(1e-12));
  REQUIRE(w.raycast(Vec3d(3.0, 10.0, 8.0), -Vec3d::UnitZ(), 100.0, h));
  CHECK(h.t == Approx(8.0).margin(1e-12));
  // Oblique ray to the flat ground: t = height / sin(angle).
  const double e = 10.0 * M_PI / 180.0;
  REQUIRE(w.raycast(Vec3d(1, 1, 1.73), Vec3d(std::cos(e), 0.0, -std::sin(e)), 100.0, h));
  CHECK(h.t == Approx(1.73 / std::sin(e)).epsilon(1e-14));
  // Beyond max_range and into the sky: no hit.
  CHECK_FALSE(w.raycast(o, Vec3d::UnitX(), 29.0, h));
  CHECK_FALSE(w.raycast(o, Vec3d(0.6, 0.0, 0.8), 500.0, h));
}

TEST_CASE("sim: grid ray casting equals brute force over all primitives", "[sim]") {
  WorldConfig cfg;
  cfg.blocks_x = 3;
  cfg.blocks_y = 2;
  cfg.margin = 40.0;
  const World w(cfg, 11);
  REQUIRE(w.boxes().size() > 50);
  REQUIRE(w.cylinders().size() > 20);
  REQUIRE(w.spheres().size() > 20);
  SplitMix64 rng(99);
  int hits = 0, misses = 0;
  for (int k = 0; k < 3000; ++k) {
    // Origins in the streets at sensor height, or anywhere above the city; random directions.
    Vec3d o;
    if (k % 2 == 0) {
      const double s = rng.uniform(0.0, cfg.blocks_x * w.street_pitch());
      o = Vec3d(s, w.street_pitch() * rng.integer(0, cfg.blocks_y), 0.0);
      o.z() = w.ground_height(o.x(), o.y()) + 1.73;
    } else {
      o.x() = rng.uniform(w.min_x(), w.max_x());
      o.y() = rng.uniform(w.min_y(), w.max_y());
      o.z() = rng.uniform(50.0, 80.0);
    }
    Vec3d d;
    for (int c = 0; c < 3; ++c) d[c] = rng.normal();  // sequenced: same rays on every compiler
    d.z() = d.z() * (k % 2 == 0 ? 0.3 : 1.0) - (k % 2);
    d.normalize();
    Hit a, b;
    const bool ga = w.raycast(o, d, 150.0, a);
    const bool gb = brute_force(w, o, d, 150.0, b);
    INFO("ray " << k << " o " << o.transpose() << " d " << d.transpose() << " grid " << a.t
                << " brute " << b.t);
    REQUIRE(ga == gb);
    if (ga) {
      ++hits;
      REQUIRE(a.t == Approx(b.t).margin(1e-9));
      REQUIRE((a.normal - b.normal).norm() < 1e-9);
    } else {
      ++misses;
    }
  }
  CHECK(hits > 1000);
  CHECK(misses > 100);
}

TEST_CASE("sim: the ground heightfield is continuous and rays land on it", "[sim]") {
  WorldConfig cfg = WorldConfig::ground_only(100.0);
  cfg.ground_amplitude = 1.5;
  const World w(cfg, 5);
  SplitMix64 rng(1);
  double zmin = 1e9, zmax = -1e9;
  for (int k = 0; k < 2000; ++k) {
    const double x = rng.uniform(-99.0, 99.0), y = rng.uniform(-99.0, 99.0);
    const double z = w.ground_height(x, y);
    zmin = std::min(zmin, z);
    zmax = std::max(zmax, z);
    // Continuity (and slope <= ~7 %) across cell edges and diagonals.
    CHECK(std::abs(w.ground_height(x + 1e-7, y + 1e-7) - z) < 1e-7);
    CHECK(std::abs(w.ground_height(x + 0.5, y) - z) < 0.5 * 0.07);
    // A ray straight down lands exactly on the surface; an oblique one too.
    Hit h;
    REQUIRE(w.raycast(Vec3d(x, y, 20.0), -Vec3d::UnitZ(), 100.0, h));
    CHECK(20.0 - h.t == Approx(z).margin(1e-12));
    const double dx = rng.normal();
    const Vec3d d = Vec3d(dx, rng.normal(), -2.0).normalized();
    REQUIRE(w.raycast(Vec3d(x, y, z + 1.73), d, 100.0, h));
    const Vec3d p = Vec3d(x, y, z + 1.73) + h.t * d;
    CHECK(p.z() == Approx(w.ground_height(p.x(), p.y())).margin(1e-12));
  }
  CHECK(zmax - zmin > 1.0);  // gentle, but not flat
  CHECK(zmax - zmin < 3.1);
}

TEST_CASE("sim: the same seed builds the same world, another seed another one", "[sim]") {
  WorldConfig cfg;
  cfg.blocks_x = cfg.blocks_y = 3;
  const World a(cfg, 42), b(cfg, 42), c(cfg, 43);
  REQUIRE(a.boxes().size() == b.boxes().size());
  REQUIRE(a.spheres().size() == b.spheres().size());
  REQUIRE(a.cylinders().size() == b.cylinders().size());
  CHECK(std::memcmp(a.boxes().data(), b.boxes().data(), a.boxes().size() * sizeof(Box)) == 0);
  CHECK(std::memcmp(a.spheres().data(), b.spheres().data(), a.spheres().size() * sizeof(Sphere)) ==
        0);
  const bool same_c =
      a.boxes().size() == c.boxes().size() &&
      std::memcmp(a.boxes().data(), c.boxes().data(), a.boxes().size() * sizeof(Box)) == 0;
  CHECK_FALSE(same_c);
  CHECK(a.ground_height(100.0, 37.0) == b.ground_height(100.0, 37.0));
  CHECK(a.ground_height(100.0, 37.0) != c.ground_height(100.0, 37.0));
}

TEST_CASE("sim: the street grid is free where the vehicle drives", "[sim]") {
  // No primitive may reach into a 2.5 m-wide corridor along any street centre line at sensor
  // height (cars, poles and trees stay on the kerbs).
  const World w(WorldConfig{}, 7);
  const double P = w.street_pitch();
  const auto in_corridor = [&](double xa, double xb, double ya, double yb) {
    for (int i = 0; i <= w.config().blocks_x; ++i)
      if (xb > i * P - 2.5 && xa < i * P + 2.5) return true;
    for (int j = 0; j <= w.config().blocks_y; ++j)
      if (yb > j * P - 2.5 && ya < j * P + 2.5) return true;
    return false;
  };
  const double lo = -0.5 * w.config().street_width - 2.0, hi = 6 * P - lo;  // city + kerbs
  const auto in_city = [&](double xa, double xb, double ya, double yb) {
    return xb > lo && xa < hi && yb > lo && ya < hi;
  };
  int bad = 0, n = 0;
  const auto count = [&](double xa, double xb, double ya, double yb) {
    ++n;
    if (in_city(xa, xb, ya, yb) && in_corridor(xa, xb, ya, yb)) ++bad;
  };
  for (const Box& b : w.boxes()) count(b.lo.x(), b.hi.x(), b.lo.y(), b.hi.y());
  for (const Cylinder& c : w.cylinders())
    count(c.cx - c.radius, c.cx + c.radius, c.cy - c.radius, c.cy + c.radius);
  for (const Sphere& s : w.spheres())
    count(s.center.x() - s.radius, s.center.x() + s.radius, s.center.y() - s.radius,
          s.center.y() + s.radius);
  REQUIRE(n > 1000);
  CHECK(bad == 0);
}

namespace {

/// A point of the highway's road at arc length s (on its first straight: along x) and lateral
/// offset d, at height z above the road surface.
Vec3d on_road(const World& w, double s, double d, double z) {
  Vec2d p;
  double h;
  w.highway().road.eval(s, p, h);
  const Vec2d q = p + d * Vec2d(-std::sin(h), std::cos(h));
  return Vec3d(q.x(), q.y(), w.highway().surface(s) + z);
}

}  // namespace

TEST_CASE("sim: highway rays hit the guard rail, the median and the road", "[sim][highway]") {
  const World w(WorldConfig::highway(1500.0), 3);
  const HighwayLayout& hw = w.highway();
  REQUIRE(hw.road.segments().size() >= 3);  // straight, curve, straight
  REQUIRE(hw.road.segments()[0].curvature == 0.0);
  REQUIRE(hw.road.segments()[1].curvature != 0.0);
  const double lane = hw.lane_offset(std::min(1, hw.lanes - 1));
  for (const double s : {160.0, 260.0, 420.0}) {
    INFO("s " << s);
    const Vec3d o = on_road(w, s, lane, 0.6);  // beam height (0.45-0.8 m)
    Hit h;
    // Right: the guard rail's beam face, 5 cm inside rail().
    REQUIRE(w.raycast(o, -Vec3d::UnitY(), 100.0, h));
    CHECK(h.t == Approx(hw.rail() - 0.05 + lane).margin(1e-9));
    CHECK((h.normal - Vec3d::UnitY()).norm() < 1e-12);
    // Left: the median barrier (0.25 m either side of the centre line).
    REQUIRE(w.raycast(o, Vec3d::UnitY(), 100.0, h));
    CHECK(h.t == Approx(-lane - 0.25).margin(1e-9));
    // Down: the flat road surface, at the level the layout reports.
    const Vec3d top = on_road(w, s, lane, 1.73);
    REQUIRE(w.raycast(top, -Vec3d::UnitZ(), 100.0, h));
    CHECK(h.t == Approx(1.73).margin(1e-9));
    CHECK(w.ground_height(top.x(), top.y()) == Approx(hw.surface(s)).margin(1e-12));
    // Beside it: the land falls away from the verge (embankment and ditch, >= 1 m below).
    double lowest = 1e9;
    for (double r = hw.edge() + 2.0; r < hw.edge() + 30.0; r += 0.5) {
      const Vec3d q = on_road(w, s, -r, 0.0);
      lowest = std::min(lowest, w.ground_height(q.x(), q.y()));
    }
    CHECK(lowest < hw.surface(s) - 1.0);
  }
}

TEST_CASE("sim: highway gantries and overpasses span the road above the traffic",
          "[sim][highway]") {
  const World w(WorldConfig::highway(3000.0), 5);
  const HighwayLayout& hw = w.highway();
  // Every box high above the road that spans both carriageways is a gantry beam or a deck;
  // a ray straight up from the lane under it hits its underside 5.3-6.6 m above the road
  // (sign panels hang lower than beams).
  int spans = 0;
  const auto& first = hw.road.segments()[0];
  for (const Box& b : w.boxes()) {
    if (b.hi.x() > first.length || b.lo.y() > -hw.edge() || b.hi.y() < hw.edge()) continue;
    const double s = 0.5 * (b.lo.x() + b.hi.x());
    if (b.lo.z() < hw.surface(s) + 5.0) continue;
    ++spans;
    const Vec3d o = on_road(w, s, hw.lane_offset(0), 1.73);
    Hit h;
    REQUIRE(w.raycast(o, Vec3d::UnitZ(), 50.0, h));
    CHECK(h.t + 1.73 > 5.29);
    CHECK(h.t + 1.73 < 6.61);
  }
  CHECK(spans >= 1);
  // Few buildings: the open land has little but trees far from the road.
  int buildings = 0;
  for (const Box& b : w.boxes())
    if ((b.hi.x() - b.lo.x()) * (b.hi.y() - b.lo.y()) > 100.0 && b.hi.z() - b.lo.z() > 4.0 &&
        hw.road.project(Vec2d(0.5 * (b.lo.x() + b.hi.x()), 0.5 * (b.lo.y() + b.hi.y()))).distance >
            hw.rail() + 25.0)
      ++buildings;
  CHECK(buildings <= 8);
}

TEST_CASE("sim: highway and campus worlds are deterministic in the seed", "[sim]") {
  for (const bool highway : {true, false}) {
    INFO((highway ? "highway" : "campus"));
    const WorldConfig cfg = highway ? WorldConfig::highway(1200.0) : WorldConfig::campus(80.0);
    const World a(cfg, 21), b(cfg, 21), c(cfg, 22);
    // Field by field: a Box has padding bytes.
    const auto same = [](const World& u, const World& v) {
      if (u.boxes().size() != v.boxes().size()) return false;
      for (std::size_t k = 0; k < u.boxes().size(); ++k) {
        const Box &p = u.boxes()[k], &q = v.boxes()[k];
        if (p.lo != q.lo || p.hi != q.hi || p.reflectivity != q.reflectivity) return false;
      }
      return true;
    };
    CHECK(a.boxes().size() > 100);
    CHECK(same(a, b));
    CHECK_FALSE(same(a, c));
    // The same scan from the same pose, bit for bit; the other world's differs.
    const Vec3d o = highway ? on_road(a, 300.0, -4.0, 1.73)
                            : Vec3d(0.5 * a.route()[1].x(), 0.0,
                                    a.ground_height(0.5 * a.route()[1].x(), 0.0) + 1.4);
    SE3d T = SE3d::Identity();
    T.translation() = o;
    SpinningConfig sc;
    sc.azimuth_steps = 360;
    const Trajectory still = Trajectory::fixed(T);
    const auto sa = render_spinning(a, still, 0.0, sc, 9, 0);
    const auto sb = render_spinning(b, still, 0.0, sc, 9, 0);
    T.translation().z() = o.z() - a.ground_height(o.x(), o.y()) + c.ground_height(o.x(), o.y());
    const auto scn = render_spinning(c, Trajectory::fixed(T), 0.0, sc, 9, 0);
    REQUIRE(sa.size() > 5000);
    CHECK(sa.size() == sb.size());
    CHECK(std::memcmp(sa.data(), sb.data(), sa.size() * sizeof(sa[0])) == 0);
    CHECK((sa.size() != scn.size() ||
           std::memcmp(sa.data(), scn.data(), sa.size() * sizeof(sa[0])) != 0));
  }
}

TEST_CASE("sim: the campus has low buildings 4-45 m from its route, nothing on the path",
          "[sim][campus]") {
  const World w(WorldConfig::campus(100.0), 4);
  const auto& r = w.route();
  REQUIRE(r.size() >= 5);
  double perimeter = 0.0;
  for (std::size_t i = 0; i < r.size(); ++i) perimeter += (r[(i + 1) % r.size()] - r[i]).norm();
  CHECK(perimeter == Approx(100.0).epsilon(1e-9));
  const auto edge_distance = [&](double xa, double xb, double ya, double yb) {
    double d = 1e9;
    for (std::size_t i = 0; i < r.size(); ++i)
      d = std::min(d,
                   sim::detail::segment_rect_distance(r[i], r[(i + 1) % r.size()], xa, xb, ya, yb));
    return d;
  };
  int buildings = 0, near = 0;
  for (const Box& b : w.boxes()) {
    const double area = (b.hi.x() - b.lo.x()) * (b.hi.y() - b.lo.y());
    const double top =
        b.hi.z() - w.ground_height(0.5 * (b.lo.x() + b.hi.x()), 0.5 * (b.lo.y() + b.hi.y()));
    if (area < 60.0 || top < 3.5) continue;  // not a building
    ++buildings;
    const double d = edge_distance(b.lo.x(), b.hi.x(), b.lo.y(), b.hi.y());
    CHECK(d >= 4.0);
    CHECK(d <= 45.0);
    CHECK(top <= 16.0);
    near += d < 20.0;
  }
  CHECK(buildings >= 6);
  CHECK(near >= 2);
  // Nothing within 1.2 m of the polygon's edges below the walkway roofs (2.8 m up), except the
  // roofs' posts (1.6 m out).
  for (const Box& b : w.boxes()) {
    const double g = w.ground_height(0.5 * (b.lo.x() + b.hi.x()), 0.5 * (b.lo.y() + b.hi.y()));
    if (b.lo.z() > g + 2.5) continue;
    CHECK(edge_distance(b.lo.x(), b.hi.x(), b.lo.y(), b.hi.y()) > 1.2);
  }
  for (const Cylinder& c : w.cylinders())
    CHECK(edge_distance(c.cx - c.radius, c.cx + c.radius, c.cy - c.radius, c.cy + c.radius) > 1.4);
}
