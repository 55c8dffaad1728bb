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
  double residual(const Vec3d& q) const { return normal.dot(q) + offset; }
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
