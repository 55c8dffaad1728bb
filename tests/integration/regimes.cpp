// SPDX-License-Identifier: MIT
// The regime matrix: both map policies over the motion regimes a user meets (a city loop, fast
// straights and zigzags, a highway with curves, a hand-held MID360 walk, distorted sweeps with
// deskew on and off), each drive simulated (examples/common/simulator.hpp) and run with the
// configuration a user runs (examples/config/simulated.yaml for the HDL-64E, mid360.yaml for the
// MID360), each asserting its drift bound on 10-80 m segments (the KITTI metric, in double).
// bench/regimes.cpp runs the same matrix on longer drives and prints the table of
// docs/benchmarks.md.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/eval/ate.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/odometry/odometry.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "sim_regimes.hpp"

using namespace fastlo;

namespace {

/// Runs regime r with map policy Map and checks what every regime must hold (finite poses, at
/// most 5 % of the frames after the first not trusted) and its own bounds: drift (KITTI metric,
/// 10-80 m, %) and, when given, ATE (m) and the start's position error (m).
template <class Map>
void expect_regime(const regime::Regime& r, double max_t_err, double max_ate = -1.0,
                   double max_start = -1.0) {
  const regime::Outcome o = regime::run<Map>(r);
  INFO(regime::describe(r, o));
  REQUIRE(o.finite);
  CHECK(o.untrusted_share <= 0.05);
  CHECK(o.t_err_percent <= max_t_err);
  if (max_ate >= 0.0) CHECK(o.ate_m <= max_ate);
  if (max_start >= 0.0) CHECK(o.first_step_error_m <= max_start);
}

}  // namespace

#define FASTLO_REGIME_MAPS correspondence::SurfelMap, correspondence::KdTreePlaneMap

TEMPLATE_TEST_CASE("regime: city loop at 10 m/s", "[regime]", FASTLO_REGIME_MAPS) {
  expect_regime<TestType>(regime::city_loop(120), 0.1);
}

TEMPLATE_TEST_CASE("regime: straight at 30 m/s from a moving start", "[regime]",
                   FASTLO_REGIME_MAPS) {
  expect_regime<TestType>(regime::straight(60), 0.1, -1.0, 0.05);
}

TEMPLATE_TEST_CASE("regime: zigzag at 25 m/s", "[regime]", FASTLO_REGIME_MAPS) {
  expect_regime<TestType>(regime::zigzag(80), 0.1);
}

TEMPLATE_TEST_CASE("regime: distorted zigzag with deskew on", "[regime]", FASTLO_REGIME_MAPS) {
  // At the HDL-64E's full 2000 columns: at half of them the same drive drifts 0.12 %.
  regime::Regime r = regime::distorted_zigzag(400, true);
  r.azimuth_steps = 2000;
  expect_regime<TestType>(r, 0.1);
}

TEMPLATE_TEST_CASE("regime: distorted zigzag with deskew off does not diverge", "[regime]",
                   FASTLO_REGIME_MAPS) {
  // Without deskew each 8 m/s sweep is smeared by 0.8 m: no registration of it is exact. The
  // bound is that it does not diverge (it did: 100 % on a long drive).
  expect_regime<TestType>(regime::distorted_zigzag(150, false), 2.5);
}

TEMPLATE_TEST_CASE("regime: MID360 hand-held walk with deskew on", "[regime]", FASTLO_REGIME_MAPS) {
  expect_regime<TestType>(regime::walk(600), 0.5, 0.05);
}
TEMPLATE_TEST_CASE("regime: MID360 hand-held walks through two more campuses", "[regime]",
                   FASTLO_REGIME_MAPS) {
  // Seeds 9 and 10: with the KITTI planarity tests on the MID360's 0.75 m cells, the surfel
  // map lost track of both (t_err 63 % and 13 %; correspondence::mid360_surfel_map()).
  for (const std::uint64_t seed : {9u, 10u})
    expect_regime<TestType>(regime::walk(600, seed), 0.5, 0.05);
}

TEMPLATE_TEST_CASE("regime: a highway start at 30 m/s registers moving, not standing still",
                   "[regime]", FASTLO_REGIME_MAPS) {
  // Along a road lined by rails, registered against a map of the first scan alone, the second
  // frame at rest matches the first scan's own rings, and the guard-rail posts alias an error
  // of one post spacing: ranked by their registrations alone, both maps' starts stayed at rest
  // or one spacing short on some of these drives. The guesses are ranked by the two scans'
  // free space (FreeSpace; docs/robustness.md, "A moving start").
  for (const std::uint64_t seed : {1u, 7u, 8u, 11u, 12u}) {
    regime::Regime r = regime::highway(4);
    r.scenario.seed = seed;
    const regime::Outcome o = regime::run<TestType>(r);
    CAPTURE(seed, o.first_step_error_m);
    REQUIRE(o.finite);
    CHECK(o.first_step_error_m <= 0.05);
  }
}

TEMPLATE_TEST_CASE("regime: highway at 30 m/s with curves", "[regime][!mayfail]",
                   FASTLO_REGIME_MAPS) {
  // Not met yet, hence [!mayfail] (docs/robustness.md, "Motion regimes"): the simulated highway
  // is nearly a perfect corridor (smooth rails and median, a sign or a gantry every few hundred
  // metres), most frames are degenerate along the road and follow the constant-velocity
  // prediction there, and a curve's onset is missed in yaw.
  expect_regime<TestType>(regime::highway(150), 0.1, -1.0, 0.05);
}
