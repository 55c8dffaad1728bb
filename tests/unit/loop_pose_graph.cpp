// SPDX-License-Identifier: MIT
// SE(3) pose-graph optimisation: Jacobians, convergence to a known solution, robustness to a
// false loop, drift correction, map corrections.
#include <fastlo/loop/pose_graph.hpp>
#include <fastlo/loop/types.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using namespace fastlo;
using namespace fastlo::loop;

namespace {

constexpr double kDeg = M_PI / 180.0;

Vec6d random_twist(std::mt19937& rng, double sigma_t, double sigma_r) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec6d xi;
  xi << sigma_t * n(rng), sigma_t * n(rng), sigma_t * n(rng), sigma_r * n(rng), sigma_r * n(rng),
      sigma_r * n(rng);
  return xi;
}

/// 100 poses on a 20 m circle, heading along it, with a gentle 3-D wobble (z, roll, pitch).
std::vector<SE3d> circle(int n = 100, double radius = 20.0) {
  std::vector<SE3d> out;
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * k / n;
    SE3d T = SE3d::Identity();
    T.linear() = (Eigen::AngleAxisd(a + M_PI / 2, Vec3d::UnitZ()) *
                  Eigen::AngleAxisd(0.05 * std::sin(3 * a), Vec3d::UnitX()) *
                  Eigen::AngleAxisd(0.03 * std::cos(2 * a), Vec3d::UnitY()))
                     .toRotationMatrix();
    T.translation() = Vec3d(radius * std::cos(a), radius * std::sin(a), 0.5 * std::sin(2 * a));
    out.push_back(T);
  }
  return out;
}

double max_translation_error(const std::vector<SE3d>& a, const std::vector<SE3d>& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    m = std::max(m, (a[i].translation() - b[i].translation()).norm());
  }
  return m;
}
double max_rotation_error(const std::vector<SE3d>& a, const std::vector<SE3d>& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    m = std::max(m, se3::angle(se3::inverse(a[i]) * b[i]));
  }
  return m;
}
/// Absolute trajectory error (RMS of position differences); node 0 is fixed at the truth, so
/// no alignment is needed.
double ate(const std::vector<SE3d>& est, const std::vector<SE3d>& gt) {
  double s = 0.0;
  for (std::size_t i = 0; i < est.size(); ++i) {
    s += (est[i].translation() - gt[i].translation()).squaredNorm();
  }
  return std::sqrt(s / static_cast<double>(est.size()));
}

SE3d rel(const SE3d& a, const SE3d& b) { return se3::inverse(a) * b; }

}  // namespace

TEST_CASE("pose graph: edge Jacobians match finite differences", "[loop]") {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const SE3d Ti = se3::exp(random_twist(rng, 5.0, 1.0));
    const SE3d Tj = se3::exp(random_twist(rng, 5.0, 1.0));
    // Measurement near the current relative pose, as in a real graph, but with a sizable error.
    const SE3d Z = rel(Ti, Tj) * se3::exp(random_twist(rng, 0.3, 0.2));
    Vec6d e0;
    Mat6d Ji, Jj;
    PoseGraph::linearize_edge(Ti, Tj, Z, e0, Ji, Jj);
    const double h = 1e-6;
    Mat6d Ni, Nj;
    for (int k = 0; k < 6; ++k) {
      Vec6d d = Vec6d::Zero();
      d[k] = h;
      Vec6d ep, em;
      Mat6d A, B;
      PoseGraph::linearize_edge(Ti * se3::exp(d), Tj, Z, ep, A, B);
      PoseGraph::linearize_edge(Ti * se3::exp(-d), Tj, Z, em, A, B);
      Ni.col(k) = (ep - em) / (2 * h);
      PoseGraph::linearize_edge(Ti, Tj * se3::exp(d), Z, ep, A, B);
      PoseGraph::linearize_edge(Ti, Tj * se3::exp(-d), Z, em, A, B);
      Nj.col(k) = (ep - em) / (2 * h);
    }
    CHECK((Ni - Ji).norm() < 1e-6);
    CHECK((Nj - Jj).norm() < 1e-6);
  }
}

TEST_CASE("pose graph: noise-free circle converges to the known solution", "[loop]") {
  const std::vector<SE3d> gt = circle();
  std::mt19937 rng(9);
  PoseGraph g;
  g.add_node(gt[0]);
  for (std::size_t k = 1; k < gt.size(); ++k) {
    // Initial guess: truth perturbed by up to ~1 m and ~10 deg per pose.
    g.add_node(gt[k] * se3::exp(random_twist(rng, 0.5, 5.0 * kDeg)));
  }
  const Mat6d info = information_from_sigmas(0.01, 0.2 * kDeg);
  for (std::size_t k = 0; k < gt.size(); ++k) {
    const std::size_t next = (k + 1) % gt.size();
    g.add_edge(k, next, rel(gt[k], gt[next]), info);
  }
  for (std::size_t k = 0; k + 50 < gt.size(); k += 10) {
    g.add_edge(k, k + 50, rel(gt[k], gt[k + 50]), info, /*robust=*/true);
  }
  g.fix(0);
  const auto r = g.optimize();
  INFO("iterations " << r.iterations << ", cost " << r.initial_cost << " -> " << r.final_cost);
  CHECK(r.converged());
  CHECK(r.final_cost < 1e-12 * r.initial_cost + 1e-12);
  CHECK(max_translation_error(g.poses(), gt) < 1e-6);
  CHECK(max_rotation_error(g.poses(), gt) < 1e-8);
  CHECK(g.pose(0).isApprox(gt[0]));  // gauge held
  for (double w : r.edge_weights) CHECK(w > 0.99);
}

TEST_CASE("pose graph: noisy circle with loop edges lands near the truth", "[loop]") {
  // LiDAR-odometry-like noise: 1 cm and 0.05 deg per step; the initial guess dead-reckons with
  // an extra 1 deg/step yaw drift the measurements do not have.
  const std::vector<SE3d> gt = circle();
  std::mt19937 rng(10);
  const double st = 0.01, sr = 0.05 * kDeg;
  const Mat6d info = information_from_sigmas(st, sr);
  Vec6d drift = Vec6d::Zero();
  drift[5] = 1.0 * kDeg;
  PoseGraph g;
  g.add_node(gt[0]);
  for (std::size_t k = 1; k < gt.size(); ++k) {
    const SE3d z = rel(gt[k - 1], gt[k]) * se3::exp(random_twist(rng, st, sr));
    const std::size_t id = g.add_node(g.pose(k - 1) * z * se3::exp(drift));
    g.add_edge(k - 1, id, z, info);
  }
  const double initial_error = max_translation_error(g.poses(), gt);
  for (std::size_t k = 0; k < 50; k += 5) {
    g.add_edge(k, k + 50, rel(gt[k], gt[k + 50]) * se3::exp(random_twist(rng, st, sr)), info,
               true);
  }
  g.add_edge(99, 0, rel(gt[99], gt[0]) * se3::exp(random_twist(rng, st, sr)), info, true);
  g.fix(0);
  const auto r = g.optimize();
  INFO("initial max error " << initial_error << " m, optimised "
                            << max_translation_error(g.poses(), gt) << " m, iterations "
                            << r.iterations);
  CHECK(r.converged());
  CHECK(initial_error > 10.0);
  CHECK(max_translation_error(g.poses(), gt) < 0.1);
  CHECK(max_rotation_error(g.poses(), gt) < 0.3 * kDeg);
  // At the optimum the cost is chi-square distributed: 0.5 * E[chi2] = 0.5 * (6 E - 6 (N - 1)).
  const double dof = 6.0 * static_cast<double>(g.num_edges()) - 6.0 * (gt.size() - 1.0);
  CHECK(r.final_cost < 0.5 * (dof + 5.0 * std::sqrt(2.0 * dof)));
}

TEST_CASE("pose graph: one false loop barely moves a consistent graph (robust kernel)", "[loop]") {
  const std::vector<SE3d> gt = circle();
  const double st = 0.01, sr = 0.05 * kDeg;
  const Mat6d info = information_from_sigmas(st, sr);
  auto build = [&](bool with_false_loop, bool robust) {
    std::mt19937 r2(12);
    PoseGraph g;
    g.add_node(gt[0]);
    for (std::size_t k = 1; k < gt.size(); ++k) {
      const SE3d z = rel(gt[k - 1], gt[k]) * se3::exp(random_twist(r2, st, sr));
      const std::size_t id = g.add_node(g.pose(k - 1) * z);
      g.add_edge(k - 1, id, z, info);
    }
    for (std::size_t k = 0; k < 50; k += 7) {
      g.add_edge(k, k + 50, rel(gt[k], gt[k + 50]) * se3::exp(random_twist(r2, st, sr)), info,
                 robust);
    }
    if (with_false_loop) {
      // Claims that node 25 is 1 m from node 75 (truly 40 m apart, facing the other way).
      SE3d wrong = SE3d::Identity();
      wrong.translation() = Vec3d(1.0, 0.0, 0.0);
      g.add_edge(25, 75, wrong, info, robust);
    }
    g.fix(0);
    const auto res = g.optimize();
    return std::make_pair(g.poses(), res);
  };
  const auto [clean, clean_r] = build(false, true);
  const auto [with_false, false_r] = build(true, true);
  const auto [nonrobust, nonrobust_r] = build(true, false);
  const double moved = max_translation_error(clean, with_false);
  const double moved_nonrobust = max_translation_error(clean, nonrobust);
  INFO("false loop moved the robust result by " << moved << " m, the non-robust by "
                                                << moved_nonrobust << " m");
  CHECK(clean_r.converged());
  CHECK(false_r.converged());
  CHECK(moved < 0.10);
  CHECK(moved_nonrobust > 1.0);  // without the kernel the same edge wrecks the map
  CHECK(false_r.edge_weights.back() < 1e-3);
  CHECK(max_translation_error(clean, gt) < 0.2);  // the estimate's own noise
}

TEST_CASE("pose graph: drift correction on a drive back to the start", "[loop]") {
  // 2 laps around an 80 m x 50 m block, a pose every 2 m; odometry with a yaw bias
  // (0.05 deg/m) and noise. Loop edges wherever the car passes within 3 m of an older pose.
  std::vector<SE3d> gt;
  const double L = 80.0, W = 50.0, step = 2.0, perim = 2 * (L + W);
  for (double s = 0.0; s < 2.0 * perim; s += step) {
    double t = std::fmod(s, perim), x, y, h;
    if (t < L) {
      x = t; y = 0; h = 0;
    } else if ((t -= L) < W) {
      x = L; y = t; h = M_PI / 2;
    } else if ((t -= W) < L) {
      x = L - t; y = W; h = M_PI;
    } else {
      t -= L;
      x = 0; y = W - t; h = -M_PI / 2;
    }
    SE3d T = SE3d::Identity();
    T.linear() = Eigen::AngleAxisd(h, Vec3d::UnitZ()).toRotationMatrix();
    T.translation() = Vec3d(x, y + 0.5 * (s >= perim), 0.0);  // second lap in the next lane
    gt.push_back(T);
  }
  std::mt19937 rng(21);
  const double st = 0.02, sr = 0.05 * kDeg;
  Vec6d bias = Vec6d::Zero();
  bias[5] = 0.1 * kDeg;  // per 2 m step
  bias[0] = 0.01;
  // Odometry information reflects its real per-step error (noise plus bias).
  const Mat6d odom_info = information_from_sigmas(0.03, 0.12 * kDeg);
  const Mat6d loop_info = information_from_sigmas(0.05, 0.5 * kDeg);
  PoseGraph g;
  std::vector<SE3d> odom{gt[0]};
  g.add_node(gt[0]);
  for (std::size_t k = 1; k < gt.size(); ++k) {
    const SE3d z = rel(gt[k - 1], gt[k]) * se3::exp(bias + random_twist(rng, st, sr));
    odom.push_back(odom.back() * z);
    g.add_node(odom.back());
    g.add_edge(k - 1, k, z, odom_info);
  }
  int loops = 0;
  for (std::size_t j = 0; j < gt.size(); ++j) {
    for (std::size_t i = 0; i + 40 < j; i += 3) {
      if ((gt[i].translation() - gt[j].translation()).norm() < 3.0 && j % 3 == 0) {
        g.add_edge(i, j, rel(gt[i], gt[j]) * se3::exp(random_twist(rng, 0.05, 0.5 * kDeg)),
                   loop_info, true);
        ++loops;
      }
    }
  }
  g.fix(0);
  const auto old_poses = g.poses();
  const auto r = g.optimize();
  const double ate_odom = ate(odom, gt);
  const double ate_opt = ate(g.poses(), gt);
  INFO("loops " << loops << ", ATE odometry " << ate_odom << " m, optimised " << ate_opt
                << " m, iterations " << r.iterations);
  CHECK(loops > 20);
  CHECK(r.converged());
  CHECK(ate_odom > 2.0);
  CHECK(ate_opt < ate_odom / 3.0);
  // Loops fix lap 2 against lap 1 and close lap 1; the shared bias leaves ~1 m of shape error.
  CHECK(ate_opt < 1.5);
  // Every true loop survived the robust kernel.
  for (std::size_t k = 0; k < g.num_edges(); ++k) {
    if (g.edges()[k].robust) CHECK(r.edge_weights[k] > 0.1);
  }

  // Map corrections carry the old keyframe poses (and their points) onto the new ones.
  const MapCorrection mc = map_corrections(old_poses, g.poses());
  REQUIRE(mc.corrections.size() == old_poses.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < old_poses.size(); ++k) {
    worst = std::max(worst, (mc.corrections[k] * old_poses[k]).matrix().isApprox(
                                g.pose(k).matrix(), 1e-9)
                                ? 0.0
                                : 1.0);
  }
  CHECK(worst == 0.0);
  CHECK(mc.max_translation > 1.0);
  CHECK(mc.max_translation == Approx(max_translation_error(old_poses, g.poses())).margin(1e-3 * mc.max_translation + 1.0));
  const std::size_t k = old_poses.size() / 2;
  Cloud pts{Vec3f(1, 2, 3), Vec3f(-4, 0.5, 1)};
  Cloud world = pts;
  for (Vec3f& p : world) p = (old_poses[k] * p.cast<double>()).cast<float>();
  apply_correction(mc.corrections[k], world);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    CHECK((world[i].cast<double>() - g.pose(k) * pts[i].cast<double>()).norm() < 1e-3);
  }
}

TEST_CASE("pose graph: gauge, fixed nodes, degenerate input", "[loop]") {
  PoseGraph g;
  CHECK(g.optimize().status == PoseGraph::Status::kNothingToDo);
  g.add_node(SE3d::Identity());
  SE3d T = SE3d::Identity();
  T.translation() = Vec3d(1, 0, 0);
  g.add_node(T);
  CHECK_THROWS_AS(g.add_edge(0, 5, T, Mat6d::Identity()), InvariantError);
  CHECK_THROWS_AS(g.add_edge(1, 1, T, Mat6d::Identity()), InvariantError);
  SE3d Z = SE3d::Identity();
  Z.translation() = Vec3d(2, 0, 0);
  g.add_edge(0, 1, Z, Mat6d::Identity());
  // No node fixed: node 0 becomes the gauge.
  const auto r = g.optimize();
  CHECK(r.converged());
  CHECK(g.is_fixed(0));
  CHECK(g.pose(0).isApprox(SE3d::Identity()));
  CHECK((g.pose(1).translation() - Vec3d(2, 0, 0)).norm() < 1e-9);
  // Fixing node 1 instead holds it, and node 0 moves.
  g.fix(0, false);
  g.fix(1);
  g.set_pose(1, T);
  CHECK(g.optimize().converged());
  CHECK((g.pose(0).translation() - Vec3d(-1, 0, 0)).norm() < 1e-9);
}
