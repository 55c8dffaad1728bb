// SPDX-License-Identifier: MIT
// Every correspondence policy x robust kernel recovers a known rigid motion on a synthetic scene.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/kernel/cauchy.hpp>
#include <fastlo/kernel/geman_mcclure.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/l2.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/kernel/tukey.hpp>
#include <fastlo/kernel/welsch.hpp>
#include <fastlo/registration/point_to_plane.hpp>

#include <catch2/catch.hpp>

#include <tuple>

#include "synthetic_scene.hpp"

using namespace fastlo;
using fastlo_test::make_scene;
using fastlo_test::SceneOptions;

namespace {
struct ReverseReduction {
  template <class F>
  void for_each_chunk(std::size_t n, F&& f) const {
    for (std::size_t i = n; i-- > 0;) f(i);
  }
};

SE3d known_motion() {
  SE3d T = SE3d::Identity();
  T.linear() = (Eigen::AngleAxisd(3.0 * M_PI / 180, Vec3d::UnitZ()) *
                Eigen::AngleAxisd(0.5 * M_PI / 180, Vec3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Vec3d(0.5, 0.2, -0.04);
  return T;
}

/// Fills map with the synthetic scene (noise map_noise) and returns another sampling of it
/// (seed, noise src_noise), seen from the sensor at known_motion().
template <class Map>
Cloud map_and_scan(Map& map, double map_noise, std::uint64_t seed, double src_noise) {
  SceneOptions o;
  o.noise = map_noise;
  map.insert(make_scene(o), Vec3d::Zero());
  o.seed = seed;
  o.noise = src_noise;
  return fastlo_test::to_sensor(make_scene(o), known_motion(), 40.0);
}

template <class Map, class Kernel>
RegistrationResult run(double noise, double outlier_ratio, std::uint64_t seed) {
  SceneOptions o;
  o.seed = seed;
  o.noise = noise;
  Map map;
  map.insert(make_scene(o), Vec3d::Zero());
  const SE3d truth = known_motion();
  o.seed = seed + 1000;
  Cloud src = fastlo_test::to_sensor(make_scene(o), truth, 40.0);
  // Gross outliers: points scattered in the sensor's surroundings, on no surface.
  fastlo_test::Rng rng(seed * 31 + 7);
  const std::size_t n_out = static_cast<std::size_t>(outlier_ratio / (1.0 - outlier_ratio) *
                                                     static_cast<double>(src.size()));
  for (std::size_t i = 0; i < n_out; ++i) {
    const Vec3f p = src[rng.next() % src.size()];
    src.push_back(p + Vec3f(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)));
  }
  Kernel k;
  RegistrationConfig rc;
  return register_point_to_plane(src, map, k, SE3d::Identity(), rc);
}
}  // namespace

using Combos = std::tuple<
    std::pair<correspondence::SurfelMap, kernel::L2>, std::pair<correspondence::SurfelMap, kernel::Huber>,
    std::pair<correspondence::SurfelMap, kernel::Cauchy>,
    std::pair<correspondence::SurfelMap, kernel::GemanMcClure>,
    std::pair<correspondence::SurfelMap, kernel::Tukey>, std::pair<correspondence::SurfelMap, kernel::Welsch>,
    std::pair<correspondence::SurfelMap, kernel::Pko>,
    std::pair<correspondence::KdTreePlaneMap, kernel::L2>,
    std::pair<correspondence::KdTreePlaneMap, kernel::Huber>,
    std::pair<correspondence::KdTreePlaneMap, kernel::Cauchy>,
    std::pair<correspondence::KdTreePlaneMap, kernel::GemanMcClure>,
    std::pair<correspondence::KdTreePlaneMap, kernel::Tukey>,
    std::pair<correspondence::KdTreePlaneMap, kernel::Welsch>,
    std::pair<correspondence::KdTreePlaneMap, kernel::Pko>>;

TEMPLATE_LIST_TEST_CASE("policy x kernel: exact recovery without noise", "[registration]", Combos) {
  using Map = typename TestType::first_type;
  using Kernel = typename TestType::second_type;
  const SE3d truth = known_motion();
  const RegistrationResult r = run<Map, Kernel>(0.0, 0.0, 21);
  INFO("status " << to_string(r.status) << " iterations " << r.iterations << " inliers "
                 << r.inliers << "/" << r.source_points);
  REQUIRE(r.ok());
  CHECK(fastlo_test::rot_err_deg(r.pose, truth) < 0.01);
  CHECK(fastlo_test::trans_err(r.pose, truth) < 1e-3);
  CHECK_FALSE(r.degenerate);
}

TEMPLATE_LIST_TEST_CASE("policy x kernel: 2 cm noise and 20 % gross outliers", "[registration]",
                        Combos) {
  using Map = typename TestType::first_type;
  using Kernel = typename TestType::second_type;
  const SE3d truth = known_motion();
  const RegistrationResult r = run<Map, Kernel>(0.02, 0.2, 33);
  const double rot = fastlo_test::rot_err_deg(r.pose, truth);
  const double tra = fastlo_test::trans_err(r.pose, truth);
  INFO("rot " << rot << " deg, trans " << tra << " m, inliers " << r.inliers);
  REQUIRE(r.ok());
  CHECK(rot < 0.1);
  CHECK(tra < 0.02);
}

namespace {
template <class Map>
void robust_beats_l2() {
  // Outliers that do find a plane: 30 % of points displaced 0.3-0.8 m along random directions.
  const SE3d truth = known_motion();
  auto err = [&](auto kernel_tag) {
    using K = decltype(kernel_tag);
    SceneOptions o;
    o.seed = 5;
    o.noise = 0.02;
    Map map;
    map.insert(make_scene(o), Vec3d::Zero());
    o.seed = 6;
    Cloud src = fastlo_test::to_sensor(make_scene(o), truth, 40.0);
    fastlo_test::Rng rng(99);
    for (Vec3f& p : src) {
      if (rng.uniform() < 0.3) {
        // A one-sided bias: outliers pushed up, as from vegetation above the ground.
        p.z() += static_cast<float>(rng.uniform(0.15, 0.6));
      }
    }
    K k;
    RegistrationConfig rc;
    rc.min_correspondence_distance = 0.5;  // a loose gate floor: the kernel has to deal with them
    const RegistrationResult r = register_point_to_plane(src, map, k, SE3d::Identity(), rc);
    return fastlo_test::trans_err(r.pose, truth);
  };
  const double e_l2 = err(kernel::L2{});
  const double e_huber = err(kernel::Huber{});
  const double e_cauchy = err(kernel::Cauchy{});
  const double e_gm = err(kernel::GemanMcClure{});
  const double e_tukey = err(kernel::Tukey{});
  const double e_pko = err(kernel::Pko{});
  INFO("L2 " << e_l2 << " Huber " << e_huber << " Cauchy " << e_cauchy << " GM " << e_gm
             << " Tukey " << e_tukey << " PKO " << e_pko);
  CHECK(e_huber < e_l2);
  CHECK(e_cauchy < e_l2);
  CHECK(e_gm < e_l2);
  CHECK(e_tukey < e_l2);
  CHECK(e_pko < e_l2);
  CHECK(e_pko < 0.5 * e_l2);
}
}  // namespace

TEST_CASE("robust kernels beat L2 under biased outliers (surfel)", "[registration]") {
  robust_beats_l2<correspondence::SurfelMap>();
}
TEST_CASE("robust kernels beat L2 under biased outliers (kd-tree)", "[registration]") {
  robust_beats_l2<correspondence::KdTreePlaneMap>();
}

TEST_CASE("degenerate corridor is flagged and does not drift along its axis", "[registration]") {
  // Two parallel walls (y = +-3) and a floor, 200 m long along x: x is unconstrained.
  fastlo_test::Rng rng(4);
  Cloud world;
  for (int i = 0; i < 60000; ++i) {
    const double x = rng.uniform(-100, 100);
    switch (i % 3) {
      case 0: world.emplace_back(x, rng.uniform(-3, 3), 0.0); break;
      case 1: world.emplace_back(x, -3.0, rng.uniform(0, 4)); break;
      default: world.emplace_back(x, 3.0, rng.uniform(0, 4)); break;
    }
  }
  correspondence::SurfelMap map;
  map.insert(world, Vec3d::Zero());
  SE3d truth = SE3d::Identity();
  truth.translation() = Vec3d(0.0, 0.1, 0.05);
  const Cloud src = fastlo_test::to_sensor(world, truth, 40.0);
  SE3d guess = SE3d::Identity();
  guess.translation() = Vec3d(0.3, 0.0, 0.0);  // prediction 0.3 m off along the corridor
  kernel::Huber k;
  const RegistrationResult r = register_point_to_plane(src, map, k, guess);
  REQUIRE(r.ok());
  CHECK(r.degenerate);
  // Along the axis the pose stays at the prediction; across it, it is corrected.
  CHECK(std::abs(r.pose.translation().x() - 0.3) < 1e-3);
  CHECK(std::abs(r.pose.translation().y() - 0.1) < 2e-3);
  CHECK(std::abs(r.pose.translation().z() - 0.05) < 2e-3);
  CHECK(r.eigenvalues[0] < 1e-6 * r.eigenvalues[5]);
}

TEST_CASE("parallel reduction layout is deterministic: same result for any chunk order",
          "[registration]") {
  // The solver adds chunk partial sums in chunk order; running chunks in reverse must give
  // bit-identical poses (what a thread pool may do).
  SceneOptions o;
  o.noise = 0.01;
  correspondence::SurfelMap map;
  map.insert(make_scene(o), Vec3d::Zero());
  o.seed = 77;
  const Cloud src = fastlo_test::to_sensor(make_scene(o), known_motion(), 40.0);
  // Huber: the weighted sums are made in the matching pass; PKO (an update hook): in a second
  // pass, after the kernel saw the residuals.
  auto check = [&](auto k1, auto k2) {
    PointToPlaneIcp<> a;
    PointToPlaneIcp<ReverseReduction> b;
    const RegistrationResult ra = a.align(src, map, k1, SE3d::Identity());
    const RegistrationResult rb = b.align(src, map, k2, SE3d::Identity());
    CHECK(ra.pose.matrix() == rb.pose.matrix());
    CHECK(ra.covariance == rb.covariance);
    CHECK(ra.iterations == rb.iterations);
  };
  check(kernel::Huber{}, kernel::Huber{});
  check(kernel::Pko{}, kernel::Pko{});
}

TEMPLATE_TEST_CASE("kept match caches: a second registration answers as a fresh one",
                   "[registration]", correspondence::SurfelMap, correspondence::KdTreePlaneMap) {
  // Odometry registers a frame several times against one map (retry scouts, deskew
  // refinements: the same points, moved a little). Caches::kKeepSameMap starts each from the
  // match caches the last left; the answers must be a fresh solver's, bit for bit.
  TestType map;
  Cloud src = map_and_scan(map, 0.01, 78, 0.01);
  using Icp = PointToPlaneIcp<>;
  kernel::Huber k;
  Icp kept;
  const RegistrationResult first = kept.align(src, map, k, SE3d::Identity());
  REQUIRE(first.ok());
  // Start elsewhere (a yaw scout), with the points moved by a few millimetres (a re-deskew).
  for (std::size_t i = 0; i < src.size(); ++i)
    src[i] += Vec3f(0.002f, -0.001f, 0.0015f) * static_cast<float>(i % 5);
  SE3d guess = first.pose;
  guess.linear() = guess.linear() * Eigen::AngleAxisd(0.03, Vec3d::UnitZ()).toRotationMatrix();
  for (const SE3d& start : {guess, first.pose}) {
    const RegistrationResult again = kept.align(src, map, k, start, Icp::Caches::kKeepSameMap);
    const RegistrationResult fresh = Icp().align(src, map, k, start);
    REQUIRE(fresh.ok());
    CHECK(again.pose.matrix() == fresh.pose.matrix());
    CHECK(again.iterations == fresh.iterations);
    CHECK(again.inliers == fresh.inliers);
  }
  // The map changed since (a keyframe): its revision tells the solver, which starts fresh
  // instead of reading caches that describe the old map (the KD-tree's would point into
  // rebuilt chunks).
  const std::uint64_t before = map.revision();
  SceneOptions o;
  o.noise = 0.01;
  o.seed = 79;
  map.insert(fastlo_test::to_sensor(make_scene(o), SE3d::Identity(), 40.0), Vec3d::Zero());
  CHECK(map.revision() != before);
  {
    const RegistrationResult again = kept.align(src, map, k, guess, Icp::Caches::kKeepSameMap);
    const RegistrationResult fresh = Icp().align(src, map, k, guess);
    CHECK(again.pose.matrix() == fresh.pose.matrix());
    CHECK(again.iterations == fresh.iterations);
  }
  // Fewer points than the caches were filled for: kept is not possible, and not attempted.
  src.resize(src.size() / 2);
  const RegistrationResult half = kept.align(src, map, k, first.pose, Icp::Caches::kKeepSameMap);
  CHECK(half.pose.matrix() == Icp().align(src, map, k, first.pose).pose.matrix());
}

TEMPLATE_TEST_CASE("the adaptive gate opens to gate_sigmas robust deviations above its floor",
                   "[registration]", correspondence::SurfelMap, correspondence::KdTreePlaneMap) {
  // Source noise 5 cm against a sharp map: the residuals' robust spread is ~5 cm, so the gate
  // settles at ~3 x 5 cm = 15 cm, above its 10 cm floor. Against the matches a fixed 1 m gate
  // takes (which include ~2 % of points matched to a wrong plane), it keeps ~97.7 %; a gate
  // left at the floor (2 sigma) keeps ~94 %.
  TestType map;
  const Cloud src = map_and_scan(map, 0.002, 80, 0.05);
  auto check = [&](auto kernel_tag) {
    using K = decltype(kernel_tag);
    RegistrationConfig rc;
    K k1, k2;
    const RegistrationResult adaptive = PointToPlaneIcp<>(rc).align(src, map, k1, SE3d::Identity());
    rc.gate_sigmas = 0.0;  // the first iteration's gate (1 m) throughout
    const RegistrationResult fixed = PointToPlaneIcp<>(rc).align(src, map, k2, SE3d::Identity());
    REQUIRE(adaptive.ok());
    REQUIRE(fixed.ok());
    const double kept = static_cast<double>(adaptive.inliers) / static_cast<double>(fixed.inliers);
    INFO("inliers " << adaptive.inliers << " of " << fixed.inliers);
    CHECK(kept > 0.96);
    CHECK(kept < 0.995);  // ... but the gate does close on the wrong planes' matches
  };
  check(kernel::Huber{});  // the gate's statistics counted in the matching pass
  check(kernel::Pko{});    // collected for the kernel's update first
}

TEMPLATE_TEST_CASE("the covariance estimate predicts the spread of the registered poses",
                   "[registration][covariance]", correspondence::SurfelMap,
                   correspondence::KdTreePlaneMap) {
  // Monte Carlo: 40 scans of the same scene with independent 3 cm noise, registered against a
  // noise-free map. The spread of the 40 estimates about their mean, per axis of the solver's
  // (rho, phi) parametrisation, against the mean reported covariance. Measured standard
  // deviation ratios 0.94-1.25 (surfel) and 0.81-0.99 (KD-tree); a covariance off by 4x in
  // variance on any axis, or without its sigma^2 (~1e-3 here), falls outside the band.
  SceneOptions o;
  o.extent = 15.0;
  TestType map;
  map.insert(make_scene(o), Vec3d::Zero());
  SE3d truth = SE3d::Identity();
  truth.linear() = Eigen::AngleAxisd(0.03, Vec3d::UnitZ()).toRotationMatrix();
  truth.translation() = Vec3d(0.3, 0.1, 0.02);
  constexpr int kRuns = 40;
  std::vector<Vec6d> err;
  Mat6d predicted = Mat6d::Zero();
  Vec6d mean = Vec6d::Zero();
  for (int s = 0; s < kRuns; ++s) {
    o.seed = 100 + static_cast<std::uint64_t>(s);
    o.noise = 0.03;
    const Cloud src = fastlo_test::to_sensor(make_scene(o), truth, 40.0);
    kernel::Huber k;
    const RegistrationResult r = register_point_to_plane(src, map, k, SE3d::Identity());
    REQUIRE(r.ok());
    const Mat6d& C = r.covariance;
    REQUIRE(C.allFinite());
    CHECK((C - C.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * C.cwiseAbs().maxCoeff());
    CHECK(Eigen::SelfAdjointEigenSolver<Mat6d>(0.5 * (C + C.transpose())).eigenvalues()[0] > 0.0);
    Vec6d e;
    e.head<3>() = r.pose.translation() - truth.translation();
    e.tail<3>() = so3::log(r.pose.linear() * truth.linear().transpose());
    err.push_back(e);
    mean += e / kRuns;
    predicted += C / kRuns;
  }
  Vec6d spread = Vec6d::Zero();
  for (const Vec6d& e : err) spread += (e - mean).cwiseAbs2() / (kRuns - 1);
  for (int i = 0; i < 6; ++i) {
    const double ratio = std::sqrt(spread[i] / predicted(i, i));
    INFO("axis " << i << ": empirical std " << std::sqrt(spread[i]) << ", predicted "
                 << std::sqrt(predicted(i, i)) << ", ratio " << ratio);
    CHECK(ratio > 0.6);
    CHECK(ratio < 1.6);
  }
}
