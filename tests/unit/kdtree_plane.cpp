// SPDX-License-Identifier: MIT
// KdTreePlaneMap: plane accuracy, rejection of non-planar / far queries, pruning, voxel dedup,
// determinism, and exactness against a brute-force k-NN plane fit (across chunk faces).
#include <fastlo/correspondence/concept.hpp>
#include <fastlo/correspondence/kdtree_plane.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <set>
#include <tuple>
#include <vector>

using fastlo::Cloud;
using fastlo::PlaneMatch;
using fastlo::Vec3d;
using fastlo::Vec3f;
using fastlo::correspondence::KdTreePlaneMap;

static_assert(fastlo::correspondence::is_map_v<KdTreePlaneMap>,
              "KdTreePlaneMap must satisfy the correspondence-policy concept");

namespace {

/// splitmix64: the same numbers on every platform.
struct Rng {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform(double a = 0.0, double b = 1.0) {
    return a + (b - a) * static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0);
  }
  double normal() {
    const double u1 = std::max(uniform(), 1e-300), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
};

struct Plane {
  Vec3d origin, u, v;  // points origin + a u + b v, a in [0, la], b in [0, lb]
  double la, lb;
  Vec3d normal() const { return u.cross(v).normalized(); }
  Vec3d at(double a, double b) const { return origin + a * u + b * v; }
};

/// Floor, two walls and a tilted plane, mutually >= 2 m apart except where floor meets walls.
/// They straddle chunk faces (x = 0, y = 0, x = +-8 for 8 m chunks).
std::vector<Plane> scene_planes() {
  const Vec3d t = Vec3d(0.3, -0.2, 1.0).normalized();
  const Vec3d tu = Vec3d::UnitY().cross(t).normalized();
  const Vec3d tv = t.cross(tu);
  return {
      {Vec3d(-12, -12, 0.0), Vec3d::UnitX(), Vec3d::UnitY(), 24, 24},  // floor z = 0
      {Vec3d(-12, 12, 0.0), Vec3d::UnitX(), Vec3d::UnitZ(), 24, 6},    // wall y = 12
      {Vec3d(12, -12, 0.0), Vec3d::UnitY(), Vec3d::UnitZ(), 24, 6},    // wall x = 12
      {Vec3d(-6, -6, 4.0) - 3.0 * tu - 3.0 * tv, tu, tv, 6, 6},        // tilted, centred z = 4
  };
}

/// Dense samples (~100 per m^2) of the planes with 1 mm noise, in a shuffled order.
Cloud sample_planes(const std::vector<Plane>& planes, std::uint64_t seed) {
  Rng rng{seed};
  Cloud pts;
  for (const Plane& p : planes) {
    const int n = static_cast<int>(p.la * p.lb * 100.0);
    for (int i = 0; i < n; ++i) {
      const Vec3d x = p.at(rng.uniform(0, p.la), rng.uniform(0, p.lb)) +
                      0.001 * Vec3d(rng.normal(), rng.normal(), rng.normal());
      pts.push_back(x.cast<float>());
    }
  }
  for (std::size_t i = pts.size(); i > 1; --i) std::swap(pts[i - 1], pts[rng.next() % i]);
  return pts;
}

/// Random points in a ball (a bush): no plane anywhere inside.
Cloud sample_ball(const Vec3d& c, double r, int n, std::uint64_t seed) {
  Rng rng{seed};
  Cloud pts;
  while (static_cast<int>(pts.size()) < n) {
    const Vec3d d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    if (d.squaredNorm() <= 1.0) pts.push_back((c + r * d).cast<float>());
  }
  return pts;
}

/// Brute-force reference: the k nearest of `pts` to q within radius (strictly), sorted.
std::vector<Vec3f> brute_knn(const Cloud& pts, const Vec3f& q, int k, double radius) {
  std::vector<std::pair<float, Vec3f>> d;
  for (const Vec3f& p : pts) {
    const Vec3f e = p - q;
    const float d2 = e.x() * e.x() + e.y() * e.y() + e.z() * e.z();
    if (d2 < static_cast<float>(radius * radius)) d.emplace_back(d2, p);
  }
  std::sort(d.begin(), d.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Vec3f> out;
  for (int i = 0; i < k && i < static_cast<int>(d.size()); ++i) out.push_back(d[i].second);
  return out;
}

/// Reference PCA plane of the points nb (moments relative to nb[0]); centroid in world frame.
fastlo::PlaneFit fit_points(const std::vector<Vec3f>& nb) {
  Vec3d sum = Vec3d::Zero();
  fastlo::Mat3d outer = fastlo::Mat3d::Zero();
  const Vec3d ref = nb[0].cast<double>();
  for (const Vec3f& p : nb) {
    const Vec3d d = p.cast<double>() - ref;
    sum += d;
    outer += d * d.transpose();
  }
  fastlo::PlaneFit f = fastlo::fit_plane_from_moments(static_cast<double>(nb.size()), sum, outer);
  f.centroid += ref;
  return f;
}

double angle_deg(const Vec3d& a, const Vec3d& b) {
  return std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))) * 180.0 / M_PI;
}

std::size_t distinct_voxels(const Cloud& pts, double voxel) {
  std::set<std::tuple<int, int, int>> s;
  for (const Vec3f& p : pts) {
    const auto k = fastlo::voxel_key(p, 1.0 / voxel);
    s.emplace(k.x, k.y, k.z);
  }
  return s.size();
}

}  // namespace

TEST_CASE("kdtree_plane: a query 5 cm off a plane recovers that plane", "[kdtree_plane]") {
  const bool cache = GENERATE(true, false);
  CAPTURE(cache);
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = cache;
  KdTreePlaneMap map(cfg);
  const auto planes = scene_planes();
  map.insert(sample_planes(planes, 7), Vec3d(0, 0, 1.5));
  REQUIRE(map.size() > 3000);

  Rng rng{99};
  int tested = 0, good = 0;
  for (std::size_t pi = 0; pi < planes.size(); ++pi) {
    const Plane& pl = planes[pi];
    for (int i = 0; i < 100; ++i) {
      // Stay 2 m inside the rectangle, away from edges and from the other planes.
      const Vec3d on = pl.at(rng.uniform(2.0, pl.la - 2.0), rng.uniform(2.0, pl.lb - 2.0));
      if (pi == 0 && (on.x() > 9.5 || on.y() > 9.5)) continue;               // floor near walls
      if ((pi == 1 || pi == 2) && on.z() < 2.0) continue;                     // walls near floor
      if (pi == 0 && (on - Vec3d(-6, -6, 0)).head<2>().norm() < 5.5) continue;  // under tilt
      const Vec3d n = pl.normal();
      const Vec3d q = on + 0.05 * n;
      PlaneMatch m;
      CAPTURE(pi, q.transpose());
      ++tested;
      if (!map.match(q.cast<float>(), m)) continue;
      const double ang = angle_deg(m.normal, n);
      const double res_err = std::abs(std::abs(m.residual(q)) - 0.05);
      good += (ang < 1.0 && res_err < 0.005) ? 1 : 0;
      // Five neighbours that are nearly collinear tilt the normal a little; never much.
      CHECK(ang < 3.0);
      CHECK(res_err < 0.01);
      CHECK(m.quality >= 0.0);
      CHECK(m.quality <= 1.0);
      CHECK(std::abs(m.normal.norm() - 1.0) < 1e-6);
    }
  }
  CAPTURE(tested, good);
  CHECK(tested > 250);
  CHECK(good >= tested * 97 / 100);
}

TEST_CASE("kdtree_plane: non-planar and far queries are rejected", "[kdtree_plane]") {
  const bool cache = GENERATE(true, false);
  const int k = GENERATE(5, 8);
  CAPTURE(cache, k);
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = cache;
  cfg.k = k;
  KdTreePlaneMap map(cfg);
  map.insert(sample_planes(scene_planes(), 3), Vec3d(0, 0, 1.5));
  const Vec3d centre(4.0, -4.0, 4.0);  // 4 m above the floor, far from every plane
  map.insert(sample_ball(centre, 1.5, 20000, 5), Vec3d(0, 0, 1.5));

  SECTION("inside a ball of random points") {
    Rng rng{11};
    int tested = 0, accepted = 0;
    for (int i = 0; i < 400; ++i) {
      Vec3d d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
      if (d.norm() > 1.0) continue;
      const Vec3d q = centre + 0.8 * d;
      PlaneMatch m;
      ++tested;
      accepted += map.match(q.cast<float>(), m) ? 1 : 0;
    }
    CAPTURE(tested, accepted);
    CHECK(tested > 150);
    // Five random neighbours are fairly often nearly coplanar by chance (measured 14-19 %
    // here); eight almost never are.
    if (cfg.k == 5) CHECK(accepted <= tested * 25 / 100);
    else CHECK(accepted == 0);
  }
  SECTION("farther than max_neighbor_distance from every map point") {
    PlaneMatch m;
    // 1.5 m above the floor, far from walls, tilted plane and ball.
    CHECK_FALSE(map.match(Vec3f(4.0f, 4.0f, 1.5f), m));
    CHECK_FALSE(map.match(Vec3f(-4.0f, 4.0f, -1.2f), m));
    CHECK_FALSE(map.match(Vec3f(100.0f, 0.0f, 0.0f), m));
    // The same column 0.3 m above the floor does match, with residual ~0.3.
    REQUIRE(map.match(Vec3f(4.0f, 4.0f, 0.3f), m));
    CHECK(std::abs(std::abs(m.residual(Vec3d(4.0, 4.0, 0.3))) - 0.3) < 0.01);
  }
  SECTION("non-finite queries") {
    PlaneMatch m;
    CHECK_FALSE(map.match(Vec3f(NAN, 0.0f, 0.0f), m));
    CHECK_FALSE(map.match(Vec3f(INFINITY, 0.0f, 0.0f), m));
  }
}

TEST_CASE("kdtree_plane: match equals a brute-force k-NN plane fit", "[kdtree_plane]") {
  // Small chunks (2 m) so that most neighbourhoods cross chunk faces; points arrive in many
  // small keyframes so that trees, unindexed tails and re-indexing are all exercised.
  const bool cache = GENERATE(true, false);
  CAPTURE(cache);
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = cache;
  cfg.chunk_size = 2.0;
  cfg.rebuild_pending = 8;
  cfg.min_planarity = 0.0;
  cfg.max_plane_thickness = 1e9;  // compare the fit itself, not the test
  cfg.max_flatness = 1e9;
  KdTreePlaneMap map(cfg);
  const Cloud pts = sample_planes(scene_planes(), 21);
  const Cloud ball = sample_ball(Vec3d(4.0, -4.0, 4.0), 1.5, 4000, 5);
  Cloud all = pts;
  all.insert(all.end(), ball.begin(), ball.end());
  // The cached planes are exact when every point arrives in one insert; with many keyframes
  // they are refreshed incrementally, so only the query-time mode is exact there.
  const std::size_t batches = cache ? 1 : 40;
  for (std::size_t b = 0; b < batches; ++b) {
    Cloud part(all.begin() + static_cast<long>(all.size() * b / batches),
               all.begin() + static_cast<long>(all.size() * (b + 1) / batches));
    map.insert(part, Vec3d(0, 0, 1.5));
  }
  const Cloud stored = map.points();
  REQUIRE(stored.size() == map.size());

  Rng rng{5};
  int found = 0, checked = 0;
  for (int i = 0; i < 400; ++i) {
    const Vec3f q = (stored[rng.next() % stored.size()].cast<double>() +
                     Vec3d(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4)))
                        .cast<float>();
    Vec3f centre = q;
    if (cache) {  // cached mode: the plane of q's nearest map point
      const auto nn = brute_knn(stored, q, 1, cfg.max_neighbor_distance);
      if (nn.empty()) {
        PlaneMatch m;
        CHECK_FALSE(map.match(q, m));
        continue;
      }
      centre = nn[0];
    }
    const auto nb = brute_knn(stored, centre, cfg.k, cfg.max_neighbor_distance);
    PlaneMatch m;
    const bool ok = map.match(q, m);
    CAPTURE(q.transpose(), nb.size());
    if (static_cast<int>(nb.size()) < cfg.k) {
      CHECK_FALSE(ok);
      continue;
    }
    const fastlo::PlaneFit f = fit_points(nb);
    if (!f.valid || f.planarity() < 1e-3) continue;  // degenerate: normal ill-defined
    ++checked;
    REQUIRE(ok);
    ++found;
    CHECK(angle_deg(m.normal, f.normal) < 1e-3);
    CHECK(std::abs(m.residual(f.centroid)) < 1e-4);
    CHECK(std::abs(m.quality - f.planarity()) < 1e-4);
  }
  CHECK(checked > 300);
  CHECK(found == checked);
}

TEST_CASE("kdtree_plane: planes refreshed over many keyframes are the k-NN fits of the map",
          "[kdtree_plane]") {
  // Cached planes, points arriving in 40 keyframes: a new point's plane is fitted from its k
  // nearest, and an older point is refitted (within its old k-th neighbour distance, or
  // unbounded when points were pruned) when a new point lands in its k-NN ball. Queried at the
  // map point itself, match() returns that point's plane; it must be the brute-force k-NN fit
  // of the final map. The second pass's origin prunes the far side of the scene, so
  // neighbourhoods lose points too. k = 5 refits from the points' neighbour lists (lists that
  // may name a pruned point are dropped for a search), k = 12 (above kMaxListK) by searches.
  const int k = GENERATE(5, 12);
  CAPTURE(k);
  KdTreePlaneMap::Config cfg;
  cfg.k = k;
  cfg.chunk_size = 2.0;
  cfg.rebuild_pending = 8;
  cfg.max_range = 14.0;
  cfg.max_plane_thickness = 1e9;
  cfg.max_flatness = 1e9;
  KdTreePlaneMap map(cfg);
  const Cloud pts = sample_planes(scene_planes(), 23);
  const std::size_t batches = 40;
  for (int pass = 0; pass < 2; ++pass) {
    for (std::size_t b = 0; b < batches; ++b) {
      Cloud part(pts.begin() + static_cast<long>(pts.size() * b / batches),
                 pts.begin() + static_cast<long>(pts.size() * (b + 1) / batches));
      map.insert(part, pass == 0 ? Vec3d(0, 0, 1.5) : Vec3d(-4.0, 2.0, 1.5));
    }
  }
  const Cloud stored = map.points();
  int checked = 0, agree = 0;
  for (std::size_t i = 0; i < stored.size(); i += 3) {
    const auto nb = brute_knn(stored, stored[i], cfg.k, cfg.max_neighbor_distance);
    if (static_cast<int>(nb.size()) < cfg.k) continue;
    const fastlo::PlaneFit f = fit_points(nb);
    if (!f.valid || f.planarity() < 1e-3) continue;
    ++checked;
    PlaneMatch m;
    if (map.match(stored[i], m) && angle_deg(m.normal, f.normal) < 1e-3 &&
        std::abs(m.residual(f.centroid)) < 1e-4)
      ++agree;
  }
  // 99.6 % agree (k = 5: 1590 of 1597, the same with lists as with searches; k = 12: 1578 of
  // 1583). Stale neighbours looked for among the new point's k nearest only: 92 %; not
  // refitted: 21 %; refitted within less than the old k-th distance: 82 %.
  CAPTURE(checked, agree);
  CHECK(checked > 1000);
  CHECK(agree >= 0.98 * checked);
}

TEST_CASE("kdtree_plane: one point per voxel, re-inserting does not grow the map",
          "[kdtree_plane]") {
  KdTreePlaneMap map;
  const Cloud pts = sample_planes(scene_planes(), 8);
  map.insert(pts, Vec3d(0, 0, 1.5));
  const std::size_t n = map.size();
  CHECK(n == distinct_voxels(pts, 0.5));
  CHECK(map.points().size() == n);
  map.insert(pts, Vec3d(0, 0, 1.5));
  CHECK(map.size() == n);
  // Other samples of the same surfaces mostly land in occupied voxels.
  map.insert(sample_planes(scene_planes(), 9), Vec3d(0, 0, 1.5));
  CHECK(map.size() < n + n / 20);
  CHECK(map.size() == distinct_voxels(map.points(), 0.5));
  map.clear();
  CHECK(map.empty());
  PlaneMatch m;
  CHECK_FALSE(map.match(Vec3f(0, 0, 0.05f), m));
}

TEST_CASE("kdtree_plane: pruning removes points beyond max_range", "[kdtree_plane]") {
  KdTreePlaneMap::Config cfg;
  cfg.max_range = 40.0;
  KdTreePlaneMap map(cfg);
  // A 200 m long floor strip y in [-5, 5].
  std::vector<Plane> strip = {{Vec3d(-100, -5, 0), Vec3d::UnitX(), Vec3d::UnitY(), 200, 10}};
  const Cloud pts = sample_planes(strip, 4);
  map.insert(pts, Vec3d(0, 0, 0));
  for (const Vec3f& p : map.points()) REQUIRE(p.cast<double>().norm() <= 40.0);
  const std::size_t n0 = map.size();
  PlaneMatch m;
  REQUIRE(map.match(Vec3f(-30, 0, 0.05f), m));
  REQUIRE(map.match(Vec3f(30, 0, 0.05f), m));
  CHECK_FALSE(map.match(Vec3f(60, 0, 0.05f), m));  // never inserted: beyond range

  // The sensor moves 30 m along x; nothing new is observed.
  const Vec3d o(30, 0, 0);
  const Cloud before = map.points();
  map.insert(Cloud{}, o);
  std::size_t expected = 0;
  for (const Vec3f& p : before) expected += (p.cast<double>() - o).norm() <= 40.0 ? 1 : 0;
  CHECK(map.size() == expected);
  CHECK(map.size() < n0 * 3 / 4);
  for (const Vec3f& p : map.points()) CHECK((p.cast<double>() - o).norm() <= 40.0);
  CHECK_FALSE(map.match(Vec3f(-30, 0, 0.05f), m));
  CHECK_FALSE(map.match(Vec3f(-12, 0, 0.05f), m));
  REQUIRE(map.match(Vec3f(0, 0, 0.05f), m));
  CHECK(std::abs(m.residual(Vec3d(0, 0, 0.05)) * (m.normal.z() > 0 ? 1 : -1) - 0.05) < 0.005);
  REQUIRE(map.match(Vec3f(30, 0, 0.05f), m));

  // Observing the far part now extends the map there.
  map.insert(pts, o);
  REQUIRE(map.match(Vec3f(60, 0, 0.05f), m));
  for (const Vec3f& p : map.points()) CHECK((p.cast<double>() - o).norm() <= 40.0);

  // Moving far away empties the map.
  map.insert(Cloud{}, Vec3d(1000, 0, 0));
  CHECK(map.empty());
  CHECK(map.chunk_count() == 0);
}

TEST_CASE("kdtree_plane: same inserts in the same order give identical matches",
          "[kdtree_plane]") {
  const bool cache = GENERATE(true, false);
  CAPTURE(cache);
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = cache;
  cfg.max_range = 15.0;
  auto build = [&] {
    KdTreePlaneMap map(cfg);
    const Cloud pts = sample_planes(scene_planes(), 17);
    for (int f = 0; f < 8; ++f) {
      Cloud part(pts.begin() + static_cast<long>(pts.size() * f / 8),
                 pts.begin() + static_cast<long>(pts.size() * (f + 1) / 8));
      map.insert(part, Vec3d(-6.0 + 1.5 * f, 0.5 * f, 1.5));
    }
    return map;
  };
  const KdTreePlaneMap a = build();
  const KdTreePlaneMap b = build();
  REQUIRE(a.size() == b.size());
  REQUIRE(a.size() > 1000);
  Rng rng{3};
  int hits = 0;
  for (int i = 0; i < 3000; ++i) {
    const Vec3f q(static_cast<float>(rng.uniform(-12, 12)), static_cast<float>(rng.uniform(-12, 12)),
                  static_cast<float>(rng.uniform(-0.5, 6)));
    PlaneMatch ma, mb;
    const bool ra = a.match(q, ma), rb = b.match(q, mb);
    REQUIRE(ra == rb);
    if (!ra) continue;
    ++hits;
    REQUIRE(ma.normal == mb.normal);
    REQUIRE(ma.offset == mb.offset);
    REQUIRE(ma.quality == mb.quality);
  }
  CHECK(hits > 300);
  const Cloud pa = a.points(), pb = b.points();
  CHECK(std::equal(pa.begin(), pa.end(), pb.begin()));
}

TEST_CASE("kdtree_plane: a match cache gives the answers of the uncached match",
          "[kdtree_plane]") {
  static_assert(fastlo::correspondence::has_match_cache_v<KdTreePlaneMap>);
  KdTreePlaneMap::Config cfg;
  cfg.max_range = 15.0;
  KdTreePlaneMap map(cfg);
  const Cloud pts = sample_planes(scene_planes(), 21);
  for (int f = 0; f < 4; ++f) {
    Cloud part(pts.begin() + static_cast<long>(pts.size() * f / 4),
               pts.begin() + static_cast<long>(pts.size() * (f + 1) / 4));
    map.insert(part, Vec3d(-3.0 + 2.0 * f, 0.0, 1.5));
  }
  // Source points queried as the solver does: once per iteration, each time moved a little
  // (and now and then far, so that the cached neighbour is out of reach or beaten), each with
  // its own cache.
  Rng rng{9};
  std::vector<Vec3f> q(2000);
  for (Vec3f& p : q)
    p = Vec3f(static_cast<float>(rng.uniform(-12, 12)), static_cast<float>(rng.uniform(-12, 12)),
              static_cast<float>(rng.uniform(-0.5, 6)));
  std::vector<KdTreePlaneMap::MatchCache> cache(q.size());
  int hits = 0, kept = 0, answered = 0;
  for (int it = 0; it < 6; ++it) {
    for (std::size_t i = 0; i < q.size(); ++i) {
      const double step = (i % 7 == 0) ? 1.5 : 0.03;
      q[i] += Vec3f(static_cast<float>(rng.uniform(-step, step)),
                    static_cast<float>(rng.uniform(-step, step)),
                    static_cast<float>(rng.uniform(-step, step)));
      const auto before = cache[i];
      PlaneMatch plain, cached;
      const bool rp = map.match(q[i], plain);
      const bool rc = map.match(q[i], cached, cache[i]);
      REQUIRE(rp == rc);
      if (!rp) continue;
      ++hits;
      kept += (before.chunk == cache[i].chunk && before.index == cache[i].index) ? 1 : 0;
      // Answered from the cache without a search: the searched query is still the old one.
      answered += std::equal(before.q, before.q + 3, cache[i].q) && before.safe2 > 0.0f ? 1 : 0;
      REQUIRE(plain.normal == cached.normal);
      REQUIRE(plain.offset == cached.offset);
      REQUIRE(plain.quality == cached.quality);
      REQUIRE(plain.planar == cached.planar);
    }
  }
  CHECK(hits > 2000);
  CHECK(kept > hits / 4);  // the warm start is exercised: many neighbours stay the same
  CHECK(kept < hits);      // ... and many change
  CHECK(answered > hits / 10);  // small steps stay inside the search-free ball
  CHECK(answered < kept);
}

TEST_CASE("kdtree_plane: invalid configuration and input are reported", "[kdtree_plane]") {
  auto make = [](auto edit) {
    KdTreePlaneMap::Config c;
    edit(c);
    return KdTreePlaneMap(c);
  };
  CHECK_THROWS_AS(make([](auto& c) { c.voxel_size = 0.0; }), std::invalid_argument);
  CHECK_THROWS_AS(make([](auto& c) { c.k = 2; }), std::invalid_argument);
  CHECK_THROWS_AS(make([](auto& c) { c.k = 33; }), std::invalid_argument);
  CHECK_THROWS_AS(make([](auto& c) { c.max_neighbor_distance = -1.0; }), std::invalid_argument);
  CHECK_THROWS_AS(make([](auto& c) { c.chunk_size = 0.5; }), std::invalid_argument);
  CHECK_THROWS_AS(make([](auto& c) { c.min_planarity = 1.5; }), std::invalid_argument);
  CHECK_THROWS_WITH(make([](auto& c) { c.leaf_size = 0; }),
                    Catch::Contains("kdtree_plane.hpp") && Catch::Contains("leaf_size"));
  KdTreePlaneMap map;
  CHECK_THROWS_AS(map.insert(Cloud{Vec3f(1, 2, 3)}, Vec3d(NAN, 0, 0)), std::invalid_argument);
  // Non-finite points are skipped, finite ones kept.
  map.insert(Cloud{Vec3f(NAN, 0, 0), Vec3f(1, 2, 3), Vec3f(INFINITY, 1, 1)}, Vec3d::Zero());
  CHECK(map.size() == 1);
}
