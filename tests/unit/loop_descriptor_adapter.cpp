// SPDX-License-Identifier: MIT
// The programs' run-time descriptor choice (examples/common/loop_descriptor.hpp): with either
// kind, LoopDescriptor gives the chosen policy's matches exactly and the same retrieval, so one
// Slam type per map x kernel can serve --loop-closure scancontext and iris.
#include <fastlo/loop/lidar_iris.hpp>
#include <fastlo/loop/loop_detector.hpp>
#include <fastlo/loop/scan_context.hpp>

#include <catch2/catch.hpp>

#include "loop_descriptor.hpp"
#include "loop_scene.hpp"

#include <algorithm>
#include <cmath>
#include <variant>
#include <vector>

using namespace fastlo;
using app::LoopDescriptor;

namespace {

/// One lap of the test street (a keyframe every 4 m) and a second pass over its first third.
const std::vector<Cloud>& street_scans() {
  static const std::vector<Cloud> scans = [] {
    const loop_scene::Scene scene = loop_scene::street_scene(2024);
    std::vector<SE3d> path = loop_scene::street_path(4.0, 0.99);
    for (const SE3d& T : loop_scene::street_path(4.0, 0.3)) {
      SE3d shifted = T;
      shifted.translation() += T.linear() * Vec3d(1.0, 0.5, 0.0);
      path.push_back(shifted);
    }
    std::vector<Cloud> out;
    const auto lidar = loop_scene::sparse_lidar();
    for (std::size_t i = 0; i < path.size(); ++i)
      out.push_back(loop_scene::scan(scene, path[i], lidar, static_cast<std::uint32_t>(i)));
    return out;
  }();
  return scans;
}

LoopDescriptor::Config config_for(LoopDescriptor::Kind kind) {
  LoopDescriptor::Config c;
  c.kind = kind;
  c.scan_context.accept_distance = 0.33;
  c.iris.accept_distance = 0.28;
  c.iris.num_peaks = 3;
  return c;
}

/// Retrieval of the adapter and of the policy itself over the street drive: the same
/// candidates (match, distance, yaw) for every keyframe, and the same accepted ones.
template <class Policy>
void check_same_retrieval(LoopDescriptor::Kind kind, const typename Policy::Config& pc) {
  loop::LoopDetector<LoopDescriptor> adapted(LoopDescriptor(config_for(kind)));
  loop::LoopDetector<Policy> direct{Policy(pc)};
  int compared = 0, accepted = 0;
  for (const Cloud& scan : street_scans()) {
    const std::size_t i = adapted.add(scan, SE3d::Identity());
    REQUIRE(direct.add(scan, SE3d::Identity()) == i);
    auto a = adapted.candidates(i), d = direct.candidates(i);
    REQUIRE(a.size() == d.size());
    auto by_match = [](const loop::LoopCandidate& x, const loop::LoopCandidate& y) {
      return x.match < y.match;
    };
    std::sort(a.begin(), a.end(), by_match);
    std::sort(d.begin(), d.end(), by_match);
    for (std::size_t k = 0; k < a.size(); ++k) {
      INFO("keyframe " << i << " candidate " << d[k].match);
      REQUIRE(a[k].match == d[k].match);
      CHECK(a[k].distance == d[k].distance);
      CHECK(a[k].yaw == d[k].yaw);
      // Same keys; the padded zeros only change the float summation order.
      CHECK(a[k].key_distance == Approx(d[k].key_distance).epsilon(1e-5).margin(1e-6));
    }
    compared += static_cast<int>(a.size());
    const auto qa = adapted.query_last(), qd = direct.query_last();
    CHECK(qa.size() == qd.size());
    accepted += static_cast<int>(qa.size());
  }
  WARN(Policy::kKeySize << "-key policy through the adapter: candidates compared " << compared
                         << ", accepted " << accepted);
  CHECK(compared > 200);
  CHECK(accepted > 5);  // the second pass is found
}

}  // namespace

TEST_CASE("loop descriptor adapter: satisfies the policy concept with the larger key",
          "[loop][programs]") {
  STATIC_REQUIRE(loop::is_descriptor_policy_v<LoopDescriptor>);
  STATIC_REQUIRE(LoopDescriptor::kKeySize == loop::LidarIris::kKeySize);
  STATIC_REQUIRE(LoopDescriptor::kKeySize > loop::ScanContext::kKeySize);
  // LoopDetector reads config().accept_distance: the chosen policy's.
  CHECK(LoopDescriptor(config_for(LoopDescriptor::Kind::kScanContext)).config().accept_distance ==
        0.33);
  CHECK(LoopDescriptor(config_for(LoopDescriptor::Kind::kIris)).config().accept_distance == 0.28);
  CHECK(LoopDescriptor().config().accept_distance == loop::ScanContext::Config{}.accept_distance);
}

TEST_CASE("loop descriptor adapter: descriptors, keys and matches are the policy's",
          "[loop][programs]") {
  const Cloud& a = street_scans()[3];
  const Cloud b = loop_scene::rotate_yaw(a, 0.7);  // the same place, turned by 40 deg
  const LoopDescriptor::Config cfg_sc = config_for(LoopDescriptor::Kind::kScanContext);
  const LoopDescriptor::Config cfg_iris = config_for(LoopDescriptor::Kind::kIris);
  const LoopDescriptor sc_adapter(cfg_sc), iris_adapter(cfg_iris);
  const loop::ScanContext sc(cfg_sc.scan_context);
  const loop::LidarIris iris(cfg_iris.iris);

  SECTION("scan context") {
    const auto da = sc_adapter.compute(a), db = sc_adapter.compute(b);
    REQUIRE(std::holds_alternative<loop::ScanContext::Descriptor>(da));
    const auto pa = sc.compute(a), pb = sc.compute(b);
    CHECK(std::get<loop::ScanContext::Descriptor>(da).cells == pa.cells);
    const loop::Match m = sc_adapter.compare(da, db), p = sc.compare(pa, pb);
    CHECK(m.distance == p.distance);
    CHECK(m.yaw == p.yaw);
    CHECK(m.flipped == p.flipped);
    CHECK(p.distance < 0.35);  // a real match, not two empty descriptors
    const LoopDescriptor::Key k = sc_adapter.key(da);
    CHECK(k.head<loop::ScanContext::kKeySize>() == sc.key(pa));
    CHECK(k.tail<LoopDescriptor::kKeySize - loop::ScanContext::kKeySize>().isZero(0.0f));
    CHECK(sc.key(pa).sum() > 0.0f);
  }
  SECTION("lidar iris") {
    const auto da = iris_adapter.compute(a), db = iris_adapter.compute(b);
    REQUIRE(std::holds_alternative<loop::LidarIris::Descriptor>(da));
    const auto pa = iris.compute(a), pb = iris.compute(b);
    CHECK(std::get<loop::LidarIris::Descriptor>(da).bits == pa.bits);
    const loop::Match m = iris_adapter.compare(da, db), p = iris.compare(pa, pb);
    CHECK(m.distance == p.distance);
    CHECK(m.yaw == p.yaw);
    CHECK(m.flipped == p.flipped);
    CHECK(p.distance < 0.35);
    CHECK(iris_adapter.key(da) == iris.key(pa));
  }
  SECTION("descriptors of different kinds never match") {
    const loop::Match m = sc_adapter.compare(sc_adapter.compute(a), iris_adapter.compute(a));
    CHECK(m.distance == 1.0);
    const loop::Match n = iris_adapter.compare(iris_adapter.compute(a), sc_adapter.compute(a));
    CHECK(n.distance == 1.0);
  }
}

TEST_CASE("loop descriptor adapter: retrieval equals the policy's (scan context)",
          "[loop][programs]") {
  check_same_retrieval<loop::ScanContext>(
      LoopDescriptor::Kind::kScanContext,
      config_for(LoopDescriptor::Kind::kScanContext).scan_context);
}

TEST_CASE("loop descriptor adapter: retrieval equals the policy's (lidar iris)",
          "[loop][programs]") {
  check_same_retrieval<loop::LidarIris>(LoopDescriptor::Kind::kIris,
                                        config_for(LoopDescriptor::Kind::kIris).iris);
}
