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

namespace {

double yaw_of(const SE3d& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)); }
double wrap(double a) { return std::remainder(a, 2.0 * M_PI); }

/// Whether a horizontal ray from the sensor's ground point at `height` above the ground, in
/// any of 16 directions, hits something within `reach`.
bool crowded(const World& w, const Vec3d& p, double height, double reach) {
  const Vec3d o(p.x(), p.y(), w.ground_height(p.x(), p.y()) + height);
  for (int k = 0; k < 16; ++k) {
    const double a = k * M_PI / 8.0;
    double t;
    if (w.raycast(o, Vec3d(std::cos(a), std::sin(a), 0.0), reach, t)) return true;
  }
  return false;
}

}  // namespace

TEST_CASE("sim: the highway drive at 35 m/s stays in its lane with a continuous heading",
          "[sim][highway]") {
  ScenarioOptions so;
  so.world = "highway";
  so.speed = 35.0;
  so.frames = 500;  // 1.75 km: the first straight, a curve and more
  so.seed = 2;
  const Scenario sc = make_scenario(so);
  const World& w = sc.world;
  const Trajectory& tr = sc.trajectory;
  const HighwayLayout& hw = w.highway();
  const double lane = hw.lane_offset(std::min(1, hw.lanes - 1));
  const double dt = 0.01, T = 0.1 * 501;
  double max_dyaw = 0.0, turned = 0.0, worst_lateral = 0.0, worst_height = 0.0;
  double max_step = 0.0, min_step = 1e9;
  SE3d prev = tr.pose(0.0);
  for (int k = 1; k * dt <= T; ++k) {
    const SE3d cur = tr.pose(k * dt);
    const double dyaw = wrap(yaw_of(cur) - yaw_of(prev));
    max_dyaw = std::max(max_dyaw, std::abs(dyaw));
    turned += dyaw;
    const Vec3d p = cur.translation();
    const PathProjection pr = hw.road.project(Vec2d(p.x(), p.y()));
    worst_lateral = std::max(worst_lateral, std::abs(pr.lateral - lane));
    worst_height = std::max(worst_height, std::abs(p.z() - hw.surface(pr.s) - 1.73));
    const double step = (p - prev.translation()).norm();
    max_step = std::max(max_step, step);
    min_step = std::min(min_step, step);
    prev = cur;
  }
  INFO("turned " << turned * 180 / M_PI << " deg, max yaw step " << max_dyaw << " rad");
  CHECK(std::abs(turned) > 0.5 * M_PI - 0.1);  // it drove through a curve of 90 deg
  CHECK(max_dyaw < 35.0 / 390.0 * dt * 1.01);  // continuous: curvature <= 1 / (400 m - lane)
  CHECK(worst_lateral < 1e-6);                 // on its lane's centre all along
  CHECK(worst_height < 0.02);
  CHECK(max_step < 35.0 * dt * 1.001);
  CHECK(min_step > 35.0 * dt * 0.999);
  // Nothing stands on the carriageway: horizontal rays from the lane at bumper height reach
  // the next lane's centre without a hit.
  for (double t = 0.0; t < T; t += 0.5)
    CHECK_FALSE(crowded(w, tr.pose(t).translation(), 0.5, HighwayLayout::kLaneWidth));
}

TEST_CASE("sim: city loop and zigzag at 35 m/s stay in the streets", "[sim]") {
  CHECK(street_corner_radius(8.0) == 12.0);  // default outputs unchanged up to 12 m/s
  CHECK(street_corner_radius(12.0) == 12.0);
  CHECK(street_corner_radius(35.0) == 20.0);
  for (const char* kind : {"zigzag", "loop"}) {
    INFO(kind);
    ScenarioOptions so;
    so.trajectory = kind;
    so.speed = 35.0;
    so.frames = 300;
    const Scenario sc = make_scenario(so);
    double max_step = 0.0, max_dyaw = 0.0;
    int near = 0;
    SE3d prev = sc.trajectory.pose(0.0);
    for (double t = 0.02; t < 30.1; t += 0.02) {
      const SE3d cur = sc.trajectory.pose(t);
      max_step = std::max(max_step, (cur.translation() - prev.translation()).norm());
      max_dyaw = std::max(max_dyaw, std::abs(wrap(yaw_of(cur) - yaw_of(prev))));
      near += crowded(sc.world, cur.translation(), 1.0, 1.2);
      prev = cur;
    }
    CHECK(near == 0);  // 1.2 m clear at 1 m above the street, corners included
    CHECK(max_step < 35.0 * 0.02 * 1.01);
    CHECK(max_dyaw < 35.0 / 20.0 * 0.02 * 1.01);  // corner radius 20 m
  }
}

TEST_CASE("sim: a hand-held walk around the campus", "[sim][campus]") {
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    INFO("seed " << seed);
    ScenarioOptions so;
    so.world = "campus";
    so.frames = 600;
    so.seed = seed;
    const Scenario sc = make_scenario(so);
    const World& w = sc.world;
    const Trajectory& tr = sc.trajectory;
    REQUIRE(tr.closed());
    CHECK(tr.duration() == Approx(60.0).epsilon(1e-9));  // one lap = the recording
    const double dt = 0.01;
    const int n = static_cast<int>(std::lround(tr.duration() / dt));
    double path = 0.0, max_speed = 0.0, max_rate = 0.0, max_roll = 0.0, max_pitch = 0.0;
    double min_h = 1e9, max_h = -1e9, far = 0.0, stood = 0.0, max_rot = 0.0;
    int near = 0;
    SE3d prev = tr.pose(0.0);
    const Vec3d home = prev.translation();
    for (int k = 1; k <= n; ++k) {
      const double t = k * dt;
      const SE3d cur = tr.pose(t);
      const Vec3d p = cur.translation();
      const double step = (p - prev.translation()).head<2>().norm();
      path += step;
      max_speed = std::max(max_speed, step / dt);
      if (step / dt < 0.05) stood += dt;
      max_rate = std::max(max_rate, std::abs(wrap(yaw_of(cur) - yaw_of(prev))) / dt);
      max_rot = std::max(max_rot, rot_diff(prev, cur));
      const Mat3d& R = cur.linear();
      max_pitch = std::max(max_pitch, std::abs(std::asin(R(2, 0))));
      max_roll = std::max(max_roll, std::abs(std::atan2(R(2, 1), R(2, 2))));
      const double h = p.z() - w.ground_height(p.x(), p.y());
      min_h = std::min(min_h, h);
      max_h = std::max(max_h, h);
      far = std::max(far, (p - home).norm());
      if (k % 5 == 0) near += crowded(w, p, 1.0, 1.0) + crowded(w, p, 0.3, 1.0);
      prev = cur;
    }
    const double deg = M_PI / 180.0;
    INFO("mean speed " << path / tr.duration() << ", max " << max_speed << " m/s; yaw rate "
                       << max_rate / deg << " deg/s; roll " << max_roll / deg << ", pitch "
                       << max_pitch / deg << " deg; standing " << stood << " s");
    CHECK(path / tr.duration() >= 1.1);
    CHECK(path / tr.duration() <= 1.6);
    CHECK(max_speed < 1.75);
    CHECK(stood > 2.0);  // two short stops of 1.5-2.5 s standing each
    CHECK(stood < 8.0);
    CHECK(max_rate >= 60.0 * deg);
    CHECK(max_rate <= 120.0 * deg);
    CHECK(max_rot < 120.0 * deg * dt);  // continuous
    CHECK(max_roll >= 1.0 * deg);
    CHECK(max_roll <= 3.0 * deg);
    CHECK(max_pitch >= 1.0 * deg);
    CHECK(max_pitch <= 3.0 * deg);
    CHECK(min_h >= 1.3);
    CHECK(max_h <= 1.5);
    CHECK(far > 15.0);                                          // a real walk ...
    CHECK((tr.pose(59.95).translation() - home).norm() < 0.2);  // ... home at the end
    CHECK((tr.pose(tr.duration()).translation() - home).norm() < 1e-9);
    CHECK(near == 0);  // nothing within 1 m at knee or chest height
    // Corners: 50-110 deg each, over 2-3 s at the mean speed (the speed varies by 17 %).
    const double v = tr.options().speed;
    int corners = 0;
    for (const PathSegment& g : tr.segments()) {
      if (g.curvature == 0.0) continue;
      ++corners;
      const double turn = std::abs(g.curvature) * g.length;
      CHECK(turn >= 50.0 * deg - 1e-9);
      CHECK(turn <= 110.0 * deg + 1e-9);
      CHECK(g.length / v >= 1.5);
      CHECK(g.length / v <= 3.0 + 1e-9);
    }
    CHECK(corners >= 5);
  }
}

TEST_CASE("sim: the walk's step bob is 2.5 cm at 1.85 Hz", "[sim][campus]") {
  ScenarioOptions so;
  so.world = "campus";
  so.frames = 600;
  const Scenario sc = make_scenario(so);
  const Trajectory& tr = sc.trajectory;
  REQUIRE(tr.body().stops.size() == 2);
  const double t1 = tr.body().stops[0].t0;  // walking all along [0, t1]
  REQUIRE(t1 > 10.0);
  // Fourier amplitude of the height above the ground at a few frequencies over [0, t1],
  // an integer number of 1.85 Hz cycles long.
  const double window = std::floor(t1 * 1.85) / 1.85;
  const auto amplitude = [&](double f) {
    double c = 0.0, s = 0.0;
    const int n = 4000;
    for (int k = 0; k < n; ++k) {
      const double t = window * (k + 0.5) / n;
      const Vec3d p = tr.pose(t).translation();
      const double z = p.z() - sc.world.ground_height(p.x(), p.y()) - tr.body().height;
      c += z * std::cos(2.0 * M_PI * f * t);
      s += z * std::sin(2.0 * M_PI * f * t);
    }
    return 2.0 / n * std::hypot(c, s);
  };
  CHECK(amplitude(1.85) == Approx(0.025).margin(0.001));
  CHECK(amplitude(1.5) < 0.004);
  CHECK(amplitude(2.2) < 0.004);
  CHECK(amplitude(0.925) < 0.004);
}
