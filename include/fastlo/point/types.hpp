// SPDX-License-Identifier: MIT
#pragma once
/// Built-in point types and their traits.
#include <fastlo/point/traits.hpp>

namespace fastlo {

struct PointXYZ {
  float x = 0, y = 0, z = 0;
};
struct PointXYZI {
  float x = 0, y = 0, z = 0;
  float intensity = 0;
};
/// With a per-point time in seconds. Its origin is the sensor's (absolute or relative to the
/// scan start); deskew only uses differences.
struct PointXYZIT {
  float x = 0, y = 0, z = 0;
  float intensity = 0;
  double time = 0;
};

namespace detail {
template <class P>
struct XyzMemberTraits {
  static constexpr bool kDefined = true;
  static float x(const P& p) { return p.x; }
  static float y(const P& p) { return p.y; }
  static float z(const P& p) { return p.z; }
  static void set_xyz(P& p, float x, float y, float z) {
    p.x = x;
    p.y = y;
    p.z = z;
  }
};
}  // namespace detail

template <>
struct PointTraits<PointXYZ> : detail::XyzMemberTraits<PointXYZ> {};
template <>
struct PointTraits<PointXYZI> : detail::XyzMemberTraits<PointXYZI> {
  static float intensity(const PointXYZI& p) { return p.intensity; }
  static void set_intensity(PointXYZI& p, float v) { p.intensity = v; }
};
template <>
struct PointTraits<PointXYZIT> : detail::XyzMemberTraits<PointXYZIT> {
  static float intensity(const PointXYZIT& p) { return p.intensity; }
  static double time(const PointXYZIT& p) { return p.time; }
  static void set_intensity(PointXYZIT& p, float v) { p.intensity = v; }
  static void set_time(PointXYZIT& p, double t) { p.time = t; }
};

}  // namespace fastlo
