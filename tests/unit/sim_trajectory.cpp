// SPDX-License-Identifier: MIT
// Simulated trajectories: closed loops, lengths, continuity, ground following.
#include <simulator.hpp>

#include <catch2/catch.hpp>

#include <cmath>

using namespace fastlo;
using namespace fastlo::sim;

namespace {

double rot_diff(const SE3d& a, const SE3d& b) { return se3::angle(se3::inverse(a) * b); }

/// 3-D length of the sensor's path over [0, T] sampled every dt, and the largest step.
double sampled_length(const Trajectory& tr, double T, double dt, double* max_step = nullptr,
                      double* max_rot_step = nullptr) {
  double len = 0.0, ms = 0.0, mr = 0.0;
  SE3d prev = tr.pose(0.0);
  const int n = static_cast<int>(std::lround(T / dt));
  for (int k = 1; k <= n; ++k) {
    const SE3d cur = tr.pose(T * k / n);
    const double step = (cur.translation() - prev.translation()).norm();
    len += step;
    ms = std::max(ms, step);
    mr = std::max(mr, rot_diff(prev, cur));
    prev = cur;
  }
  if (max_step) *max_step = ms;
  if (max_rot_step) *max_rot_step = mr;
  return len;
}

}  // namespace

TEST_CASE("sim: a loop closes after one lap and has the requested length", "[sim]") {
  const World w(WorldConfig{}, 1);
  for (int variant = 0; variant < 3; ++variant) {
    DriveOptions opt;
    opt.speed = variant == 2 ? 6.0 : 8.0;
    opt.speed_variation = variant == 1 ? 0.3 : 0.0;
    const int nbx = 1 + variant, nby = 2;
    const Trajectory tr = Trajectory::loop(w, 1, 1, nbx, nby, opt);
    const double nominal = Trajectory::loop_length(w, nbx, nby, opt);
    CHECK(tr.closed());
    CHECK(tr.length() == Approx(nominal).epsilon(1e-12));
    CHECK(tr.duration() == Approx(nominal / opt.speed).epsilon(1e-12));
    const SE3d a = tr.pose(0.0), b = tr.pose(tr.duration());
    CHECK((a.translation() - b.translation()).norm() < 1e-9);
    CHECK(rot_diff(a, b) < 1e-9);
    // Periodic beyond one lap.
    CHECK((tr.pose(tr.duration() + 3.7).translation() - tr.pose(3.7).translation()).norm() < 1e-9);
    // Measured 3-D length within 2 % of the request (slopes add a little).
    double max_step = 0.0, max_rot = 0.0;
    const double dt = 0.01;
    const double len = sampled_length(tr, tr.duration(), dt, &max_step, &max_rot);
    CHECK(len == Approx(nominal).epsilon(0.02));
    CHECK(len >= nominal * 0.999);
    // Continuous: no jumps in position or attitude.
    CHECK(max_step < opt.speed * (1.0 + opt.speed_variation) * dt * 1.01);
    CHECK(max_rot < 0.02);
  }
  // loop_up_to picks the largest loop within the budget.
  const Trajectory best = Trajectory::loop_up_to(w, 450.0);
  CHECK(best.length() <= 450.0);
  CHECK(best.length() > 300.0);
}

TEST_CASE("sim: the sensor rides 1.73 m above the ground and follows its slope", "[sim]") {
  const World w(WorldConfig{}, 4);
  const Trajectory tr = Trajectory::loop(w, 1, 1, 2, 2);
  double max_pitch = 0.0;
  for (double t = 0.0; t < tr.duration(); t += 0.37) {
    const SE3d T = tr.pose(t);
    const Vec3d p = T.translation();
    CHECK(p.z() - w.ground_height(p.x(), p.y()) == Approx(1.73).margin(0.05));
    // Orthonormal, right-handed, z roughly up; x along the direction of travel.
    CHECK((T.linear().transpose() * T.linear() - Mat3d::Identity()).norm() < 1e-12);
    CHECK(T.linear().determinant() == Approx(1.0).epsilon(1e-12));
    CHECK(T.linear()(2, 2) > 0.99);
    const Vec3d v = (tr.pose(t + 1e-4).translation() - tr.pose(t - 1e-4).translation()) / 2e-4;
    CHECK(v.normalized().dot(T.linear().col(0)) > 0.999);
    CHECK(v.norm() == Approx(8.0).epsilon(0.01));
    max_pitch = std::max(max_pitch, std::abs(std::asin(T.linear()(2, 0))));
  }
  CHECK(max_pitch > 0.005);  // not flat
  CHECK(max_pitch < 0.08);   // gentle
}

TEST_CASE("sim: straight and zigzag drives", "[sim]") {
  WorldConfig wc;
  wc.blocks_x = 8;
  const World w(wc, 2);
  const Trajectory s = Trajectory::straight(w, 0, 2, 300.0);
  CHECK_FALSE(s.closed());
  CHECK(s.length() == Approx(300.0));
  const Vec3d a = s.pose(0.0).translation(), b = s.pose(s.duration()).translation();
  CHECK(a.x() == Approx(0.0).margin(1e-12));
  CHECK(b.x() == Approx(300.0).margin(1e-9));
  CHECK(b.y() == Approx(2 * w.street_pitch()).margin(1e-9));
  // Past the end an open path continues straight (scans need 0.1 s beyond the last start).
  CHECK(s.pose(s.duration() + 0.1).translation().x() == Approx(300.8).margin(1e-9));

  const Trajectory z = Trajectory::zigzag(w, 0, 0, 400.0);
  CHECK(z.length() >= 400.0);
  int left = 0, right = 0;
  for (const auto& g : z.segments()) {
    left += g.curvature > 0.0;
    right += g.curvature < 0.0;
  }
  CHECK(left >= 2);
  CHECK(right >= 2);
  CHECK(std::abs(left - right) <= 1);
  double max_step = 0.0;
  const double len = sampled_length(z, z.duration(), 0.01, &max_step);
  CHECK(len == Approx(z.length()).epsilon(0.02));
  CHECK(max_step < 8.0 * 0.01 * 1.01);
}

TEST_CASE("sim: bad trajectory requests throw", "[sim]") {
  const World w(WorldConfig{}, 1);
  CHECK_THROWS_AS(Trajectory::loop(w, 5, 5, 3, 3), std::invalid_argument);
  DriveOptions opt;
  opt.corner_radius = 50.0;
  CHECK_THROWS_AS(Trajectory::loop(w, 1, 1, 1, 1, opt), std::invalid_argument);
  opt = DriveOptions{};
  opt.speed = 0.0;
  CHECK_THROWS_AS(Trajectory::straight(w, 0, 0, 10.0, opt), std::invalid_argument);
  WorldConfig bad;
  bad.ground_cell = 6.0;  // not a multiple of grid_cell = 4
  CHECK_THROWS_AS(World(bad, 1), std::invalid_argument);
}
