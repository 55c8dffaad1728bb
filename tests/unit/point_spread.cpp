// SPDX-License-Identifier: MIT
// A source point with its spread (PointSpread) registers as all the points it stands for.
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/l2.hpp>
#include <fastlo/registration/point_to_plane.hpp>

#include <catch2/catch.hpp>

#include <random>
#include <vector>

using namespace fastlo;

namespace {

// Three planes of a room corner: the floor z = 0 and the walls x = 6 and y = 6. match()
// answers with the nearest, so a cluster of points far from the edges matches one plane
// whether it is asked point by point or at its mean.
struct CornerMap {
  struct Config {};
  bool empty() const { return false; }
  void insert(const Cloud&, const Vec3d&) {}
  bool match(const Vec3f& qf, PlaneMatch& out) const {
    const Vec3d q = qf.cast<double>();
    const double d[3] = {std::abs(q.z()), std::abs(q.x() - 6.0), std::abs(q.y() - 6.0)};
    int k = 0;
    for (int j = 1; j < 3; ++j)
      if (d[j] < d[k]) k = j;
    out = PlaneMatch{};
    out.normal = k == 0 ? Vec3d::UnitZ() : (k == 1 ? Vec3d::UnitX() : Vec3d::UnitY());
    out.offset = k == 0 ? 0.0 : -6.0;
    return true;
  }
};

// A kernel with an update hook, so that align() takes its two-pass path (stored Jacobians and
// spread rows, IRLS re-weighting); the weight is Huber's at a fixed 0.1 m.
struct HuberWithHook {
  double weight(double r) const { return kernel::Huber{}.weight(r); }
  void update(const double*, std::size_t, int) {}
};

struct Clusters {
  Cloud points;                    // every point (sensor frame)
  Cloud means;                     // one a cluster
  std::vector<PointSpread> spread;  // the square root of each cluster's covariance
};

// Clusters of 12 points, 0.3 m across, on the three planes (2 cm off them at most), as a
// sensor at T_true^-1 sees them.
Clusters make_clusters(const SE3d& T_true) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.15, 0.15), off(-0.02, 0.02);
  Clusters c;
  const SE3d to_sensor = se3::inverse(T_true);
  auto cluster = [&](const Vec3d& centre, int axis) {
    std::vector<Vec3d> pts;
    for (int k = 0; k < 12; ++k) {
      Vec3d p = centre + Vec3d(u(rng), u(rng), u(rng));
      p[axis] = centre[axis] + off(rng);
      pts.push_back(to_sensor * p);
    }
    Vec3d mean = Vec3d::Zero();
    for (const Vec3d& p : pts) mean += p / 12.0;
    Mat3d C = Mat3d::Zero();
    for (const Vec3d& p : pts) C += (p - mean) * (p - mean).transpose() / 12.0;
    for (const Vec3d& p : pts) c.points.push_back(p.cast<float>());
    c.means.push_back(mean.cast<float>());
    c.spread.push_back(Eigen::LLT<Mat3d>(C).matrixL().toDenseMatrix().cast<float>());
  };
  for (double a = 1.0; a <= 4.5; a += 0.7)
    for (double b = 1.0; b <= 4.5; b += 0.7) {
      cluster(Vec3d(a, b, 0.0), 2);
      cluster(Vec3d(6.0, a, b), 0);
      cluster(Vec3d(a, 6.0, b), 1);
    }
  return c;
}

template <class Kernel>
void check_same_as_every_point() {
  SE3d T_true = SE3d::Identity();
  T_true.linear() = Eigen::AngleAxisd(0.03, Vec3d(0.2, 0.3, 1.0).normalized()).toRotationMatrix();
  T_true.translation() = Vec3d(0.12, -0.08, 0.05);
  const Clusters c = make_clusters(T_true);
  const CornerMap map;
  RegistrationConfig cfg;
  cfg.gate_sigmas = 0.0;  // a fixed gate: the two runs see different residual sets
  cfg.max_correspondence_distance = 1.0;
  cfg.graduated = false;
  cfg.max_iterations = 60;  // run to a tight convergence, so the two runs stop together
  cfg.translation_tolerance = 1e-10;
  cfg.rotation_tolerance = 1e-10;
  PointToPlaneIcp<> icp(cfg);
  Kernel k1, k2;
  const RegistrationResult all = icp.align(c.points, map, k1, SE3d::Identity());
  const RegistrationResult means =
      icp.align(c.means, map, k2, SE3d::Identity(), PointToPlaneIcp<>::Caches::kFresh, &c.spread);
  REQUIRE(all.ok());
  REQUIRE(means.ok());
  // The clusters are not exactly on the planes, so neither lands exactly on T_true; but the
  // means with their spread must land where all the points do.
  CHECK((means.pose.translation() - all.pose.translation()).norm() < 1e-6);
  CHECK(se3::angle(se3::inverse(all.pose) * means.pose) < 1e-7);
  // And the means alone (no spread) must not: the spread carries information.
  Kernel k3;
  const RegistrationResult alone = icp.align(c.means, map, k3, SE3d::Identity());
  REQUIRE(alone.ok());
  CHECK(se3::angle(se3::inverse(all.pose) * alone.pose) > 1e-5);
}

}  // namespace

TEST_CASE("a mean with its spread registers as all its points (L2)", "[registration][spread]") {
  check_same_as_every_point<kernel::L2>();
}

TEST_CASE("a mean with its spread registers as all its points (Huber)", "[registration][spread]") {
  // Huber's weight is the mean's, not each point's: equal while every residual lies within its
  // threshold, which 2 cm offsets and a converged pose do.
  check_same_as_every_point<kernel::Huber>();
}

TEST_CASE("a mean with its spread registers as all its points (two-pass kernel)",
          "[registration][spread]") {
  check_same_as_every_point<HuberWithHook>();
}

TEST_CASE("a spread that does not match the source is refused", "[registration][spread]") {
  const CornerMap map;
  PointToPlaneIcp<> icp;
  kernel::L2 k;
  const Cloud src(5, Vec3f(1.0f, 1.0f, 0.0f));
  const std::vector<PointSpread> spread(4, PointSpread::Zero());
  CHECK_THROWS_WITH(
      icp.align(src, map, k, SE3d::Identity(), PointToPlaneIcp<>::Caches::kFresh, &spread),
      Catch::Contains("one PointSpread per source point"));
}
