// SPDX-License-Identifier: MIT
#pragma once
/// Point-to-plane ICP: Gauss-Newton on SE(3) with IRLS weights from a robust kernel.
///
/// Parameterisation. A pose T = (R, t) is updated by delta = (rho, phi) as
///   R <- exp(phi^) R,  t <- t + rho,
/// i.e. a rotation about the sensor's own position, not the world origin. The residual of a
/// source point p against its plane (n, d) is r = n . (R p + t) + d, with Jacobian
///   dr / d(rho, phi) = [ n^T, ((R p) x n)^T ],
/// whose rotation part has the sensor range as lever arm: well conditioned anywhere in the
/// world, which the degeneracy test below relies on.
///
/// Each iteration re-finds the correspondences (map.match at the current pose), lets an
/// adaptive kernel see the residuals (kernel::maybe_update), accumulates J^T W J and J^T W r in
/// double, and solves the 6x6 system. Degeneracy (Zhang, Kaess & Singh, ICRA 2016): the
/// information matrix is scaled so that rotation is measured as arc length at the mean range,
/// eigen-decomposed, and directions whose eigenvalue per unit weight is below
/// Config::degeneracy_threshold are removed from the update (solution remapping), so a corridor
/// or an open field does not drift along its unconstrained axes.
///
/// Accumulation runs over fixed chunks of points whose partial sums are added in chunk order, so
/// the result is bit-identical for any Reduction policy and thread count.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/correspondence/concept.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/registration/result.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

namespace fastlo {

struct RegistrationConfig {
  int max_iterations = 15;
  /// Converged when |rho| < translation_tolerance (m) and |phi| < rotation_tolerance (rad).
  double translation_tolerance = 1e-4;
  double rotation_tolerance = 1e-4;
  /// Matches with |r| above the gate are ignored. The first iteration's gate is
  /// max_correspondence_distance (metres); later ones are gate_sigmas robust standard
  /// deviations of the previous residuals, clamped to [min, max]. gate_sigmas = 0 keeps it fixed.
  double max_correspondence_distance = 1.0;
  double min_correspondence_distance = 0.1;
  double gate_sigmas = 3.0;
  /// Fewer matches than this: give up and return the initial guess.
  std::size_t min_matches = 30;
  /// Levenberg-Marquardt (Marquardt) damping: solve (H + lambda diag(H)) delta = -g.
  /// 0 = plain Gauss-Newton.
  double lm_lambda = 0.0;
  /// A scaled eigenvalue below threshold * (sum of weights) marks a degenerate direction.
  double degeneracy_threshold = 2e-3;
  /// Multiply the kernel weight by the plane's quality (planarity).
  bool weight_by_quality = true;
  /// Points per reduction chunk (fixes the summation order).
  std::size_t chunk_size = 512;
};

/// Runs chunks one after another. Parallel policies (registration/reduction_tbb.hpp) have the
/// same interface.
struct SequentialReduction {
  template <class F>
  void for_each_chunk(std::size_t n, F&& f) const {
    for (std::size_t i = 0; i < n; ++i) f(i);
  }
};

namespace detail {
/// Upper triangle of J^T W J (21), J^T W r (6), cost, weight sum, count and lever-arm sum.
struct NormalEquations {
  std::array<double, 21> h{};
  std::array<double, 6> g{};
  double cost = 0.0;
  double wsum = 0.0;
  double range2 = 0.0;
  std::size_t count = 0;

  inline void add(const double* J, double r, double w, double lever2) {
    int k = 0;
    for (int a = 0; a < 6; ++a) {
      const double wa = w * J[a];
      for (int b = a; b < 6; ++b) h[k++] += wa * J[b];
      g[a] += wa * r;
    }
    cost += 0.5 * w * r * r;
    wsum += w;
    range2 += lever2;
    ++count;
  }
  void operator+=(const NormalEquations& o) {
    for (int k = 0; k < 21; ++k) h[k] += o.h[k];
    for (int k = 0; k < 6; ++k) g[k] += o.g[k];
    cost += o.cost;
    wsum += o.wsum;
    range2 += o.range2;
    count += o.count;
  }
  Mat6d hessian() const {
    Mat6d H;
    int k = 0;
    for (int a = 0; a < 6; ++a)
      for (int b = a; b < 6; ++b) {
        H(a, b) = h[k];
        H(b, a) = h[k];
        ++k;
      }
    return H;
  }
  Vec6d gradient() const { return Eigen::Map<const Vec6d>(g.data()); }
};
}  // namespace detail

/// A reusable point-to-plane ICP solver. Keeping one across frames keeps its buffers.
template <class Reduction = SequentialReduction>
class PointToPlaneIcp {
 public:
  explicit PointToPlaneIcp(const RegistrationConfig& cfg = {}, Reduction red = {})
      : cfg_(cfg), red_(red) {}

  const RegistrationConfig& config() const { return cfg_; }
  RegistrationConfig& config() { return cfg_; }

  /// Align source (sensor frame) to map, starting from initial (T_world_sensor).
  template <class Map, class Kernel>
  RegistrationResult align(const Cloud& source, const Map& map, Kernel& kernel,
                           const SE3d& initial) {
    correspondence::require_map<Map>();
    kernel::require_kernel<Kernel>();
    RegistrationResult res;
    res.pose = initial;
    res.source_points = source.size();
    if (source.empty()) {
      res.status = RegistrationStatus::kEmptySource;
      return res;
    }
    if (map.empty()) {
      res.status = RegistrationStatus::kEmptyMap;
      return res;
    }
    const std::size_t n = source.size();
    const std::size_t chunk = std::max<std::size_t>(1, cfg_.chunk_size);
    const std::size_t nchunks = (n + chunk - 1) / chunk;
    partial_.resize(nchunks);
    residual_.resize(n);
    qual_.resize(n);
    jac_.resize(n);

    Mat3d R = initial.linear();
    Vec3d t = initial.translation();
    res.status = RegistrationStatus::kMaxIterations;
    detail::NormalEquations ne;
    double gate = cfg_.max_correspondence_distance;
    Vec3d t_prev2 = t;
    Mat3d R_prev2 = R;
    for (int it = 0; it < cfg_.max_iterations; ++it) {
      // Pass 1: correspondences, residuals and Jacobians at the current pose.
      red_.for_each_chunk(nchunks, [&](std::size_t c) {
        const std::size_t e = std::min(n, (c + 1) * chunk);
        for (std::size_t i = c * chunk; i < e; ++i) {
          double r, q;
          residual_[i] = linearize(source[i], map, R, t, gate, jac_[i].data(), r, q)
                             ? r
                             : std::numeric_limits<double>::quiet_NaN();
          qual_[i] = q;
        }
      });
      abs_.clear();
      for (std::size_t i = 0; i < n; ++i)
        if (!std::isnan(residual_[i])) abs_.push_back(std::abs(residual_[i]));
      kernel::maybe_update(kernel, abs_.data(), abs_.size(), it);
      // Pass 2: weighted normal equations, per chunk.
      red_.for_each_chunk(nchunks, [&](std::size_t c) {
        detail::NormalEquations& p = partial_[c];
        p = detail::NormalEquations{};
        const std::size_t e = std::min(n, (c + 1) * chunk);
        for (std::size_t i = c * chunk; i < e; ++i) {
          const double r = residual_[i];
          if (std::isnan(r)) continue;
          const double* J = jac_[i].data();
          const double lever2 = J[3] * J[3] + J[4] * J[4] + J[5] * J[5];
          p.add(J, r, weight(kernel, r, qual_[i]), lever2);
        }
      });
      // The next iteration's gate: a multiple of the robust residual spread (1.4826 MAD),
      // within [min, max]: wide while far from the solution, tight once there.
      if (!abs_.empty() && cfg_.gate_sigmas > 0.0) {
        auto mid = abs_.begin() + static_cast<std::ptrdiff_t>(abs_.size() / 2);
        std::nth_element(abs_.begin(), mid, abs_.end());
        gate = std::clamp(cfg_.gate_sigmas * 1.4826 * *mid, cfg_.min_correspondence_distance,
                          cfg_.max_correspondence_distance);
      }
      ne = detail::NormalEquations{};
      for (std::size_t c = 0; c < nchunks; ++c) ne += partial_[c];

      res.iterations = it + 1;
      if (ne.count < cfg_.min_matches || !(ne.wsum > 0.0)) {
        res.status = RegistrationStatus::kTooFewMatches;
        res.pose = initial;
        res.inliers = ne.count;
        return res;
      }
      Vec6d delta;
      if (!solve(ne, res, delta)) {
        res.status = RegistrationStatus::kNumericalFailure;
        res.pose = initial;
        return res;
      }
      const Vec3d t_prev = t;
      const Mat3d R_prev = R;
      t += delta.head<3>();
      R = so3::exp(delta.tail<3>()) * R;
      if (delta.head<3>().norm() < cfg_.translation_tolerance &&
          delta.tail<3>().norm() < cfg_.rotation_tolerance) {
        res.status = RegistrationStatus::kConverged;
        break;
      }
      // A correspondence set that flips between two states makes the iterate alternate between
      // two poses; once it is back where it was two steps ago, stop half-way between them.
      if (it >= 2 && (t - t_prev2).norm() < 0.1 * cfg_.translation_tolerance &&
          so3::log(R * R_prev2.transpose()).norm() < 0.1 * cfg_.rotation_tolerance) {
        t = 0.5 * (t + t_prev);
        R = so3::exp(0.5 * so3::log(R * R_prev.transpose())) * R_prev;
        res.status = RegistrationStatus::kConverged;
        break;
      }
      t_prev2 = t_prev;
      R_prev2 = R_prev;
    }
    res.pose.linear() = so3::normalize(R);
    res.pose.translation() = t;
    res.inliers = ne.count;
    res.cost = ne.cost;
    res.rms = ne.wsum > 0.0 ? std::sqrt(2.0 * ne.cost / ne.wsum) : 0.0;
    return res;
  }

 private:
  template <class Map>
  static bool linearize(const Vec3f& pf, const Map& map, const Mat3d& R, const Vec3d& t,
                        double gate, double* J, double& r, double& quality) {
    const Vec3d rp = R * pf.cast<double>();
    const Vec3d q = rp + t;
    PlaneMatch m;
    if (!map.match(q.cast<float>(), m)) return false;
    r = m.normal.dot(q) + m.offset;
    if (!(std::abs(r) <= gate)) return false;
    const Vec3d c = rp.cross(m.normal);
    J[0] = m.normal.x();
    J[1] = m.normal.y();
    J[2] = m.normal.z();
    J[3] = c.x();
    J[4] = c.y();
    J[5] = c.z();
    quality = m.quality;
    return true;
  }

  template <class Kernel>
  double weight(const Kernel& k, double r, double quality) const {
    const double w = k.weight(std::abs(r));
    return cfg_.weight_by_quality ? w * quality : w;
  }

  /// Solve the (possibly damped) normal equations with degeneracy-aware remapping; fills the
  /// result's eigenvalues, degeneracy flags and covariance.
  bool solve(const detail::NormalEquations& ne, RegistrationResult& res, Vec6d& delta) const {
    Mat6d H = ne.hessian();
    const Vec6d g = ne.gradient();
    if (!H.allFinite() || !g.allFinite()) return false;
    // Rotation measured as arc length at the RMS lever arm.
    const double L = std::max(1.0, std::sqrt(ne.range2 / std::max<std::size_t>(1, ne.count)));
    Vec6d s;
    s << 1, 1, 1, 1 / L, 1 / L, 1 / L;
    const Mat6d Hs = s.asDiagonal() * H * s.asDiagonal();
    Eigen::SelfAdjointEigenSolver<Mat6d> es(Hs);
    if (es.info() != Eigen::Success) return false;
    const Vec6d lam = es.eigenvalues();
    const Mat6d V = es.eigenvectors();
    res.eigenvalues = lam;
    const double floor = cfg_.degeneracy_threshold * ne.wsum;
    Vec6d inv = Vec6d::Zero();
    Vec6d keep = Vec6d::Zero();
    unsigned mask = 0;
    for (int i = 0; i < 6; ++i) {
      if (lam[i] > floor) {
        inv[i] = 1.0 / lam[i];
        keep[i] = 1.0;
      } else {
        mask |= 1u << i;
      }
    }
    res.degenerate = mask != 0;
    res.degenerate_mask = mask;
    const Vec6d gs = s.asDiagonal() * g;
    Vec6d ds;
    if (cfg_.lm_lambda > 0.0) {
      // Marquardt: (Hs + lambda diag(Hs)) ds = -gs, then remove the degenerate directions.
      Mat6d Hd = Hs;
      Hd.diagonal() *= 1.0 + cfg_.lm_lambda;
      ds = V * keep.asDiagonal() * V.transpose() * Hd.ldlt().solve(-gs);
    } else {
      ds = V * inv.asDiagonal() * V.transpose() * (-gs);
    }
    delta = s.asDiagonal() * ds;
    const double dof = std::max(1.0, ne.wsum - 6.0);
    const double sigma2 = 2.0 * ne.cost / dof;
    res.covariance =
        sigma2 * (s.asDiagonal() * (V * inv.asDiagonal() * V.transpose()) * s.asDiagonal());
    return delta.allFinite();
  }

  RegistrationConfig cfg_;
  Reduction red_;
  std::vector<detail::NormalEquations> partial_;
  std::vector<double> residual_, qual_, abs_;
  std::vector<std::array<double, 6>> jac_;
};

/// One-shot convenience wrapper.
template <class Map, class Kernel>
RegistrationResult register_point_to_plane(const Cloud& source, const Map& map, Kernel& kernel,
                                           const SE3d& initial,
                                           const RegistrationConfig& cfg = {}) {
  PointToPlaneIcp<> icp(cfg);
  return icp.align(source, map, kernel, initial);
}

}  // namespace fastlo
