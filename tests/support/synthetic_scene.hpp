// SPDX-License-Identifier: MIT
#pragma once
/// A deterministic synthetic scene for registration tests: a floor, walls at several
/// orientations, a tilted ramp, boxes, and optional clutter (points in blobs).
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <cmath>
#include <cstdint>
#include <vector>

namespace fastlo_test {

/// splitmix64-based generator: the same numbers on every platform.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  double normal() {
    const double u1 = std::max(uniform(), 1e-300), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }

 private:
  std::uint64_t s_;
};

struct SceneOptions {
  double extent = 30.0;       // half-size of the scene, metres
  double spacing = 0.25;      // approximate sample spacing on surfaces
  double noise = 0.0;         // Gaussian noise sigma, metres
  double clutter_ratio = 0.0; // extra points in non-planar blobs, as a fraction
  std::uint64_t seed = 1;
};

/// Points sampled on planar structures in world coordinates. Different seeds sample different
/// points on the same surfaces.
inline fastlo::Cloud make_scene(const SceneOptions& o) {
  using fastlo::Vec3d;
  Rng rng(o.seed);
  fastlo::Cloud pts;
  auto add = [&](const Vec3d& p) {
    Vec3d q = p;
    if (o.noise > 0) q += Vec3d(rng.normal(), rng.normal(), rng.normal()) * o.noise;
    pts.push_back(q.cast<float>());
  };
  // A rectangle: origin + u*[0,a] + v*[0,b], jittered sampling.
  auto rect = [&](const Vec3d& org, const Vec3d& u, const Vec3d& v, double a, double b) {
    const int nu = std::max(1, static_cast<int>(a / o.spacing));
    const int nv = std::max(1, static_cast<int>(b / o.spacing));
    for (int i = 0; i < nu; ++i)
      for (int j = 0; j < nv; ++j)
        add(org + u * ((i + rng.uniform()) * a / nu) + v * ((j + rng.uniform()) * b / nv));
  };
  const double E = o.extent;
  rect(Vec3d(-E, -E, 0), Vec3d::UnitX(), Vec3d::UnitY(), 2 * E, 2 * E);  // floor
  rect(Vec3d(-E, E, 0), Vec3d::UnitX(), Vec3d::UnitZ(), 2 * E, 6);       // walls
  rect(Vec3d(-E, -E, 0), Vec3d::UnitX(), Vec3d::UnitZ(), 2 * E, 4);
  rect(Vec3d(E, -E, 0), Vec3d::UnitY(), Vec3d::UnitZ(), 2 * E, 5);
  const Vec3d d45 = Vec3d(1, 1, 0).normalized();
  rect(Vec3d(-E, -0.3 * E, 0), d45, Vec3d::UnitZ(), 0.6 * E, 3);         // oblique wall
  const Vec3d ramp = Vec3d(1, 0, 0.3).normalized();
  rect(Vec3d(-0.5 * E, 0.3 * E, 0.01), ramp, Vec3d::UnitY(), 0.5 * E, 0.3 * E);  // ramp
  // Boxes.
  for (int k = 0; k < 6; ++k) {
    const Vec3d c(rng.uniform(-0.7 * E, 0.7 * E), rng.uniform(-0.7 * E, 0.7 * E), 0.0);
    const double s = rng.uniform(1.5, 3.0), h = rng.uniform(1.0, 3.0);
    const double yaw = rng.uniform(0, M_PI);
    const Vec3d ex(std::cos(yaw), std::sin(yaw), 0), ey(-std::sin(yaw), std::cos(yaw), 0);
    rect(c - ex * s - ey * s, ex, Vec3d::UnitZ(), 2 * s, h);
    rect(c + ex * s - ey * s, ey, Vec3d::UnitZ(), 2 * s, h);
    rect(c - ex * s + ey * s, ex, Vec3d::UnitZ(), 2 * s, h);
    rect(c - ex * s - ey * s, ey, Vec3d::UnitZ(), 2 * s, h);
    rect(c - ex * s - ey * s + Vec3d(0, 0, h), ex, ey, 2 * s, 2 * s);
  }
  const std::size_t n_clutter = static_cast<std::size_t>(o.clutter_ratio * pts.size());
  for (std::size_t i = 0; i < n_clutter; ++i) {
    // Blobs: bushes of random points.
    const std::uint64_t b = rng.next() % 12;
    Rng brng(b * 7919 + 13);
    const Vec3d c(brng.uniform(-0.8 * E, 0.8 * E), brng.uniform(-0.8 * E, 0.8 * E), 1.0);
    pts.push_back((c + Vec3d(rng.normal(), rng.normal(), rng.normal()) * 0.7).cast<float>());
  }
  return pts;
}

/// The scene as seen from a sensor at T_world_sensor: points within max_range, in the sensor
/// frame.
inline fastlo::Cloud to_sensor(const fastlo::Cloud& world, const fastlo::SE3d& T_world_sensor,
                               double max_range = 1e9) {
  const fastlo::SE3d inv = fastlo::se3::inverse(T_world_sensor);
  fastlo::Cloud out;
  out.reserve(world.size());
  for (const auto& p : world) {
    const fastlo::Vec3d q = inv * p.cast<double>();
    if (q.norm() <= max_range) out.push_back(q.cast<float>());
  }
  return out;
}

/// Rotation angle in degrees and translation norm of A^-1 B.
inline double rot_err_deg(const fastlo::SE3d& A, const fastlo::SE3d& B) {
  return fastlo::se3::angle(fastlo::se3::inverse(A) * B) * 180.0 / M_PI;
}
inline double trans_err(const fastlo::SE3d& A, const fastlo::SE3d& B) {
  return (fastlo::se3::inverse(A) * B).translation().norm();
}

}  // namespace fastlo_test
