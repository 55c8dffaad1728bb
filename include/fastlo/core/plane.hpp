// SPDX-License-Identifier: MIT
#pragma once
/// Planes: the correspondence every map policy returns, and a PCA plane fit from moments.
#include <fastlo/core/types.hpp>

#include <Eigen/Eigenvalues>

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

/// Fit a plane to n points given their sum and sum of outer products (numerically safe for map
/// coordinates when the caller keeps moments relative to a nearby origin).
inline PlaneFit fit_plane_from_moments(double n, const Vec3d& sum, const Mat3d& sum_outer) {
  PlaneFit f;
  if (n < 3.0) return f;
  f.centroid = sum / n;
  Mat3d cov = sum_outer / n - f.centroid * f.centroid.transpose();
  cov = 0.5 * (cov + cov.transpose());
  Eigen::SelfAdjointEigenSolver<Mat3d> es;
  es.computeDirect(cov);
  f.eigenvalues = es.eigenvalues().cwiseMax(0.0);
  f.normal = es.eigenvectors().col(0).normalized();
  f.valid = std::isfinite(f.normal.x()) && f.eigenvalues[2] > 0.0;
  return f;
}

}  // namespace fastlo
