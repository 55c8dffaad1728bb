// SPDX-License-Identifier: MIT
// Loop-candidate retrieval on a simulated drive around a block that returns to its start with
// drifting odometry, for both descriptor policies.
#include <fastlo/loop/lidar_iris.hpp>
#include <fastlo/loop/loop_detector.hpp>
#include <fastlo/loop/scan_context.hpp>

#include <catch2/catch.hpp>

#include "loop_scene.hpp"

#include <cmath>
#include <map>
#include <random>

using namespace fastlo;
using namespace fastlo::loop;

namespace {

constexpr double kDeg = M_PI / 180.0;

/// Ground truth and drifted odometry of a drive: one lap of the block (a keyframe every 4 m),
/// then a second pass over the first quarter, 2 m out of step and 1.2 m to the side (another
/// lane). Odometry has a yaw bias of 0.15 deg per keyframe plus noise: ~15 deg and tens of metres
/// of drift when the loop comes.
struct Drive {
  std::vector<SE3d> gt;
  std::vector<SE3d> odom;
  std::vector<Cloud> scans;
  std::size_t first_revisit = 0;
};

const Drive& drive() {
  static const Drive d = [] {
    Drive out;
    const loop_scene::Scene scene = loop_scene::street_scene(2024);
    const std::vector<SE3d> lap = loop_scene::street_path(4.0, 0.99);
    out.gt = lap;
    out.first_revisit = lap.size();
    for (const SE3d& T : loop_scene::street_path(4.0, 0.3)) {
      SE3d shifted = T;
      // 2 m further along the road and 1.2 m to the left of the first pass.
      shifted.translation() += T.linear() * Vec3d(1.0, 0.7, 0.0);
      out.gt.push_back(shifted);
    }
    std::mt19937 rng(5);
    std::normal_distribution<double> n(0.0, 1.0);
    out.odom.push_back(out.gt[0]);
    for (std::size_t i = 1; i < out.gt.size(); ++i) {
      SE3d rel = se3::inverse(out.gt[i - 1]) * out.gt[i];
      Vec6d noise;
      noise << 0.02 * n(rng), 0.02 * n(rng), 0.0, 0.0, 0.0, (0.15 + 0.05 * n(rng)) * kDeg;
      out.odom.push_back(out.odom.back() * rel * se3::exp(noise));
    }
    const auto lidar = loop_scene::sparse_lidar();
    for (std::size_t i = 0; i < out.gt.size(); ++i) {
      out.scans.push_back(loop_scene::scan(scene, out.gt[i], lidar, static_cast<std::uint32_t>(i)));
    }
    return out;
  }();
  return d;
}

double gt_distance(const Drive& d, std::size_t i, std::size_t j) {
  return (d.gt[i].translation() - d.gt[j].translation()).norm();
}

}  // namespace

TEMPLATE_TEST_CASE("loop detector: finds the revisit after large drift, accepts no false loop",
                   "[loop]", ScanContext, LidarIris) {
  const Drive& d = drive();
  const double drift = (d.odom[d.first_revisit].translation() - d.gt[d.first_revisit].translation()).norm();
  INFO("odometry drift at the first revisit: " << drift << " m");
  REQUIRE(drift > 15.0);  // far beyond the reference's 5 m search radius

  LoopDetector<TestType> detector;
  int revisits = 0, retrieved = 0, accepted_true = 0, accepted_false = 0, closed = 0;
  double max_yaw_error = 0.0;
  for (std::size_t i = 0; i < d.scans.size(); ++i) {
    REQUIRE(detector.add(d.scans[i], d.odom[i]) == i);
    // A revisit: some keyframe at least min_keyframe_gap older lies within 3 m.
    bool is_revisit = false;
    for (std::size_t j = 0; j + 50 <= i; ++j) is_revisit |= gt_distance(d, i, j) < 3.0;
    revisits += is_revisit;
    bool found = false;
    for (const LoopCandidate& c : detector.candidates(i)) {
      CHECK(c.query == i);
      CHECK(c.match + 50 <= i);
      found |= gt_distance(d, i, c.match) < 3.0;
    }
    retrieved += is_revisit && found;
    for (const LoopCandidate& c : detector.query_last()) {
      const double dist = gt_distance(d, i, c.match);
      if (dist < 5.0) {
        ++accepted_true;
        const SE3d T_true = se3::inverse(d.gt[c.match]) * d.gt[i];
        const double true_yaw = std::atan2(T_true.linear()(1, 0), T_true.linear()(0, 0));
        max_yaw_error = std::max(max_yaw_error, std::fabs(wrap_angle(c.yaw - true_yaw)));
      } else {
        ++accepted_false;
        WARN("false candidate " << c.query << " -> " << c.match << " at " << dist
                                << " m, descriptor distance " << c.distance);
      }
    }
    // The verifier stands in for ICP: it accepts a candidate when the yaw seed is within ICP's
    // basin (10 deg) of the truth and the places are the same; it returns the true relative pose.
    const auto edge = detector.close_last([&](const LoopCandidate& c, const SE3d& guess) {
      const SE3d T_true = se3::inverse(d.gt[c.match]) * d.gt[c.query];
      if (T_true.translation().norm() > 5.0) return std::optional<LoopEdge>{};
      if (se3::angle(se3::inverse(guess) * T_true) > 10.0 * kDeg) return std::optional<LoopEdge>{};
      LoopEdge e;
      e.T_match_query = T_true;
      e.information = information_from_sigmas(0.05, 0.01);
      return std::optional<LoopEdge>{e};
    });
    if (edge) {
      ++closed;
      CHECK(edge->query == i);
      CHECK(gt_distance(d, edge->query, edge->match) < 5.0);
    }
  }
  INFO("revisits " << revisits << ", retrieved " << retrieved << ", accepted true "
                   << accepted_true << ", accepted false " << accepted_false << ", closed "
                   << closed << ", max yaw error " << max_yaw_error / kDeg << " deg");
  CHECK(revisits >= 25);
  CHECK(retrieved >= 0.9 * revisits);
  CHECK(accepted_false == 0);
  CHECK(accepted_true >= 0.7 * revisits);
  CHECK(closed >= 0.7 * revisits);
  CHECK(max_yaw_error < 5.0 * kDeg);
  WARN(TestType::kKeySize << "-key detector: revisits " << revisits << ", retrieved " << retrieved
                          << ", accepted true " << accepted_true << ", false " << accepted_false
                          << ", closed " << closed << ", max yaw error "
                          << max_yaw_error / kDeg << " deg");
}

TEMPLATE_TEST_CASE("loop detector: position gating with a drift-aware radius", "[loop]",
                   ScanContext, LidarIris) {
  const Drive& d = drive();
  const std::size_t q = d.first_revisit + 3;
  typename LoopDetector<TestType>::Config fixed_radius;
  fixed_radius.use_position_gating = true;
  fixed_radius.max_position_radius_base = 5.0;  // the reference's behaviour
  fixed_radius.radius_growth_per_m = 0.0;
  typename LoopDetector<TestType>::Config growing = fixed_radius;
  growing.radius_growth_per_m = 0.1;  // 10 % of the distance travelled
  LoopDetector<TestType> a(TestType{}, fixed_radius), b(TestType{}, growing);
  for (std::size_t i = 0; i <= q; ++i) {
    a.add(d.scans[i], d.odom[i]);
    b.add(d.scans[i], d.odom[i]);
  }
  auto true_found = [&](const std::vector<LoopCandidate>& cs) {
    for (const auto& c : cs) {
      if (gt_distance(d, q, c.match) < 3.0) return true;
    }
    return false;
  };
  CHECK_FALSE(true_found(a.query_last()));  // drift > 5 m: the fixed radius misses the loop
  CHECK(true_found(b.query_last()));
  // Once the caller feeds corrected poses back, even the fixed radius finds it.
  std::vector<SE3d> corrected(d.gt.begin(), d.gt.begin() + static_cast<std::ptrdiff_t>(q + 1));
  a.update_poses(corrected);
  CHECK(true_found(a.query_last()));
}

TEST_CASE("loop detector: KD-tree and linear search agree, copies are independent", "[loop]") {
  const Drive& d = drive();
  typename LoopDetector<ScanContext>::Config tree_cfg;
  tree_cfg.rebuild_every = 5;
  typename LoopDetector<ScanContext>::Config linear_cfg;
  linear_cfg.rebuild_every = 1000000;  // never builds a tree
  LoopDetector<ScanContext> tree(ScanContext{}, tree_cfg), linear(ScanContext{}, linear_cfg);
  for (std::size_t i = 0; i < d.scans.size(); ++i) {
    const auto desc = tree.policy().compute(d.scans[i]);
    tree.add_descriptor(desc, d.odom[i]);
    linear.add_descriptor(desc, d.odom[i]);
  }
  const LoopDetector<ScanContext> copy = tree;
  for (std::size_t i = 50; i < d.scans.size(); i += 7) {
    const auto a = tree.candidates(i);
    const auto b = linear.candidates(i);
    const auto c = copy.candidates(i);
    REQUIRE(a.size() == b.size());
    REQUIRE(a.size() == c.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      CHECK(a[k].match == b[k].match);
      CHECK(a[k].distance == b[k].distance);
      CHECK(a[k].match == c[k].match);
    }
  }
  CHECK(tree.candidates(10).empty());  // nothing 50 keyframes older yet
}
