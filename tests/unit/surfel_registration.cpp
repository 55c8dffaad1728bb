// SPDX-License-Identifier: MIT
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/registration/point_to_plane.hpp>

#include <catch2/catch.hpp>

#include "synthetic_scene.hpp"

using namespace fastlo;
using fastlo_test::make_scene;
using fastlo_test::SceneOptions;

namespace {
struct PlainL2 {
  double weight(double) const { return 1.0; }
};
SE3d motion(double tx, double ty, double tz, double yaw_deg, double pitch_deg = 0.3) {
  SE3d T = SE3d::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw_deg * M_PI / 180, Vec3d::UnitZ()) *
                Eigen::AngleAxisd(pitch_deg * M_PI / 180, Vec3d::UnitY()))
                   .toRotationMatrix();
  T.translation() = Vec3d(tx, ty, tz);
  return T;
}
}  // namespace

TEST_CASE("SurfelMap fits planes exactly and marks clutter non-planar", "[surfel]") {
  SceneOptions o;
  o.seed = 3;
  const Cloud world = make_scene(o);
  correspondence::SurfelMap map;
  map.insert(world, Vec3d::Zero());
  REQUIRE(map.size() > 1000);
  REQUIRE(map.num_planar() > map.num_cells() / 2);
  PlaneMatch m;
  // A point 4 cm above the floor, away from walls.
  REQUIRE(map.match(Vec3f(3.1f, -7.3f, 0.04f), m));
  CHECK(std::abs(std::abs(m.normal.z()) - 1.0) < 1e-6);
  CHECK(std::abs(m.residual(Vec3d(3.1, -7.3, 0.04))) == Approx(0.04).margin(1e-5));
  // Far from anything: no match.
  CHECK_FALSE(map.match(Vec3f(3.1f, -7.3f, 20.0f), m));
  // A noise blob is kept but not planar.
  correspondence::SurfelMap blob;
  fastlo_test::Rng rng(5);
  Cloud ball;
  for (int i = 0; i < 2000; ++i)
    ball.emplace_back(Vec3f(0.7f, 0.7f, 0.7f) +
                      Vec3f(rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)));
  blob.insert(ball, Vec3d::Zero());
  CHECK(blob.num_cells() > 0);
  CHECK(blob.num_planar() == 0);
  CHECK_FALSE(blob.match(Vec3f(0.7f, 0.7f, 0.7f), m));
}

TEST_CASE("SurfelMap: a point in a cell without a plane finds the next cell's (nonplanar_weight)",
          "[surfel]") {
  // Cells are 1.5 m (0.5 m voxels, factor 3). Cell x in [0, 1.5) holds a floor at z = 0.1; the
  // next one, x in [1.5, 3), an isotropic blob: occupied, not planar. The query lies in the
  // blob's cell, 0.7 m from the face they share (beyond neighbor_margin, 0.3 m), 0.1 m above
  // the floor's plane.
  Cloud pts;
  for (int i = 0; i < 29; ++i)
    for (int j = 0; j < 29; ++j) pts.emplace_back(0.05f + 0.05f * i, 0.05f + 0.05f * j, 0.1f);
  fastlo_test::Rng rng(11);
  for (int i = 0; i < 3000; ++i)
    pts.emplace_back(static_cast<float>(rng.uniform(1.6, 2.9)),
                     static_cast<float>(rng.uniform(0.1, 1.4)),
                     static_cast<float>(rng.uniform(0.1, 1.4)));
  const Vec3f q(2.2f, 0.7f, 0.2f);
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    correspondence::SurfelMap::Config cfg;
    cfg.nonplanar_weight = bad;
    CHECK_THROWS_WITH(correspondence::SurfelMap(cfg), Catch::Contains("nonplanar_weight"));
  }
  for (const double weight : {0.0, 0.25, 1.0}) {
    correspondence::SurfelMap::Config cfg;
    cfg.nonplanar_weight = weight;
    correspondence::SurfelMap map(cfg);
    map.insert(pts, Vec3d::Zero());
    PlaneFit fit;
    bool planar = true;
    REQUIRE(map.surfel_at(q.cast<double>(), fit, planar));
    REQUIRE_FALSE(planar);  // the blob's cell
    PlaneMatch own;
    REQUIRE(map.match(Vec3f(0.7f, 0.7f, 0.2f), own));  // inside the floor's cell
    REQUIRE(own.quality > 0.5);
    PlaneMatch m;
    const bool found = map.match(q, m);
    CHECK(found == (weight > 0.0));
    if (found) {
      CHECK(m.normal == own.normal);
      CHECK(m.offset == own.offset);
      CHECK(std::abs(m.residual(q.cast<double>())) == Approx(0.1).margin(1e-5));
      CHECK(m.quality == own.quality * weight);  // extrapolated: weighted
      // Within neighbor_margin of the face the neighbour's plane counts in full, as for any
      // point.
      REQUIRE(map.match(Vec3f(1.6f, 0.7f, 0.2f), m));
      CHECK(m.quality == own.quality);
      // A plane answers only within neighbor_margin of the query.
      CHECK_FALSE(map.match(Vec3f(2.2f, 0.7f, 0.45f), m));
    }
  }
}

TEST_CASE("SurfelMap: a match cache gives the answers of a fresh match", "[surfel]") {
  static_assert(correspondence::has_match_cache_v<correspondence::SurfelMap>);
  SceneOptions o;
  o.seed = 4;
  o.clutter_ratio = 0.2;
  const Cloud world = make_scene(o);
  correspondence::SurfelMap map;
  map.insert(world, Vec3d::Zero());
  // Source points queried as the solver queries them: once per iteration, each time moved a
  // little (and now and then by more than a cell), each with its own cache.
  fastlo_test::Rng rng(9);
  std::vector<Vec3f> q(3000);
  for (std::size_t i = 0; i < q.size(); ++i)
    q[i] = world[(i * 7919) % world.size()] +
           Vec3f(static_cast<float>(rng.uniform(-0.3, 0.3)),
                 static_cast<float>(rng.uniform(-0.3, 0.3)),
                 static_cast<float>(rng.uniform(-0.3, 0.3)));
  std::vector<correspondence::SurfelMap::MatchCache> cache(q.size());
  int hits = 0, same_cell = 0, same_faces = 0;
  for (int it = 0; it < 6; ++it) {
    for (std::size_t i = 0; i < q.size(); ++i) {
      const double step = (i % 7 == 0) ? 2.0 : 0.04;
      q[i] += Vec3f(static_cast<float>(rng.uniform(-step, step)),
                    static_cast<float>(rng.uniform(-step, step)),
                    static_cast<float>(rng.uniform(-step, step)));
      const auto before = cache[i];
      PlaneMatch fresh, cached;
      const bool rf = map.match(q[i], fresh);
      const bool rc = map.match(q[i], cached, cache[i]);
      REQUIRE(rf == rc);
      if (it > 0) {
        same_cell += before.key == cache[i].key ? 1 : 0;
        same_faces += before.key == cache[i].key && before.faces == cache[i].faces &&
                              before.faces != correspondence::SurfelMap::MatchCache::kNoFaces
                          ? 1
                          : 0;
      }
      if (!rf) continue;
      ++hits;
      REQUIRE(fresh.normal == cached.normal);
      REQUIRE(fresh.offset == cached.offset);
      REQUIRE(fresh.quality == cached.quality);
      REQUIRE(fresh.planar == cached.planar);
    }
  }
  const int later = 5 * static_cast<int>(q.size());
  CHECK(hits > 6000);
  CHECK(same_cell > later / 2);   // the cache is used: most points stay in their cell ...
  CHECK(same_cell < later);       // ... and some leave it
  CHECK(same_faces > later / 10); // neighbours answered from the cache too
}

TEST_CASE("SurfelMap prunes far tiles and keeps near ones", "[surfel]") {
  correspondence::SurfelMap::Config cfg;
  cfg.max_range = 50.0;
  correspondence::SurfelMap map(cfg);
  SceneOptions o;
  map.insert(make_scene(o), Vec3d::Zero());
  const std::size_t before = map.size();
  PlaneMatch m;
  REQUIRE(map.match(Vec3f(1.0f, 1.0f, 0.02f), m));
  // Move the sensor 500 m away: everything is beyond range.
  map.insert(Cloud{}, Vec3d(500, 0, 0));
  CHECK(map.size() == 0);
  CHECK_FALSE(map.match(Vec3f(1.0f, 1.0f, 0.02f), m));
  map.insert(make_scene(o), Vec3d::Zero());
  CHECK(map.size() == before);
}

TEST_CASE("point-to-plane ICP recovers a known motion exactly without noise", "[icp]") {
  SceneOptions o;
  o.seed = 11;
  correspondence::SurfelMap map;
  map.insert(make_scene(o), Vec3d::Zero());
  const SE3d truth = motion(0.6, -0.25, 0.05, 2.5);
  o.seed = 12;  // different samples of the same surfaces
  const Cloud src = fastlo_test::to_sensor(make_scene(o), truth, 40.0);
  PlainL2 k;
  const RegistrationResult r = register_point_to_plane(src, map, k, SE3d::Identity());
  INFO("status " << to_string(r.status) << " iters " << r.iterations << " inliers " << r.inliers);
  REQUIRE(r.ok());
  CHECK(fastlo_test::rot_err_deg(r.pose, truth) < 0.01);
  CHECK(fastlo_test::trans_err(r.pose, truth) < 1e-3);
  CHECK_FALSE(r.degenerate);
  CHECK(r.inlier_ratio() > 0.8);
}
