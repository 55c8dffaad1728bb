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
