// SPDX-License-Identifier: MIT
#include <fastlo/point/types.hpp>

#include <catch2/catch.hpp>

using namespace fastlo;

namespace user {
struct Lidar {
  double pos[3];
  unsigned short refl;
  float t_ns;
};
}  // namespace user

template <>
struct fastlo::PointTraits<user::Lidar> {
  static constexpr bool kDefined = true;
  static float x(const user::Lidar& p) { return static_cast<float>(p.pos[0]); }
  static float y(const user::Lidar& p) { return static_cast<float>(p.pos[1]); }
  static float z(const user::Lidar& p) { return static_cast<float>(p.pos[2]); }
  static double time(const user::Lidar& p) { return p.t_ns * 1e-9; }
};

TEST_CASE("built-in point types expose their fields", "[point]") {
  STATIC_REQUIRE(point::is_point_v<PointXYZ>);
  STATIC_REQUIRE_FALSE(point::has_intensity_v<PointXYZ>);
  STATIC_REQUIRE(point::has_intensity_v<PointXYZI>);
  STATIC_REQUIRE_FALSE(point::has_time_v<PointXYZI>);
  STATIC_REQUIRE(point::has_time_v<PointXYZIT>);
  PointXYZIT p = point::make<PointXYZIT>(1.f, -2.f, 3.5f);
  point::set_intensity(p, 7.f);
  point::set_time(p, 0.05);
  CHECK(point::position(p) == Eigen::Vector3f(1.f, -2.f, 3.5f));
  CHECK(point::intensity(p) == 7.f);
  CHECK(point::time(p) == 0.05);
  PointXYZ q = point::make<PointXYZ>(4.f, 5.f, 6.f);
  point::set_intensity(q, 9.f);  // no-op, must compile
  CHECK(point::intensity(q) == 0.f);
  CHECK(point::time(q) == 0.0);
}

TEST_CASE("Eigen vectors are points", "[point]") {
  STATIC_REQUIRE(point::is_point_v<Eigen::Vector3f>);
  STATIC_REQUIRE(point::is_point_v<Eigen::Vector3d>);
  const Eigen::Vector3d v(1.25, 2.5, -3.75);
  CHECK(point::x(v) == 1.25f);
  CHECK(point::z(v) == -3.75f);
  CHECK(point::make<Eigen::Vector3f>(1, 2, 3) == Eigen::Vector3f(1, 2, 3));
}

TEST_CASE("a user struct adapted by one specialisation, optional fields detected", "[point]") {
  STATIC_REQUIRE(point::is_point_v<user::Lidar>);
  STATIC_REQUIRE_FALSE(point::has_intensity_v<user::Lidar>);
  STATIC_REQUIRE(point::has_time_v<user::Lidar>);
  STATIC_REQUIRE_FALSE(point::is_writable_v<user::Lidar>);
  const user::Lidar p{{1.0, 2.0, 3.0}, 10, 5e7f};
  CHECK(point::position(p) == Eigen::Vector3f(1, 2, 3));
  CHECK(point::time(p) == Approx(0.05));
  CHECK(point::intensity(p) == 0.f);
}
