// SPDX-License-Identifier: MIT
#pragma once
/// Procedural scenes for the loop-closure tests and benchmarks: a flat ground, yawed boxes
/// (buildings, cars) and vertical cylinders (poles, trunks), ray-cast by a spinning multi-beam
/// LiDAR. Deterministic for a given seed. Not part of the library.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace loop_scene {

using fastlo::Cloud;
using fastlo::SE3d;
using fastlo::Vec3d;
using fastlo::Vec3f;

struct Box {
  double cx = 0, cy = 0, half_x = 1, half_y = 1, yaw = 0, height = 3;
};
struct Cylinder {
  double cx = 0, cy = 0, radius = 0.2, height = 5;
};
struct Scene {
  std::vector<Box> boxes;
  std::vector<Cylinder> poles;
};

struct Lidar {
  int beams = 32;
  double min_elevation_deg = -25.0;
  double max_elevation_deg = 3.0;
  int azimuth_steps = 720;
  double max_range = 100.0;
  double range_noise = 0.01;
  /// Sensor height above the ground (the sensor pose's z in the world is added to it).
  double height = 1.73;
};

/// A KITTI-like density (64 x 1900 ~ 120k rays) and a Livox-like one (~20k).
inline Lidar dense_lidar() {
  Lidar l;
  l.beams = 64;
  l.azimuth_steps = 1900;
  return l;
}
inline Lidar sparse_lidar() {
  Lidar l;
  l.beams = 32;
  l.azimuth_steps = 640;
  return l;
}

/// Random boxes and poles in [-extent, extent]^2, none within `clear` metres of the origin.
inline Scene random_scene(std::uint32_t seed, double extent = 70.0, int boxes = 70,
                          int poles = 50, double clear = 6.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> pos(-extent, extent);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene s;
  while (static_cast<int>(s.boxes.size()) < boxes) {
    Box b;
    b.cx = pos(rng);
    b.cy = pos(rng);
    b.half_x = 1.0 + 6.0 * u(rng);
    b.half_y = 1.0 + 6.0 * u(rng);
    b.yaw = M_PI * u(rng);
    b.height = 1.5 + 10.0 * u(rng);
    if (std::hypot(b.cx, b.cy) < clear + std::hypot(b.half_x, b.half_y)) continue;
    s.boxes.push_back(b);
  }
  while (static_cast<int>(s.poles.size()) < poles) {
    Cylinder c;
    c.cx = pos(rng);
    c.cy = pos(rng);
    c.radius = 0.1 + 0.4 * u(rng);
    c.height = 2.0 + 8.0 * u(rng);
    if (std::hypot(c.cx, c.cy) < clear) continue;
    s.poles.push_back(c);
  }
  return s;
}

/// A closed rectangular street (corners rounded) with buildings and poles on both sides, plus
/// scattered clutter; see street_path() for the drive through it.
inline Scene street_scene(std::uint32_t seed, double half_length = 60.0, double half_width = 40.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Scene s;
  auto near_path = [&](double x, double y, double margin) {
    // distance to the rectangle outline |x| = L or |y| = W
    const double dx = std::fabs(std::fabs(x) - half_length);
    const double dy = std::fabs(std::fabs(y) - half_width);
    const bool on_x = std::fabs(y) <= half_width + margin;
    const bool on_y = std::fabs(x) <= half_length + margin;
    return (on_x && dx < margin) || (on_y && dy < margin);
  };
  // Buildings along the outline, both sides, with random set-back, size and gaps.
  for (int side = 0; side < 4; ++side) {
    const bool along_x = side < 2;
    const double len = along_x ? half_length : half_width;
    const double fixed = (side % 2 == 0 ? 1.0 : -1.0) * (along_x ? half_width : half_length);
    for (double t = -len - 10.0; t < len + 10.0;) {
      const double w = 3.0 + 9.0 * u(rng);
      for (int k = 0; k < 2; ++k) {
        if (u(rng) < 0.2) continue;  // a gap
        const double setback = 7.0 + 6.0 * u(rng) + 0.5 * w * 0.0;
        const double depth = 2.0 + 6.0 * u(rng);
        Box b;
        const double off = (k == 0 ? 1.0 : -1.0) * (setback + depth);
        if (along_x) {
          b.cx = t + 0.5 * w;
          b.cy = fixed + off;
          b.half_x = 0.5 * w * 0.9;
          b.half_y = depth;
        } else {
          b.cx = fixed + off;
          b.cy = t + 0.5 * w;
          b.half_x = depth;
          b.half_y = 0.5 * w * 0.9;
        }
        b.yaw = 0.15 * (u(rng) - 0.5);
        b.height = 3.0 + 15.0 * u(rng);
        if (!near_path(b.cx, b.cy, 5.5)) s.boxes.push_back(b);
      }
      t += w + 1.0 + 4.0 * u(rng);
    }
  }
  // Poles and trunks at the kerbs, and clutter anywhere off the road.
  std::uniform_real_distribution<double> px(-half_length - 40.0, half_length + 40.0);
  std::uniform_real_distribution<double> py(-half_width - 40.0, half_width + 40.0);
  for (int i = 0; i < 400; ++i) {
    Cylinder c;
    c.cx = px(rng);
    c.cy = py(rng);
    c.radius = 0.1 + 0.4 * u(rng);
    c.height = 2.0 + 8.0 * u(rng);
    if (!near_path(c.cx, c.cy, 4.0)) s.poles.push_back(c);
  }
  for (int i = 0; i < 150; ++i) {
    Box b;
    b.cx = px(rng);
    b.cy = py(rng);
    b.half_x = 0.8 + 2.5 * u(rng);
    b.half_y = 0.8 + 2.5 * u(rng);
    b.yaw = M_PI * u(rng);
    b.height = 1.0 + 3.0 * u(rng);
    if (!near_path(b.cx, b.cy, 4.5 + std::hypot(b.half_x, b.half_y))) s.boxes.push_back(b);
  }
  return s;
}

/// Ground-truth poses every `step` metres along the street outline, counter-clockwise from
/// (half_length, 0), heading along the street, for `laps` turns (fractional laps allowed).
inline std::vector<SE3d> street_path(double step, double laps, double half_length = 60.0,
                                     double half_width = 40.0) {
  const double perimeter = 4.0 * (half_length + half_width);
  std::vector<SE3d> out;
  for (double d = 0.0; d <= laps * perimeter + 1e-9; d += step) {
    double t = std::fmod(d, perimeter);
    double x, y, heading;
    const double L = half_length, W = half_width;
    // segments: up the right side, left along the top, down the left side, right along the bottom
    if (t < W) {
      x = L; y = t; heading = M_PI / 2;
    } else if ((t -= W) < 2 * L) {
      x = L - t; y = W; heading = M_PI;
    } else if ((t -= 2 * L) < 2 * W) {
      x = -L; y = W - t; heading = -M_PI / 2;
    } else if ((t -= 2 * W) < 2 * L) {
      x = -L + t; y = -W; heading = 0.0;
    } else {
      t -= 2 * L;
      x = L; y = -W + t; heading = M_PI / 2;
    }
    SE3d T = SE3d::Identity();
    T.linear() = Eigen::AngleAxisd(heading, Vec3d::UnitZ()).toRotationMatrix();
    T.translation() = Vec3d(x, y, 0.0);
    out.push_back(T);
  }
  return out;
}

namespace detail {
inline double ray_box(const Box& b, const Vec3d& o, const Vec3d& d) {
  const double c = std::cos(b.yaw), s = std::sin(b.yaw);
  const double ox = c * (o.x() - b.cx) + s * (o.y() - b.cy);
  const double oy = -s * (o.x() - b.cx) + c * (o.y() - b.cy);
  const double dx = c * d.x() + s * d.y();
  const double dy = -s * d.x() + c * d.y();
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  auto slab = [&](double oo, double dd, double lo, double hi) {
    if (std::fabs(dd) < 1e-12) return oo >= lo && oo <= hi;
    double a = (lo - oo) / dd, bb = (hi - oo) / dd;
    if (a > bb) std::swap(a, bb);
    t0 = std::max(t0, a);
    t1 = std::min(t1, bb);
    return t0 <= t1;
  };
  if (!slab(ox, dx, -b.half_x, b.half_x)) return -1.0;
  if (!slab(oy, dy, -b.half_y, b.half_y)) return -1.0;
  if (!slab(o.z(), d.z(), 0.0, b.height)) return -1.0;
  return t0 > 1e-6 ? t0 : -1.0;
}

inline double ray_cylinder(const Cylinder& c, const Vec3d& o, const Vec3d& d) {
  const double ox = o.x() - c.cx, oy = o.y() - c.cy;
  const double a = d.x() * d.x() + d.y() * d.y();
  if (a < 1e-12) return -1.0;
  const double b = ox * d.x() + oy * d.y();
  const double cc = ox * ox + oy * oy - c.radius * c.radius;
  const double disc = b * b - a * cc;
  if (disc < 0.0) return -1.0;
  const double t = (-b - std::sqrt(disc)) / a;
  if (t <= 1e-6) return -1.0;
  const double z = o.z() + t * d.z();
  return (z >= 0.0 && z <= c.height) ? t : -1.0;
}
}  // namespace detail

/// Ray-cast one scan from sensor pose T_world_sensor (z of the pose is added to lidar.height).
/// Points are returned in the sensor frame. Primitives are bucketed by azimuth so each ray only
/// tests the few that can lie in its direction.
inline Cloud scan(const Scene& scene, const SE3d& T_world_sensor, const Lidar& lidar,
                  std::uint32_t noise_seed = 1) {
  SE3d T = T_world_sensor;
  T.translation().z() += lidar.height;
  const Vec3d o = T.translation();
  constexpr int kBins = 720;
  const double bin_w = 2.0 * M_PI / kBins;
  std::vector<std::vector<int>> bins(kBins);  // index >= 0: box, < 0: pole (-1 - i)
  auto add = [&](double cx, double cy, double r, int id) {
    const double dx = cx - o.x(), dy = cy - o.y();
    const double dist = std::hypot(dx, dy);
    if (dist - r > lidar.max_range) return;
    if (dist <= r + 1e-3) {
      for (auto& b : bins) b.push_back(id);
      return;
    }
    double az = std::atan2(dy, dx);
    const double half = std::asin(std::min(1.0, r / dist)) + bin_w;
    const int lo = static_cast<int>(std::floor((az - half) / bin_w));
    const int hi = static_cast<int>(std::floor((az + half) / bin_w));
    for (int k = lo; k <= hi; ++k) bins[static_cast<std::size_t>(((k % kBins) + kBins) % kBins)].push_back(id);
  };
  for (std::size_t i = 0; i < scene.boxes.size(); ++i) {
    const Box& b = scene.boxes[i];
    add(b.cx, b.cy, std::hypot(b.half_x, b.half_y), static_cast<int>(i));
  }
  for (std::size_t i = 0; i < scene.poles.size(); ++i) {
    const Cylinder& c = scene.poles[i];
    add(c.cx, c.cy, c.radius, -1 - static_cast<int>(i));
  }
  std::mt19937 rng(noise_seed);
  std::normal_distribution<double> noise(0.0, lidar.range_noise);
  const fastlo::Mat3d R = T.linear();
  const SE3d T_inv = fastlo::se3::inverse(T);
  Cloud out;
  out.reserve(static_cast<std::size_t>(lidar.beams * lidar.azimuth_steps));
  for (int a = 0; a < lidar.azimuth_steps; ++a) {
    const double az_s = 2.0 * M_PI * a / lidar.azimuth_steps;
    for (int e = 0; e < lidar.beams; ++e) {
      const double el = (lidar.min_elevation_deg +
                         (lidar.max_elevation_deg - lidar.min_elevation_deg) * e /
                             std::max(1, lidar.beams - 1)) *
                        M_PI / 180.0;
      const Vec3d d_s(std::cos(el) * std::cos(az_s), std::cos(el) * std::sin(az_s), std::sin(el));
      const Vec3d d = R * d_s;
      double best = std::numeric_limits<double>::infinity();
      if (d.z() < -1e-9) best = -o.z() / d.z();  // ground z = 0
      double az_w = std::atan2(d.y(), d.x());
      if (az_w < 0) az_w += 2.0 * M_PI;
      const int bin = std::min(kBins - 1, static_cast<int>(az_w / bin_w));
      for (int id : bins[static_cast<std::size_t>(bin)]) {
        const double t = id >= 0 ? detail::ray_box(scene.boxes[static_cast<std::size_t>(id)], o, d)
                                 : detail::ray_cylinder(scene.poles[static_cast<std::size_t>(-1 - id)], o, d);
        if (t > 0.0 && t < best) best = t;
      }
      if (!(best <= lidar.max_range)) continue;
      const double r = best + noise(rng);
      const Vec3d p_w = o + r * d;
      out.push_back((T_inv * p_w).cast<float>());
    }
  }
  return out;
}

/// Rotate a cloud about z by yaw (rad): p' = Rz(yaw) p.
inline Cloud rotate_yaw(const Cloud& in, double yaw) {
  const Eigen::Matrix3f R = Eigen::AngleAxisf(static_cast<float>(yaw), Eigen::Vector3f::UnitZ())
                                .toRotationMatrix();
  Cloud out;
  out.reserve(in.size());
  for (const Vec3f& p : in) out.push_back(R * p);
  return out;
}

}  // namespace loop_scene
