// SPDX-License-Identifier: MIT
#pragma once
/// Planes: the correspondence every map policy returns, and a PCA plane fit from moments.
#include <fastlo/core/types.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

namespace fastlo {

/// A plane n . x + d = 0 in world coordinates (|n| = 1), as returned by a map's match().
/// The signed point-to-plane residual of a world point q is n . q + d.
struct PlaneMatch {
  Vec3d normal = Vec3d::UnitZ();
  double offset = 0.0;
  /// Planarity in [0, 1]: 1 for a perfect plane. Solvers may weight by it.
  double quality = 1.0;
  /// false: a weak plane, the best fit of a neighbourhood that failed the map's planarity test
  /// (vegetation, rough ground, a sparse far ring); its quality is reduced by its thickness. The
  /// solver uses it with that weight but keeps it out of the degeneracy test and the adaptive
  /// gate, so a weak plane never makes a degenerate direction look constrained.
  bool planar = true;
  double residual(const Vec3d& q) const { return normal.dot(q) + offset; }
};

/// Sufficient statistics of the points of one voxel, relative to an anchor point (the voxel's
/// first point), in float: n, sum of (p - anchor) and the upper triangle of the sum of
/// (p - anchor)(p - anchor)^T (xx, xy, xz, yy, yz, zz). Relative moments are small, so float
/// keeps full precision, and a rigid transform moves them exactly: the anchor by T, the sums by
/// R (see rotate()).
struct VoxelMoments {
  Eigen::Vector3f anchor = Eigen::Vector3f::Zero();
  float n = 0.0f;
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  float xx[6] = {0, 0, 0, 0, 0, 0};

  void add(const Eigen::Vector3f& p) {
    const Eigen::Vector3f d = p - anchor;
    n += 1.0f;
    sum += d;
    xx[0] += d.x() * d.x();
    xx[1] += d.x() * d.y();
    xx[2] += d.x() * d.z();
    xx[3] += d.y() * d.y();
    xx[4] += d.y() * d.z();
    xx[5] += d.z() * d.z();
  }
  Eigen::Matrix3f outer() const {
    Eigen::Matrix3f m;
    m << xx[0], xx[1], xx[2], xx[1], xx[3], xx[4], xx[2], xx[4], xx[5];
    return m;
  }
  /// Apply p -> R p + t to every point the moments describe.
  void transform(const Eigen::Matrix3f& R, const Eigen::Vector3f& t) {
    anchor = R * anchor + t;
    sum = R * sum;
    const Eigen::Matrix3f o = R * outer() * R.transpose();
    xx[0] = o(0, 0);
    xx[1] = o(0, 1);
    xx[2] = o(0, 2);
    xx[3] = o(1, 1);
    xx[4] = o(1, 2);
    xx[5] = o(2, 2);
  }
};

/// Result of a PCA plane fit; eigenvalues ascending (l0 <= l1 <= l2) of the covariance.
struct PlaneFit {
  Vec3d centroid = Vec3d::Zero();
  Vec3d normal = Vec3d::UnitZ();
  Vec3d eigenvalues = Vec3d::Zero();
  bool valid = false;
  /// Planarity in [0, 1] from the eigenvalues, (l1 - l0) / l2 (Surfel-LIO's test, ascending
  /// order); 0 for lines or isotropic blobs.
  double planarity() const {
    return eigenvalues[2] > 0.0 ? (eigenvalues[1] - eigenvalues[0]) / eigenvalues[2] : 0.0;
  }
  /// Thickness: standard deviation along the normal.
  double thickness() const { return std::sqrt(std::max(0.0, eigenvalues[0])); }
  /// min(1, (max_thickness / thickness)^2): the down-weighting of a weak plane (one thicker
  /// than a map's planarity test allows) by its variance along the normal.
  double thickness_weight(double max_thickness) const {
    const double t2 = max_thickness * max_thickness;
    return eigenvalues[0] > t2 ? t2 / eigenvalues[0] : 1.0;
  }
};

namespace detail {

/// Eigenvalues (ascending, `values`) of the symmetric 3x3 matrix with upper triangle a00 a01
/// a02 a11 a12 a22, and a unit eigenvector `v0` of the smallest, in closed form: the
/// eigenvalues from the trigonometric solution of the characteristic cubic (one acos, one
/// sincos), the eigenvector as the longest cross product of two rows of A - l0 I. About 2.5x
/// faster than Eigen's computeDirect, which also builds the other two eigenvectors; a plane fit
/// needs only the normal. False (outputs unspecified) when the cross product is not
/// well determined: l1 - l0 below ~1e-8 of l2 - l0 (a line or an isotropic blob), a zero
/// matrix, or non-finite input; the caller then falls back to Eigen.
inline bool symmetric_eigen3_smallest(double a00, double a01, double a02, double a11,
                                      double a12, double a22, Vec3d& values, Vec3d& v0) {
  const double m = (a00 + a11 + a22) / 3.0;
  const double b00 = a00 - m, b11 = a11 - m, b22 = a22 - m;
  const double p2 = (b00 * b00 + b11 * b11 + b22 * b22 +
                     2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0;
  if (!(p2 > 0.0) || !std::isfinite(p2)) return false;
  const double p = std::sqrt(p2);
  // det(A - m I) / 2, over p^3: cos(3 phi) of the cubic's trigonometric solution.
  const double det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) +
                     a02 * (a01 * a12 - b11 * a02);
  const double r = std::clamp(det / (2.0 * p2 * p), -1.0, 1.0);
  const double phi = std::acos(r) / 3.0;  // in [0, pi / 3]
  const double c = std::cos(phi), s = std::sin(phi);
  constexpr double kSqrt3 = 1.7320508075688772;
  const double l2 = m + 2.0 * p * c;
  const double l0 = m - p * (c + kSqrt3 * s);
  const double l1 = m - p * (c - kSqrt3 * s);
  // Rows of A - l0 I; the normal is orthogonal to all three.
  const Vec3d r0(a00 - l0, a01, a02), r1(a01, a11 - l0, a12), r2(a02, a12, a22 - l0);
  const Vec3d c01 = r0.cross(r1), c02 = r0.cross(r2), c12 = r1.cross(r2);
  const double n01 = c01.squaredNorm(), n02 = c02.squaredNorm(), n12 = c12.squaredNorm();
  Vec3d best = c01;
  double best2 = n01;
  if (n02 > best2) {
    best = c02;
    best2 = n02;
  }
  if (n12 > best2) {
    best = c12;
    best2 = n12;
  }
  // |best| ~ (l1 - l0)(l2 - l0): below 1e-8 (l2 - l0)^2 the rows' rounding decides its direction.
  const double spread2 = (l2 - l0) * (l2 - l0);
  if (!(best2 > 1e-16 * spread2 * spread2)) return false;
  v0 = best / std::sqrt(best2);
  values = Vec3d(l0, l1, l2);
  return true;
}

}  // namespace detail

/// Fit a plane to n points given their sum and sum of outer products (numerically safe for map
/// coordinates when the caller keeps moments relative to a nearby origin).
inline PlaneFit fit_plane_from_moments(double n, const Vec3d& sum, const Mat3d& sum_outer) {
  PlaneFit f;
  if (n < 3.0) return f;
  const double inv_n = 1.0 / n;
  f.centroid = sum * inv_n;
  const Vec3d& c = f.centroid;
  // Covariance, upper triangle; the off-diagonal terms averaged in case sum_outer is not
  // exactly symmetric.
  const double a00 = sum_outer(0, 0) * inv_n - c.x() * c.x();
  const double a11 = sum_outer(1, 1) * inv_n - c.y() * c.y();
  const double a22 = sum_outer(2, 2) * inv_n - c.z() * c.z();
  const double a01 = 0.5 * (sum_outer(0, 1) + sum_outer(1, 0)) * inv_n - c.x() * c.y();
  const double a02 = 0.5 * (sum_outer(0, 2) + sum_outer(2, 0)) * inv_n - c.x() * c.z();
  const double a12 = 0.5 * (sum_outer(1, 2) + sum_outer(2, 1)) * inv_n - c.y() * c.z();
  Vec3d values;
  if (!detail::symmetric_eigen3_smallest(a00, a01, a02, a11, a12, a22, values, f.normal)) {
    Mat3d cov;
    cov << a00, a01, a02, a01, a11, a12, a02, a12, a22;
    Eigen::SelfAdjointEigenSolver<Mat3d> es;
    es.computeDirect(cov);
    values = es.eigenvalues();
    f.normal = es.eigenvectors().col(0).normalized();
  }
  f.eigenvalues = values.cwiseMax(0.0);
  f.valid = std::isfinite(f.normal.x()) && f.eigenvalues[2] > 0.0;
  return f;
}

}  // namespace fastlo
