// SPDX-License-Identifier: MIT
// The simulated sensors: beam layout, ranges, counts, noise on known planes, determinism,
// timing convention and motion distortion.
#include <simulator.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <thread>

using namespace fastlo;
using namespace fastlo::sim;

namespace {

SE3d at(double x, double y, double z) {
  SE3d T = SE3d::Identity();
  T.translation() = Vec3d(x, y, z);
  return T;
}

double range(const PointXYZIT& p) {
  return std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
}

double elevation_deg(const PointXYZIT& p) { return std::asin(p.z / range(p)) * 180.0 / M_PI; }

/// Distinct values of a sorted list, split where consecutive values differ by more than gap.
std::vector<double> clusters(std::vector<double> v, double gap) {
  std::sort(v.begin(), v.end());
  std::vector<double> centres;
  std::size_t start = 0;
  for (std::size_t k = 1; k <= v.size(); ++k) {
    if (k == v.size() || v[k] - v[k - 1] > gap) {
      double s = 0.0;
      for (std::size_t q = start; q < k; ++q) s += v[q];
      centres.push_back(s / double(k - start));
      start = k;
    }
  }
  return centres;
}

bool same_bytes(const std::vector<PointXYZIT>& a, const std::vector<PointXYZIT>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
}

}  // namespace

TEST_CASE("sim: HDL-64 scan in the city has 64 beams, ranges in [1, 120], KITTI-like count",
          "[sim]") {
  const World w(WorldConfig{}, 1);
  const Trajectory traj = Trajectory::loop_up_to(w, 450.0);
  const SpinningConfig cfg;
  REQUIRE(cfg.elevations_deg.size() == 64);
  CHECK(cfg.elevations_deg.front() == Approx(2.0));
  CHECK(cfg.elevations_deg.back() == Approx(-24.9));
  for (double t : {0.0, 13.0, 31.0}) {
    const auto pts = render_spinning(w, traj, t, cfg, 7, static_cast<std::uint64_t>(t * 10));
    // 64 x 2000 = 128,000 rays, 2 % dropouts: at most ~125.4k; a street canyon loses a few
    // hundred more to the sky. Real KITTI scans have 120k-130k points.
    CHECK(pts.size() > 118000);
    CHECK(pts.size() < 126000);
    std::vector<double> el;
    el.reserve(pts.size());
    double rmin = 1e9, rmax = 0.0;
    for (const auto& p : pts) {
      const double r = range(p);
      rmin = std::min(rmin, r);
      rmax = std::max(rmax, r);
      el.push_back(elevation_deg(p));
    }
    CHECK(rmin >= 1.0);
    CHECK(rmax <= 120.0);
    CHECK(rmax > 100.0);  // open street ends reach far
    const auto c = clusters(el, 0.1);
    REQUIRE(c.size() == 64);
    for (std::size_t b = 0; b < 64; ++b)
      CHECK(c[63 - b] == Approx(cfg.elevations_deg[b]).margin(1e-4));
  }
}

TEST_CASE("sim: spinning sweep starts behind the sensor and turns clockwise (KISS-ICP time)",
          "[sim]") {
  const World w(WorldConfig{}, 1);
  const Trajectory traj = Trajectory::loop_up_to(w, 450.0);
  std::vector<std::uint32_t> ids;
  const auto pts = render_spinning(w, traj, 2.0, SpinningConfig{}, 7, 20, &ids);
  REQUIRE(ids.size() == pts.size());
  double worst = 0.0, tmin = 1.0, tmax = -1.0;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const double t = 0.5 * (-std::atan2(double(pts[k].y), double(pts[k].x)) / M_PI + 1.0) * 0.1;
    worst = std::max(worst, std::abs(t - pts[k].time));
    tmin = std::min(tmin, pts[k].time);
    tmax = std::max(tmax, pts[k].time);
    CHECK(pts[k].time == Approx(0.1 * (ids[k] % 2000) / 2000.0).margin(1e-15));
  }
  CHECK(worst < 1e-6);
  CHECK(tmin >= 0.0);
  CHECK(tmin < 1e-4);
  CHECK(tmax < 0.1);
  CHECK(tmax > 0.0999);
}

TEST_CASE("sim: zero-noise points lie exactly on known planes, noisy ones at sigma", "[sim]") {
  // Flat ground z = 0 and a wall x = 8 facing the sensor at (0, 0, 1.73).
  WorldConfig wc = WorldConfig::ground_only(130.0);
  wc.extra_boxes.push_back(Box{Vec3d(8.0, -3.0, -1.0), Vec3d(9.0, 3.0, 6.0), 0.5f});
  const World w(wc, 2);
  const Trajectory still = Trajectory::fixed(at(0, 0, 1.73));
  SpinningConfig cfg;
  cfg.noise_sigma = 0.0;
  cfg.dropout = 0.0;
  SECTION("zero noise: on the planes to 1e-6, and an exact return count") {
    const auto pts = render_spinning(w, still, 0.0, cfg, 1, 0);
    std::size_t ground = 0, wall = 0;
    for (const auto& p : pts) {
      const bool on_ground = std::abs(p.z + 1.73) < 1e-6;
      const bool on_wall = std::abs(p.x - 8.0) < 1e-6;
      CHECK((on_ground || on_wall));
      ground += on_ground;
      wall += on_wall && !on_ground;
    }
    CHECK(wall > 1000);
    CHECK(ground > 50000);
    // Without the wall every beam below -asin(1.73 / 120) hits the ground in all columns.
    const World open(WorldConfig::ground_only(130.0), 2);
    const auto all = render_spinning(open, still, 0.0, cfg, 1, 0);
    std::size_t expected = 0;
    for (double e : cfg.elevations_deg)
      if (1.73 / std::sin(-e * M_PI / 180.0) <= 120.0 && e < 0.0) expected += 2000;
    CHECK(all.size() == expected);
  }
  SECTION("noise sigma: range residual RMS and wall distance RMS match sigma") {
    cfg.noise_sigma = 0.05;
    const auto pts = render_spinning(w, still, 0.0, cfg, 1, 0);
    double ss = 0.0, sum = 0.0, wall_ss = 0.0;
    std::size_t n = 0, nw = 0;
    for (const auto& p : pts) {
      const Vec3d q(p.x, p.y, p.z);
      const Vec3d d = q.normalized();
      // Exact range along this direction: to the wall if it gets there first, else the ground.
      double r_true = std::numeric_limits<double>::infinity();
      if (d.x() > 0.0) {
        const double tw = 8.0 / d.x();
        const Vec3d hw = tw * d;
        if (std::abs(hw.y()) <= 3.0 && hw.z() + 1.73 <= 6.0 && hw.z() + 1.73 >= 0.0) r_true = tw;
      }
      if (!std::isfinite(r_true) && d.z() < 0.0) r_true = 1.73 / -d.z();
      REQUIRE(std::isfinite(r_true));
      const double res = q.norm() - r_true;
      ss += res * res;
      sum += res;
      ++n;
      if (r_true < 8.5 && std::abs(q.y()) < 1.0 && std::abs(q.z()) < 1.0) {  // near-normal
        wall_ss += (q.x() - 8.0) * (q.x() - 8.0);
        ++nw;
      }
    }
    REQUIRE(n > 50000);
    REQUIRE(nw > 200);
    CHECK(std::sqrt(ss / n) == Approx(0.05).epsilon(0.03));
    CHECK(std::abs(sum / n) < 4.0 * 0.05 / std::sqrt(double(n)));
    CHECK(std::sqrt(wall_ss / nw) == Approx(0.05).epsilon(0.2));
  }
  SECTION("dropout rate") {
    cfg.dropout = 0.02;
    const World open(WorldConfig::ground_only(130.0), 2);
    const auto some = render_spinning(open, still, 0.0, cfg, 1, 0);
    cfg.dropout = 0.0;
    const auto all = render_spinning(open, still, 0.0, cfg, 1, 0);
    const double kept = double(some.size()) / double(all.size());
    CHECK(kept == Approx(0.98).margin(0.003));
  }
}

TEST_CASE("sim: renders are byte-identical for the same key, different otherwise", "[sim]") {
  WorldConfig wc;
  wc.blocks_x = wc.blocks_y = 3;
  const World w(wc, 5);
  const Trajectory traj = Trajectory::loop_up_to(w, 300.0);
  const SpinningConfig cfg;
  const auto a = render_spinning(w, traj, 1.0, cfg, 9, 10);
  const auto b = render_spinning(w, traj, 1.0, cfg, 9, 10);
  std::vector<PointXYZIT> c;
  std::thread th([&] { c = render_spinning(w, traj, 1.0, cfg, 9, 10); });
  th.join();
  CHECK(same_bytes(a, b));
  CHECK(same_bytes(a, c));
  CHECK_FALSE(same_bytes(a, render_spinning(w, traj, 1.0, cfg, 10, 10)));  // noise seed
  CHECK_FALSE(same_bytes(a, render_spinning(w, traj, 1.0, cfg, 9, 11)));   // frame
  const World w2(wc, 6);
  CHECK_FALSE(same_bytes(a, render_spinning(w2, traj, 1.0, cfg, 9, 10)));  // world seed
  const LivoxConfig lc;
  CHECK(same_bytes(render_livox(w, traj, 1.0, lc, 9, 10), render_livox(w, traj, 1.0, lc, 9, 10)));
}

TEST_CASE("sim: forward motion shifts wall points by v * t in the sensor frame", "[sim]") {
  // Flat ground and a wide wall at x = 40; the sensor drives along +x at 10 m/s.
  WorldConfig wc = WorldConfig::ground_only(130.0);
  wc.extra_boxes.push_back(Box{Vec3d(40.0, -100.0, -1.0), Vec3d(41.0, 100.0, 30.0), 0.5f});
  const World w(wc, 2);
  DriveOptions opt;
  opt.speed = 10.0;
  const Trajectory traj = Trajectory::straight(w, 0, 0, 30.0, opt);
  REQUIRE((traj.pose(0.0).translation() - Vec3d(0, 0, 1.73)).norm() < 1e-12);
  REQUIRE((traj.pose(0.05).translation() - Vec3d(0.5, 0, 1.73)).norm() < 1e-12);
  SpinningConfig cfg;
  cfg.noise_sigma = 0.0;
  cfg.dropout = 0.0;
  std::vector<std::uint32_t> id_on, id_off;
  cfg.distortion = true;
  const auto on = render_spinning(w, traj, 0.0, cfg, 1, 0, &id_on);
  cfg.distortion = false;
  const auto off = render_spinning(w, traj, 0.0, cfg, 1, 0, &id_off);
  std::map<std::uint32_t, std::size_t> index_off;
  for (std::size_t k = 0; k < off.size(); ++k) index_off[id_off[k]] = k;
  std::size_t matched = 0;
  double worst = 0.0, max_shift = 0.0;
  for (std::size_t k = 0; k < on.size(); ++k) {
    const auto it = index_off.find(id_on[k]);
    if (it == index_off.end()) continue;
    const PointXYZIT& p = on[k];
    const PointXYZIT& q = off[it->second];
    if (std::abs(q.x - 40.0) > 1e-4) continue;  // wall points only
    REQUIRE(p.time == q.time);
    const double shift = q.x - p.x;
    worst = std::max(worst, std::abs(shift - 10.0 * p.time));
    max_shift = std::max(max_shift, shift);
    // Same direction, shorter range.
    CHECK(std::abs(p.y / p.x - q.y / q.x) < 1e-5);
    ++matched;
  }
  CHECK(matched > 5000);
  CHECK(worst < 2e-5);
  CHECK(max_shift > 0.4);  // points near the scan's end moved ~0.5 m
}

TEST_CASE("sim: per-point poses undo the distortion of a turning sensor", "[sim]") {
  // A walled yard; the path turns left through 90 deg at 8 m/s (yaw rate 0.67 rad/s).
  WorldConfig wc = WorldConfig::ground_only(60.0);
  wc.extra_boxes = {Box{Vec3d(-50, -50, -1), Vec3d(-49, 50, 20), 0.5f},
                    Box{Vec3d(49, -50, -1), Vec3d(50, 50, 20), 0.5f},
                    Box{Vec3d(-50, -50, -1), Vec3d(50, -49, 20), 0.5f},
                    Box{Vec3d(-50, 49, -1), Vec3d(50, 50, 20), 0.5f}};
  const World w(wc, 2);
  const Trajectory traj = Trajectory::from_waypoints(
      w, {Vec2d(-30, -20), Vec2d(20, -20), Vec2d(20, 30)}, false, DriveOptions{});
  const double t0 = 50.0 / 8.0 - 0.3;  // entering the corner
  SpinningConfig cfg;
  cfg.noise_sigma = 0.0;
  cfg.dropout = 0.0;
  const auto pts = render_spinning(w, traj, t0, cfg, 1, 0);
  const SE3d T0 = traj.pose(t0);
  const auto surface_error = [](const Vec3d& q) {
    const double e_wall =
        std::min(std::abs(std::abs(q.x()) - 49.0), std::abs(std::abs(q.y()) - 49.0));
    return std::min(e_wall, std::abs(q.z()));
  };
  double worst_deskewed = 0.0, worst_naive = 0.0;
  for (const auto& p : pts) {
    const Vec3d q(p.x, p.y, p.z);
    worst_deskewed = std::max(worst_deskewed, surface_error(traj.pose(t0 + p.time) * q));
    worst_naive = std::max(worst_naive, surface_error(T0 * q));
  }
  CHECK(worst_deskewed < 2e-5);
  CHECK(worst_naive > 0.5);
}

TEST_CASE("sim: Livox-like scans: field of view, ranges, times, non-repetitive", "[sim]") {
  const World w(WorldConfig{}, 1);
  const Trajectory traj = Trajectory::loop_up_to(w, 450.0);
  const LivoxConfig cfg;
  std::vector<std::uint32_t> ids0, ids1;
  const auto s0 = render_livox(w, traj, 0.0, cfg, 3, 0, &ids0);
  const auto s1 = render_livox(w, traj, 0.1, cfg, 3, 1, &ids1);
  for (const auto* s : {&s0, &s1}) {
    // 20,000 rays; in a street most of the upward half sees sky.
    CHECK(s->size() > 8000);
    CHECK(s->size() < 19700);
    double prev = -1.0, emin = 90.0, emax = -90.0;
    for (const auto& p : *s) {
      const double r = range(p);
      CHECK(r >= 0.1);
      CHECK(r <= 40.0);
      CHECK(p.time >= prev);
      prev = p.time;
      emin = std::min(emin, elevation_deg(p));
      emax = std::max(emax, elevation_deg(p));
    }
    CHECK(prev < 0.1);
    CHECK(emin >= -7.0 - 1e-4);
    CHECK(emin < -6.5);
    CHECK(emax <= 52.0 + 1e-4);
    CHECK(emax > 40.0);
  }
  // Azimuth coverage: every 10-deg sector gets points.
  std::vector<int> sectors(36, 0);
  for (const auto& p : s0) {
    const double az = std::atan2(p.y, p.x) * 180.0 / M_PI + 180.0;
    ++sectors[std::min(35, static_cast<int>(az / 10.0))];
  }
  CHECK(*std::min_element(sectors.begin(), sectors.end()) > 20);
  // Non-repetitive: from a fixed pose, two scans share (almost) no ray direction.
  const Trajectory still = Trajectory::fixed(traj.pose(0.0));
  LivoxConfig exact = cfg;
  exact.noise_sigma = 0.0;
  const auto a = render_livox(w, still, 0.0, exact, 3, 0);
  const auto b = render_livox(w, still, 0.1, exact, 3, 1);
  std::vector<std::pair<int, int>> dirs;
  const auto key = [](const PointXYZIT& p) {
    const double r = range(p);
    return std::make_pair(static_cast<int>(std::lround(std::atan2(p.y, p.x) * 1e4)),
                          static_cast<int>(std::lround(std::asin(p.z / r) * 1e4)));
  };
  for (const auto& p : a) dirs.push_back(key(p));
  std::sort(dirs.begin(), dirs.end());
  std::size_t shared = 0;
  for (const auto& p : b) shared += std::binary_search(dirs.begin(), dirs.end(), key(p));
  CHECK(shared < b.size() / 100);
}
