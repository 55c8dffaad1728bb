// SPDX-License-Identifier: MIT
// The closed-form 3x3 eigen solver behind fit_plane_from_moments, against a long-double
// reference (Eigen's iterative solver on the same matrix) and against Eigen's own closed form
// (computeDirect), which it replaced: no less accurate where it answers, and it declines the
// matrices whose smallest eigenvector it cannot determine. Also the frame pass's moment sums
// (detail::MomentSum) against VoxelMoments::add.
#include <fastlo/core/plane.hpp>
#include <fastlo/detail/moment_sum.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace {

using fastlo::Mat3d;
using fastlo::Vec3d;
using Mat3l = Eigen::Matrix<long double, 3, 3>;

bool solve(const Mat3d& a, Vec3d& values, Vec3d& v0) {
  return fastlo::detail::symmetric_eigen3_smallest(a(0, 0), a(0, 1), a(0, 2), a(1, 1), a(1, 2),
                                                   a(2, 2), values, v0);
}

/// R diag(l) R^T for a random rotation R.
Mat3d rotated(const Vec3d& l, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  const Mat3d r = q.normalized().toRotationMatrix();
  const Mat3d a = r * l.asDiagonal() * r.transpose();
  return 0.5 * (a + a.transpose());
}

struct Errors {
  double values = 0.0;  // max |l - l_ref| / max |l_ref|
  double normal = 0.0;  // max |v x v_ref| * (l1 - l0) / max |l_ref|: the angle, scaled by the gap
  int declined = 0;
};

}  // namespace

TEST_CASE("symmetric_eigen3_smallest against a long-double reference and computeDirect",
          "[plane]") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  struct Kind {
    std::string name;
    double value_tol;  // bound on Errors::values
  };
  // A disc (l1 == l2) is a double root: there the cubic's solution loses half the digits of
  // l1 and l2 (computeDirect too; measured 8.6e-9 against 6.9e-9), but not of l0 or the normal.
  const std::vector<Kind> kinds = {
      {"plane", 1e-11}, {"strip", 1e-11}, {"disc", 1e-7}, {"general", 1e-11}};
  for (std::size_t k = 0; k < kinds.size(); ++k) {
    Errors mine, direct;
    for (int i = 0; i < 4000; ++i) {
      Vec3d l;
      if (k == 0) l = Vec3d(std::pow(10.0, -8.0 * u(rng)), 0.01 + u(rng), 0.5 + u(rng));
      if (k == 1) l = Vec3d(1e-7 * u(rng), 1e-4 * (1.0 + u(rng)), 1.0);
      if (k == 2) l = Vec3d(1e-4 * u(rng), 1.0, 1.0);
      if (k == 3) l = Vec3d(u(rng), u(rng), u(rng));
      l *= std::pow(10.0, 4.0 * u(rng) - 2.0);  // 1e-2 .. 1e2
      const Mat3d a = rotated(l, rng);
      const Eigen::SelfAdjointEigenSolver<Mat3l> ref(a.cast<long double>());
      const Vec3d lr = ref.eigenvalues().cast<double>();
      const Vec3d vr = ref.eigenvectors().col(0).cast<double>().normalized();
      const double scale = lr.cwiseAbs().maxCoeff();
      const double gap = (lr[1] - lr[0]) / scale;

      Vec3d lm, vm;
      if (!solve(a, lm, vm)) {
        ++mine.declined;
        continue;
      }
      CHECK(std::abs(vm.norm() - 1.0) < 1e-14);
      CHECK(lm[0] <= lm[1]);
      CHECK(lm[1] <= lm[2]);
      mine.values = std::max(mine.values, (lm - lr).cwiseAbs().maxCoeff() / scale);
      mine.normal = std::max(mine.normal, vm.cross(vr).norm() * gap);

      Eigen::SelfAdjointEigenSolver<Mat3d> d;
      d.computeDirect(a);
      direct.values = std::max(direct.values, (d.eigenvalues() - lr).cwiseAbs().maxCoeff() / scale);
      direct.normal = std::max(
          direct.normal, d.eigenvectors().col(0).normalized().cross(vr).norm() * gap);
    }
    INFO(kinds[k].name << ": eigenvalues " << mine.values << " (computeDirect " << direct.values
                       << "), normal x gap " << mine.normal << " (computeDirect "
                       << direct.normal << ")");
    CHECK(mine.declined == 0);  // every smallest eigenvalue here is well separated
    CHECK(mine.values < kinds[k].value_tol);
    // Normal angle ~ 1e-16 |A| / (l1 - l0) for both methods. Measured worst of 4,000: within
    // 1.3x of computeDirect's on planes, strips and discs, 5.6x (4.8e-14) on general matrices.
    CHECK(mine.normal < 1e-12);
    CHECK(mine.normal < 10.0 * direct.normal + 1e-15);
  }
}

TEST_CASE("symmetric_eigen3_smallest on exact and undetermined matrices", "[plane]") {
  Vec3d l, v;
  SECTION("distinct diagonal: exact values, the axis of the smallest") {
    Mat3d a = Vec3d(3.0, 1.0, 2.0).asDiagonal();
    REQUIRE(solve(a, l, v));
    CHECK(l.isApprox(Vec3d(1.0, 2.0, 3.0), 1e-15));
    CHECK(std::abs(std::abs(v.y()) - 1.0) < 1e-15);
  }
  SECTION("a double smallest eigenvalue (a line's covariance) is declined") {
    CHECK_FALSE(solve(Vec3d(1.0, 1.0, 2.0).asDiagonal().toDenseMatrix(), l, v));
    std::mt19937_64 rng(3);
    CHECK_FALSE(solve(rotated(Vec3d(0.0, 0.0, 1.0), rng), l, v));
  }
  SECTION("zero, isotropic and non-finite matrices are declined") {
    CHECK_FALSE(solve(Mat3d::Zero(), l, v));
    CHECK_FALSE(solve(Mat3d::Identity() * 2.0, l, v));
    Mat3d a = Vec3d(3.0, 1.0, 2.0).asDiagonal();
    a(0, 1) = a(1, 0) = std::numeric_limits<double>::quiet_NaN();
    CHECK_FALSE(solve(a, l, v));
    a(0, 1) = a(1, 0) = std::numeric_limits<double>::infinity();
    CHECK_FALSE(solve(a, l, v));
  }
}

TEST_CASE("fit_plane_from_moments: planes, lines and single points", "[plane]") {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  auto moments = [](const std::vector<Vec3d>& pts, double& n, Vec3d& sum, Mat3d& outer) {
    n = static_cast<double>(pts.size());
    sum.setZero();
    outer.setZero();
    for (const Vec3d& p : pts) {
      sum += p;
      outer += p * p.transpose();
    }
  };
  double n;
  Vec3d sum;
  Mat3d outer;
  SECTION("a noisy tilted plane") {
    const Vec3d normal = Vec3d(0.3, -0.2, 0.93).normalized();
    const Vec3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
    std::vector<Vec3d> pts;
    for (int i = 0; i < 200; ++i)
      pts.push_back(Vec3d(0.2, 0.4, -0.1) + 0.5 * g(rng) * e1 + 0.3 * g(rng) * e2 +
                    0.01 * g(rng) * normal);
    moments(pts, n, sum, outer);
    const fastlo::PlaneFit f = fastlo::fit_plane_from_moments(n, sum, outer);
    REQUIRE(f.valid);
    // The same covariance through Eigen's iterative solver.
    const Vec3d c = sum / n;
    const Mat3d cov = outer / n - c * c.transpose();
    const Eigen::SelfAdjointEigenSolver<Mat3d> ref(cov);
    CHECK(f.normal.cross(ref.eigenvectors().col(0)).norm() < 1e-12);
    CHECK((f.eigenvalues - ref.eigenvalues()).cwiseAbs().maxCoeff() < 1e-14);
    CHECK((f.centroid - c).norm() < 1e-15);
    CHECK(f.normal.cross(normal).norm() < 0.01);  // the sampled plane, within the noise
    CHECK(f.thickness() == Approx(0.01).epsilon(0.2));
  }
  SECTION("collinear points: Eigen's fallback gives a unit normal across the line") {
    const Vec3d dir = Vec3d(1.0, 2.0, -0.5).normalized();
    std::vector<Vec3d> pts;
    for (int i = 0; i < 20; ++i) pts.push_back(Vec3d(5.0, -3.0, 1.0) + 0.1 * i * dir);
    moments(pts, n, sum, outer);
    const fastlo::PlaneFit f = fastlo::fit_plane_from_moments(n, sum, outer);
    CHECK(f.valid);
    CHECK(std::abs(f.normal.norm() - 1.0) < 1e-12);
    CHECK(std::abs(f.normal.dot(dir)) < 1e-6);
    CHECK(f.planarity() < 1e-6);
  }
  SECTION("one point repeated, or fewer than three: no plane") {
    // Four copies of a point with exact binary coordinates: the covariance is exactly zero.
    moments(std::vector<Vec3d>(4, Vec3d(0.5, 0.25, -1.0)), n, sum, outer);
    CHECK_FALSE(fastlo::fit_plane_from_moments(n, sum, outer).valid);
    moments({Vec3d(0.0, 0.0, 0.0), Vec3d(1.0, 0.0, 0.0)}, n, sum, outer);
    CHECK_FALSE(fastlo::fit_plane_from_moments(n, sum, outer).valid);
  }
}

TEST_CASE("PlaneFitBatch gives fit_plane_from_moments' results bit for bit", "[plane]") {
  // The batch runs the fit's steps as loops over its fits; the steps are the single fit's own,
  // their products fused explicitly, so the bits cannot depend on the context the compiler
  // inlines them into. Planes, lines (Eigen's fallback), blobs, n < 3 and zero covariance.
  std::mt19937_64 rng(21);
  std::normal_distribution<double> g(0.0, 1.0);
  struct In {
    double n;
    Vec3d sum;
    Mat3d outer;
  };
  std::vector<In> in;
  for (int i = 0; i < 600; ++i) {
    const Mat3d r = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().matrix();
    const Vec3d scale = i % 5 == 0   ? Vec3d(0.5, 0.0, 0.0)     // a line
                        : i % 5 == 1 ? Vec3d(0.3, 0.3, 0.3)     // a blob
                                     : Vec3d(0.5, 0.3, 0.02);  // a plane
    In q{0.0, Vec3d::Zero(), Mat3d::Zero()};
    const int count = i % 17 == 0 ? 2 : 3 + i % 40;
    for (int k = 0; k < count; ++k) {
      const Vec3d x = r * Vec3d(scale.x() * g(rng), scale.y() * g(rng), scale.z() * g(rng)) +
                      Vec3d(1.5 * i, -0.5, 2.0);
      q.n += 1.0;
      q.sum += x;
      q.outer += x * x.transpose();
    }
    in.push_back(q);
  }
  // Four copies of one point with exact binary coordinates: zero covariance.
  const Vec3d p0(0.5, 0.25, -1.0);
  in.push_back(In{4.0, 4.0 * p0, 4.0 * p0 * p0.transpose()});
  fastlo::PlaneFitBatch batch;
  std::vector<fastlo::PlaneFit> fits;
  for (int round = 0; round < 2; ++round) {  // a reused batch starts empty
    batch.clear();
    for (const In& q : in) batch.add(q.n, q.sum, q.outer);
    REQUIRE(batch.size() == in.size());
    batch.solve(fits);
    REQUIRE(fits.size() == in.size());
    std::size_t differ = 0, valid = 0;
    for (std::size_t i = 0; i < in.size(); ++i) {
      const fastlo::PlaneFit f = fastlo::fit_plane_from_moments(in[i].n, in[i].sum, in[i].outer);
      differ += std::memcmp(f.normal.data(), fits[i].normal.data(), sizeof(Vec3d)) != 0 ||
                std::memcmp(f.eigenvalues.data(), fits[i].eigenvalues.data(), sizeof(Vec3d)) != 0 ||
                std::memcmp(f.centroid.data(), fits[i].centroid.data(), sizeof(Vec3d)) != 0 ||
                f.valid != fits[i].valid;
      valid += f.valid;
    }
    CHECK(differ == 0);
    CHECK(valid > 400);
    CHECK(valid < in.size());  // the n < 3 and zero-covariance ones
  }
}

TEST_CASE("MomentSum sums a run of points as VoxelMoments::add does", "[plane]") {
  std::mt19937_64 rng(11);
  auto add_all = [](fastlo::VoxelMoments m, const std::vector<Eigen::Vector3f>& pts,
                    fastlo::VoxelMoments& by_add, fastlo::VoxelMoments& by_sum) {
    by_add = m;
    for (const Eigen::Vector3f& p : pts) by_add.add(p);
    fastlo::detail::MomentSum s(m);
    for (const Eigen::Vector3f& p : pts) s.add(p.x(), p.y(), p.z());
    CHECK(s.count() == by_add.n);
    s.store(by_sum);
  };
  // Moments already holding points, then a run added to them.
  fastlo::VoxelMoments start;
  start.anchor = Eigen::Vector3f(12.5f, -3.25f, 0.75f);
  start.n = 3.0f;
  start.sum = Eigen::Vector3f(0.25f, -0.5f, 0.125f);
  for (int k = 0; k < 6; ++k) start.xx[k] = 0.0625f * static_cast<float>(k + 1);
  fastlo::VoxelMoments by_add, by_sum;
  SECTION("points on a 1/16 m grid: every sum and product is exact, so the bits agree") {
    std::uniform_int_distribution<int> cell(-8, 8);
    std::vector<Eigen::Vector3f> pts;
    for (int i = 0; i < 37; ++i)
      pts.push_back(start.anchor + Eigen::Vector3f(static_cast<float>(cell(rng)),
                                                   static_cast<float>(cell(rng)),
                                                   static_cast<float>(cell(rng))) /
                                       16.0f);
    add_all(start, pts, by_add, by_sum);
    CHECK(by_sum.n == 40.0f);
    CHECK(by_sum.anchor == start.anchor);
    CHECK(by_sum.sum == by_add.sum);
    for (int k = 0; k < 6; ++k) CHECK(by_sum.xx[k] == by_add.xx[k]);
  }
  SECTION("random points: the same moments to float rounding, against a double reference") {
    std::normal_distribution<float> g(0.0f, 0.2f);
    std::vector<Eigen::Vector3f> pts;
    for (int i = 0; i < 50; ++i)
      pts.push_back(start.anchor + Eigen::Vector3f(g(rng), g(rng), 0.1f * g(rng)));
    add_all(start, pts, by_add, by_sum);
    Eigen::Vector3d sum = start.sum.cast<double>();
    double xx[6];
    for (int k = 0; k < 6; ++k) xx[k] = start.xx[k];
    constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
    for (const Eigen::Vector3f& p : pts) {
      const Eigen::Vector3d d = (p - start.anchor).cast<double>();
      sum += d;
      for (int k = 0; k < 6; ++k) xx[k] += d[kRow[k]] * d[kCol[k]];
    }
    CHECK(by_sum.n == 53.0f);
    CHECK((by_sum.sum.cast<double>() - sum).norm() < 1e-5);
    CHECK((by_add.sum.cast<double>() - sum).norm() < 1e-5);
    for (int k = 0; k < 6; ++k) {
      CHECK(std::abs(by_sum.xx[k] - xx[k]) < 1e-5);
      CHECK(std::abs(by_sum.xx[k] - by_add.xx[k]) < 1e-5);
    }
  }
}

namespace {

/// transform_moments' arithmetic spelled out with std::fma: every dot product is
/// fma(a0, b0, fma(a2, b2, a1 * b1)), whatever the compiler contracts.
[[maybe_unused]] fastlo::VoxelMoments fma_transform(const fastlo::VoxelMoments& m,
                                                   const Eigen::Matrix3f& R,
                                                   const Eigen::Vector3f& t) {
  auto dot3 = [](float a0, float a1, float a2, float b0, float b1, float b2) {
    const float p1 = a1 * b1;
    return std::fma(a0, b0, std::fma(a2, b2, p1));
  };
  const Eigen::Matrix3f S = m.outer();
  fastlo::VoxelMoments out = m;
  Eigen::Matrix3f T, O;
  for (int i = 0; i < 3; ++i) {
    const float a = dot3(R(i, 0), R(i, 1), R(i, 2), m.anchor[0], m.anchor[1], m.anchor[2]);
    out.anchor[i] = a + t[i];
    out.sum[i] = dot3(R(i, 0), R(i, 1), R(i, 2), m.sum[0], m.sum[1], m.sum[2]);
    for (int j = 0; j < 3; ++j) T(i, j) = dot3(R(i, 0), R(i, 1), R(i, 2), S(0, j), S(1, j), S(2, j));
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) O(i, j) = dot3(T(i, 0), T(i, 1), T(i, 2), R(j, 0), R(j, 1), R(j, 2));
  out.xx[0] = O(0, 0);
  out.xx[1] = O(0, 1);
  out.xx[2] = O(0, 2);
  out.xx[3] = O(1, 1);
  out.xx[4] = O(1, 2);
  out.xx[5] = O(2, 2);
  return out;
}

bool same_bits(const fastlo::VoxelMoments& a, const fastlo::VoxelMoments& b) {
  auto eq = [](float x, float y) { return std::memcmp(&x, &y, sizeof x) == 0; };
  bool same = eq(a.n, b.n);
  for (int k = 0; k < 3; ++k) same = same && eq(a.anchor[k], b.anchor[k]) && eq(a.sum[k], b.sum[k]);
  for (int k = 0; k < 6; ++k) same = same && eq(a.xx[k], b.xx[k]);
  return same;
}

}  // namespace

TEST_CASE("transform_moments moves moments as VoxelMoments::transform does", "[plane]") {
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  auto random_moments = [&](float grid) {
    fastlo::VoxelMoments m;
    auto q = [&](float v) { return grid > 0.0f ? std::round(v / grid) * grid : v; };
    m.anchor = Eigen::Vector3f(q(80.0f * u(rng)), q(80.0f * u(rng)), q(5.0f * u(rng)));
    m.n = 1.0f;  // the anchor
    for (int i = 0; i < 19; ++i)
      m.add(m.anchor + Eigen::Vector3f(q(0.25f * u(rng)), q(0.25f * u(rng)), q(0.05f * u(rng))));
    return m;
  };
  SECTION("a signed axis permutation and a 1/64 m grid: every step exact, the same bits") {
    Eigen::Matrix3f R;
    R << 0, -1, 0, 0, 0, 1, -1, 0, 0;  // det = +1
    const Eigen::Vector3f t(3.5f, -12.25f, 0.125f);
    std::vector<fastlo::VoxelMoments> a, b;
    for (int i = 0; i < 200; ++i) a.push_back(random_moments(1.0f / 64.0f));
    b = a;
    fastlo::detail::transform_moments(a.data(), a.size(), R, t);
    for (fastlo::VoxelMoments& m : b) m.transform(R, t);
    for (std::size_t i = 0; i < a.size(); ++i) REQUIRE(same_bits(a[i], b[i]));
  }
  // transform() itself gives these bits only where the compiler happens to fuse its products
  // the same way (GCC's release builds of the library: the poses are byte-identical), which
  // depends on flags and inlining, so it is not compared here.
  SECTION("random rotations: within float rounding of a double reference, and the same bits "
          "as the std::fma spelling") {
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::Quaternionf qr(u(rng), u(rng), u(rng), u(rng));
      const Eigen::Matrix3f R = qr.normalized().toRotationMatrix();
      const Eigen::Vector3f t(50.0f * u(rng), 50.0f * u(rng), 2.0f * u(rng));
      std::vector<fastlo::VoxelMoments> a, b;
      for (int i = 0; i < 40; ++i) a.push_back(random_moments(0.0f));
      const std::vector<fastlo::VoxelMoments> orig = a;
      b = a;
      fastlo::detail::transform_moments(a.data(), a.size(), R, t);
      for (fastlo::VoxelMoments& m : b) m.transform(R, t);
      const Eigen::Matrix3d Rd = R.cast<double>();
      for (std::size_t i = 0; i < a.size(); ++i) {
#ifdef FASTLO_MOMENT_SUM_AVX2
        REQUIRE(same_bits(a[i], fma_transform(orig[i], R, t)));
#endif
        const Eigen::Vector3d anchor = Rd * orig[i].anchor.cast<double>() + t.cast<double>();
        const Eigen::Vector3d sum = Rd * orig[i].sum.cast<double>();
        const Eigen::Matrix3d xx = Rd * orig[i].outer().cast<double>() * Rd.transpose();
        REQUIRE(a[i].n == 20.0f);
        REQUIRE((a[i].anchor.cast<double>() - anchor).norm() < 1e-4);
        REQUIRE((a[i].sum.cast<double>() - sum).norm() < 1e-5);
        REQUIRE((a[i].outer().cast<double>() - xx).norm() < 1e-5);
        // transform(), the scalar path, to the same tolerance.
        REQUIRE((b[i].anchor.cast<double>() - anchor).norm() < 1e-4);
        REQUIRE((b[i].outer().cast<double>() - xx).norm() < 1e-5);
      }
    }
  }
}
