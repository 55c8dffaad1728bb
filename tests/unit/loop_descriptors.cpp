// SPDX-License-Identifier: MIT
// Place descriptors (Scan Context, LiDAR Iris) on procedurally ray-cast scenes.
#include <fastlo/loop/lidar_iris.hpp>
#include <fastlo/loop/scan_context.hpp>

#include <catch2/catch.hpp>

#include "loop_scene.hpp"

#include <cmath>

using namespace fastlo;
using namespace fastlo::loop;

namespace {

constexpr double kDeg = M_PI / 180.0;

SE3d pose(double x, double y, double yaw) {
  SE3d T = SE3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
  T.translation() = Vec3d(x, y, 0.0);
  return T;
}

double yaw_error(double a, double b) { return std::fabs(wrap_angle(a - b)); }

template <class Policy>
struct Named;
template <>
struct Named<ScanContext> {
  static constexpr const char* kName = "ScanContext";
  // The yaw tolerance the brief asks for; Scan Context's 6 deg sectors are refined by a parabola.
  static constexpr double kYawTol = 2.0 * kDeg;
};
template <>
struct Named<LidarIris> {
  static constexpr const char* kName = "LidarIris";
  static constexpr double kYawTol = 2.0 * kDeg;
};

}  // namespace

static_assert(is_descriptor_policy_v<ScanContext>);
static_assert(is_descriptor_policy_v<LidarIris>);
static_assert(!is_descriptor_policy_v<int>);

TEMPLATE_TEST_CASE("descriptor: a scan rotated by a known yaw matches with that yaw", "[loop]",
                   ScanContext, LidarIris) {
  const TestType policy;
  const loop_scene::Scene scene = loop_scene::random_scene(42);
  const Cloud base = loop_scene::scan(scene, SE3d::Identity(), loop_scene::dense_lidar());
  REQUIRE(base.size() > 50000);
  const auto d_base = policy.compute(base);
  const auto d_other = policy.compute(
      loop_scene::scan(loop_scene::random_scene(43), SE3d::Identity(), loop_scene::dense_lidar()));
  const double other_key_distance = (policy.key(d_other) - policy.key(d_base)).norm();
  for (double yaw_deg : {37.0, -101.5, 163.2, 0.0}) {
    // query points = Rz(theta) base points, so Rz(-theta) brings the query into the base frame.
    const Cloud rotated = loop_scene::rotate_yaw(base, yaw_deg * kDeg);
    const auto d_rot = policy.compute(rotated);
    const Match m = policy.compare(d_rot, d_base);
    INFO(Named<TestType>::kName << " yaw " << yaw_deg << " deg: distance " << m.distance
                                << ", recovered yaw " << m.yaw / kDeg << " deg");
    CHECK(m.distance < policy.config().accept_distance);
    CHECK(yaw_error(m.yaw, -yaw_deg * kDeg) < Named<TestType>::kYawTol);
    // The retrieval key is yaw invariant up to points moving across bin edges: far closer to
    // the unrotated key than another place's key is.
    CHECK((policy.key(d_rot) - policy.key(d_base)).norm() < 0.25 * other_key_distance);
  }
}

TEMPLATE_TEST_CASE("descriptor: a rescan from a nearby pose matches with the pose's yaw",
                   "[loop]", ScanContext, LidarIris) {
  const TestType policy;
  const loop_scene::Scene scene = loop_scene::random_scene(7);
  const auto lidar = loop_scene::sparse_lidar();
  const auto d_ref = policy.compute(loop_scene::scan(scene, SE3d::Identity(), lidar, 1));
  struct Case {
    double x, y, yaw_deg;
  };
  for (const Case c : {Case{0.5, -0.3, 37.0}, Case{1.0, 0.5, -120.0}, Case{-0.7, 0.8, 90.0}}) {
    const SE3d T_ref_query = pose(c.x, c.y, c.yaw_deg * kDeg);
    const auto d_q = policy.compute(loop_scene::scan(scene, T_ref_query, lidar, 2));
    const Match m = policy.compare(d_q, d_ref);
    INFO(Named<TestType>::kName << " offset (" << c.x << ", " << c.y << ") yaw " << c.yaw_deg
                                << ": distance " << m.distance << ", yaw " << m.yaw / kDeg);
    CHECK(m.distance < policy.config().accept_distance);
    // Off-centre rescans shift near structure in angle, so allow a few degrees more here.
    CHECK(yaw_error(m.yaw, c.yaw_deg * kDeg) < 4.0 * kDeg);
  }
}

TEMPLATE_TEST_CASE("descriptor: different places do not match", "[loop]", ScanContext,
                   LidarIris) {
  const TestType policy;
  const auto lidar = loop_scene::sparse_lidar();
  std::vector<typename TestType::Descriptor> descs;
  for (std::uint32_t seed = 100; seed < 108; ++seed) {
    descs.push_back(policy.compute(loop_scene::scan(loop_scene::random_scene(seed),
                                                    SE3d::Identity(), lidar)));
  }
  double min_d = 1.0;
  for (std::size_t i = 0; i < descs.size(); ++i) {
    for (std::size_t j = 0; j < descs.size(); ++j) {
      if (i == j) continue;
      const Match m = policy.compare(descs[i], descs[j]);
      min_d = std::min(min_d, m.distance);
      INFO(Named<TestType>::kName << " scenes " << i << ", " << j << ": distance " << m.distance);
      CHECK(m.distance > policy.config().accept_distance);
    }
    // A descriptor is at distance ~0 from itself.
    CHECK(policy.compare(descs[i], descs[i]).distance < 1e-6);
  }
  WARN(Named<TestType>::kName << ": smallest distance between different places " << min_d);
}

TEST_CASE("descriptor: empty and degenerate clouds", "[loop]") {
  const ScanContext sc;
  const LidarIris iris;
  const Cloud empty;
  const auto a = sc.compute(empty);
  CHECK(sc.compare(a, a).distance == 1.0);
  const auto b = iris.compute(empty);
  CHECK(iris.compare(b, b).distance == 1.0);
  Cloud nan_cloud{Vec3f(NAN, 1.f, 0.f), Vec3f(1e9f, 0.f, 0.f)};
  CHECK(sc.compare(sc.compute(nan_cloud), a).distance == 1.0);
  CHECK(iris.compare(iris.compute(nan_cloud), b).distance == 1.0);
}
