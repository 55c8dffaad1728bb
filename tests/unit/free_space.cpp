// SPDX-License-Identifier: MIT
// FreeSpace: points placed where a scan's beams passed are counted, points at the right pose
// (between the scan's rings, behind what it saw, where it saw nothing) are not.
#include <fastlo/odometry/free_space.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

using namespace fastlo;

namespace {

/// A spinning 64-ring sensor at `origin` (1.73 m above a flat ground) on a road between two
/// walls 10 m to either side, facing a wall across the road 30 m ahead: the points, in the
/// sensor frame, within 100 m.
Cloud scan_from(const Vec3d& origin, int columns = 1000) {
  Cloud pts;
  for (int ring = 0; ring < 64; ++ring) {
    const double el = (-24.8 + ring * (26.8 / 63.0)) * M_PI / 180.0;
    for (int c = 0; c < columns; ++c) {
      const double az = 2.0 * M_PI * c / columns;
      const Vec3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double t = std::numeric_limits<double>::infinity();
      if (d.z() < 0.0) t = std::min(t, -1.73 / d.z());
      if (d.x() > 0.0) t = std::min(t, (30.0 - origin.x()) / d.x());
      if (d.y() != 0.0) t = std::min(t, ((d.y() > 0.0 ? 10.0 : -10.0) - origin.y()) / d.y());
      if (t <= 100.0) pts.push_back((t * d).cast<float>());
    }
  }
  return pts;
}

FreeSpace image_of(const Cloud& pts) {
  FreeSpace fs;
  fs.begin();
  for (const Vec3f& p : pts) fs.add(p.x(), p.y(), p.z());
  fs.finish();
  return fs;
}

SE3d shifted(double x) {
  SE3d T = SE3d::Identity();
  T.translation() = Vec3d(x, 0.0, 0.0);
  return T;
}

}  // namespace

TEST_CASE("free_space: a scan placed where it was taken leaves the other's free space alone",
          "[free_space]") {
  // The second scan 3 m further along the road: its rings fall between the first's on the
  // ground, its side walls on the first's, its end wall where the first saw it.
  const Cloud a = scan_from(Vec3d::Zero()), b = scan_from(Vec3d(3.0, 0.0, 0.0));
  const FreeSpace seen_a = image_of(a), seen_b = image_of(b);
  REQUIRE_FALSE(seen_a.empty());
  CHECK(seen_a.violations(b, shifted(3.0)) == 0u);
  CHECK(seen_b.violations(a, shifted(-3.0)) == 0u);
  // Placed short (standing still), the end wall comes 3 m nearer than the first scan saw it.
  const std::size_t short_by_3 = seen_a.violations(b, shifted(0.0));
  CAPTURE(short_by_3, b.size());
  CHECK(short_by_3 > 1000u);
  // Placed 3 m too far, its end wall hides behind the first's (no violation one way) but the
  // first scan's wall comes nearer than the second saw it: the reverse test sees it.
  CHECK(seen_a.violations(b, shifted(6.0)) == 0u);
  CHECK(seen_b.violations(a, shifted(-6.0)) > 1000u);
}

TEST_CASE("free_space: directions a scan did not measure are not counted", "[free_space]") {
  const Cloud a = scan_from(Vec3d::Zero());
  const FreeSpace seen = image_of(a);
  Cloud probes;
  probes.emplace_back(0.0f, 0.0f, 20.0f);     // straight up: above the rings
  probes.emplace_back(5.0f, 0.0f, 2.0f);      // above the highest ring
  probes.emplace_back(std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f);
  probes.emplace_back(0.0f, 0.0f, 0.0f);      // at the sensor
  probes.emplace_back(10.0f, 0.0f, -1.0f);    // on the way to the ground 17 m out: counted
  CHECK(seen.violations(probes, SE3d::Identity()) == 1u);
  const FreeSpace none;
  CHECK(none.empty());
  CHECK(none.violations(a, SE3d::Identity()) == 0u);
  FreeSpace only_nan;
  only_nan.begin();
  only_nan.add(std::numeric_limits<float>::quiet_NaN(), 1.0f, 1.0f);
  only_nan.add(0.0f, 0.0f, 0.0f);
  only_nan.finish();
  CHECK(only_nan.empty());
}

TEST_CASE("free_space: half the columns still cover the gaps between rings and columns",
          "[free_space]") {
  // At 500 columns a column is 0.72 deg, wider than two 0.25 deg cells: the image must still
  // take the nearest range from the measured neighbours, not count the empty cells' points.
  const Cloud a = scan_from(Vec3d::Zero(), 500), b = scan_from(Vec3d(3.0, 0.0, 0.0), 500);
  const FreeSpace seen_a = image_of(a);
  CHECK(seen_a.violations(b, shifted(3.0)) <= b.size() / 200);
  CHECK(seen_a.violations(b, shifted(0.0)) > 300u);
}
