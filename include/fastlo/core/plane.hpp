// SPDX-License-Identifier: MIT
#pragma once
/// Planes: the correspondence every map policy returns, and a PCA plane fit from moments.
#include <fastlo/core/types.hpp>
#include <fastlo/detail/fma.hpp>
#include <fastlo/detail/reserve.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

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

/// The closed-form eigen solve below in its three steps, so that a batch of fits
/// (PlaneFitBatch) can run each step as a loop of its own: the step between, acos and sincos,
/// is a long chain of dependent instructions, and fits taken one at a time wait on it.
/// EigenCubic holds the first step's results.
struct EigenCubic {
  double m = 0.0, p = 0.0;  // the mean eigenvalue, and sqrt of the deviations' mean square / 6
  double r = 0.0;           // cos(3 phi) of the characteristic cubic's trigonometric solution
  bool ok = false;          // p^2 > 0 and finite (r is 0 otherwise)
};

/// Step 1: the cubic of the symmetric 3x3 matrix with upper triangle a00 a01 a02 a11 a12 a22.
inline EigenCubic eigen3_cubic(double a00, double a01, double a02, double a11, double a12,
                               double a22) {
  EigenCubic e;
  e.m = (a00 + a11 + a22) / 3.0;
  const double b00 = a00 - e.m, b11 = a11 - e.m, b22 = a22 - e.m;
  const double diag = fmadd(b22, b22, fmadd(b11, b11, b00 * b00));
  const double off = fmadd(a12, a12, fmadd(a02, a02, a01 * a01));
  const double p2 = (diag + 2.0 * off) / 6.0;  // 2 off is exact: nothing to fuse
  if (!(p2 > 0.0) || !std::isfinite(p2)) return e;
  e.ok = true;
  e.p = std::sqrt(p2);
  // det(A - m I) / 2, over p^3.
  const double det = fmadd(a02, fmsub2(a01, a12, b11, a02),
                           fmsub2(b00, fmsub2(b11, b22, a12, a12), a01,
                                  fmsub2(a01, b22, a12, a02)));
  e.r = std::clamp(det / (2.0 * p2 * e.p), -1.0, 1.0);
  return e;
}

/// Step 2: (cos phi, sin phi) for phi = acos(r) / 3, in [0, pi / 3].
inline void eigen3_angle(double r, double& c, double& s) {
  const double phi = std::acos(r) / 3.0;
  c = std::cos(phi);
  s = std::sin(phi);
}

/// Step 3: the eigenvalues (ascending) and a unit eigenvector of the smallest, the longest
/// cross product of two rows of A - l0 I. False as symmetric_eigen3_smallest.
inline bool eigen3_finish(double a00, double a01, double a02, double a11, double a12,
                          double a22, const EigenCubic& e, double c, double s, Vec3d& values,
                          Vec3d& v0) {
  if (!e.ok) return false;
  const double m = e.m, p = e.p;
  constexpr double kSqrt3 = 1.7320508075688772;
  const double l2 = fmadd(2.0 * p, c, m);
  const double l0 = fmadd(-p, fmadd(kSqrt3, s, c), m);
  const double l1 = fmadd(-p, fmadd(-kSqrt3, s, c), m);
  // Rows of A - l0 I; the normal is orthogonal to all three.
  const Vec3d r0(a00 - l0, a01, a02), r1(a01, a11 - l0, a12), r2(a02, a12, a22 - l0);
  auto cross = [](const Vec3d& a, const Vec3d& b) {
    return Vec3d(fmsub2(a.y(), b.z(), a.z(), b.y()), fmsub2(a.z(), b.x(), a.x(), b.z()),
                 fmsub2(a.x(), b.y(), a.y(), b.x()));
  };
  auto norm2 = [](const Vec3d& v) {
    return fmadd(v.z(), v.z(), fmadd(v.y(), v.y(), v.x() * v.x()));
  };
  const Vec3d c01 = cross(r0, r1), c02 = cross(r0, r2), c12 = cross(r1, r2);
  const double n01 = norm2(c01), n02 = norm2(c02), n12 = norm2(c12);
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
  const EigenCubic e = eigen3_cubic(a00, a01, a02, a11, a12, a22);
  if (!e.ok) return false;
  double c, s;
  eigen3_angle(e.r, c, s);
  return eigen3_finish(a00, a01, a02, a11, a12, a22, e, c, s, values, v0);
}

/// A plane fit's covariance (upper triangle) and centroid: fit_plane_from_moments' first step.
struct PlaneFitCovariance {
  Vec3d centroid = Vec3d::Zero();
  double a00 = 0.0, a01 = 0.0, a02 = 0.0, a11 = 0.0, a12 = 0.0, a22 = 0.0;
};

inline PlaneFitCovariance plane_fit_covariance(double n, const Vec3d& sum, const Mat3d& sum_outer) {
  PlaneFitCovariance v;
  const double inv_n = 1.0 / n;
  v.centroid = sum * inv_n;
  const Vec3d& c = v.centroid;
  // The off-diagonal terms averaged in case sum_outer is not exactly symmetric.
  v.a00 = fmsub2(sum_outer(0, 0), inv_n, c.x(), c.x());
  v.a11 = fmsub2(sum_outer(1, 1), inv_n, c.y(), c.y());
  v.a22 = fmsub2(sum_outer(2, 2), inv_n, c.z(), c.z());
  v.a01 = fmsub2(0.5 * (sum_outer(0, 1) + sum_outer(1, 0)), inv_n, c.x(), c.y());
  v.a02 = fmsub2(0.5 * (sum_outer(0, 2) + sum_outer(2, 0)), inv_n, c.x(), c.z());
  v.a12 = fmsub2(0.5 * (sum_outer(1, 2) + sum_outer(2, 1)), inv_n, c.y(), c.z());
  return v;
}

/// fit_plane_from_moments' last step, from its covariance and the cubic's angle.
inline PlaneFit plane_fit_finish(const PlaneFitCovariance& v, const EigenCubic& e, double c,
                                 double s) {
  PlaneFit f;
  f.centroid = v.centroid;
  Vec3d values;
  if (!eigen3_finish(v.a00, v.a01, v.a02, v.a11, v.a12, v.a22, e, c, s, values, f.normal)) {
    Mat3d cov;
    cov << v.a00, v.a01, v.a02, v.a01, v.a11, v.a12, v.a02, v.a12, v.a22;
    Eigen::SelfAdjointEigenSolver<Mat3d> es;
    es.computeDirect(cov);
    values = es.eigenvalues();
    f.normal = es.eigenvectors().col(0).normalized();
  }
  f.eigenvalues = values.cwiseMax(0.0);
  f.valid = std::isfinite(f.normal.x()) && f.eigenvalues[2] > 0.0;
  return f;
}

}  // namespace detail

/// Fit a plane to n points given their sum and sum of outer products (numerically safe for map
/// coordinates when the caller keeps moments relative to a nearby origin).
inline PlaneFit fit_plane_from_moments(double n, const Vec3d& sum, const Mat3d& sum_outer) {
  if (n < 3.0) return PlaneFit{};
  const detail::PlaneFitCovariance v = detail::plane_fit_covariance(n, sum, sum_outer);
  const detail::EigenCubic e = detail::eigen3_cubic(v.a00, v.a01, v.a02, v.a11, v.a12, v.a22);
  double c = 0.0, s = 0.0;
  if (e.ok) detail::eigen3_angle(e.r, c, s);
  return detail::plane_fit_finish(v, e, c, s);
}

/// Many fit_plane_from_moments at once, with the same results bit for bit: each step of the
/// fit runs as a loop over the batch, so that the fits' trigonometry (most of a fit's time
/// taken one at a time) overlaps: ~70 -> ~40 ns a fit on this project's machine (4,096 patches,
/// docs/benchmarks.md). Reuse one batch: its buffers are kept.
class PlaneFitBatch {
 public:
  void clear() { items_.clear(); }
  /// Allocate, and touch, room for n fits (detail/reserve.hpp).
  void reserve(std::size_t n) { detail::reserve_touched(items_, n, Item{}); }
  /// Queue the fit of n points with these moments; returns its index in the batch. n < 3
  /// gives the default (invalid) PlaneFit, as fit_plane_from_moments does.
  std::size_t add(double n, const Vec3d& sum, const Mat3d& sum_outer) {
    Item& it = items_.emplace_back();
    it.small = n < 3.0;
    if (!it.small) {
      it.cov = detail::plane_fit_covariance(n, sum, sum_outer);
      const detail::PlaneFitCovariance& v = it.cov;
      it.cubic = detail::eigen3_cubic(v.a00, v.a01, v.a02, v.a11, v.a12, v.a22);
    }
    return items_.size() - 1;
  }
  std::size_t size() const { return items_.size(); }
  /// Finish every queued fit into fits (resized to size()).
  void solve(std::vector<PlaneFit>& fits) {
    for (Item& it : items_)
      if (it.cubic.ok) detail::eigen3_angle(it.cubic.r, it.c, it.s);
    fits.resize(items_.size());
    for (std::size_t i = 0; i < items_.size(); ++i) {
      const Item& it = items_[i];
      fits[i] = it.small ? PlaneFit{} : detail::plane_fit_finish(it.cov, it.cubic, it.c, it.s);
    }
  }

 private:
  struct Item {
    detail::PlaneFitCovariance cov;
    detail::EigenCubic cubic;
    double c = 0.0, s = 0.0;  // cos and sin of the cubic's angle
    bool small = true;        // n < 3
  };
  std::vector<Item> items_;
};

}  // namespace fastlo
