// SPDX-License-Identifier: MIT
#pragma once
/// What a registration returns.
#include <fastlo/core/types.hpp>

namespace fastlo {

enum class RegistrationStatus {
  kConverged,        ///< the update fell below the thresholds
  kMaxIterations,    ///< stopped at the iteration cap (the pose is still the best estimate)
  kTooFewMatches,    ///< fewer matched points than Config::min_matches: pose = initial guess
  kEmptyMap,         ///< nothing to register against: pose = initial guess
  kEmptySource,      ///< no source points: pose = initial guess
  kNumericalFailure  ///< the normal equations were not finite: pose = initial guess
};

inline const char* to_string(RegistrationStatus s) {
  switch (s) {
    case RegistrationStatus::kConverged: return "converged";
    case RegistrationStatus::kMaxIterations: return "max_iterations";
    case RegistrationStatus::kTooFewMatches: return "too_few_matches";
    case RegistrationStatus::kEmptyMap: return "empty_map";
    case RegistrationStatus::kEmptySource: return "empty_source";
    case RegistrationStatus::kNumericalFailure: return "numerical_failure";
  }
  return "unknown";
}

struct RegistrationResult {
  /// T_world_sensor estimate.
  SE3d pose = SE3d::Identity();
  RegistrationStatus status = RegistrationStatus::kEmptySource;
  int iterations = 0;
  std::size_t source_points = 0;
  /// Points with a plane match inside the gate on the final iteration.
  std::size_t inliers = 0;
  /// Final weighted cost 0.5 * sum w r^2 and RMS residual of the inliers (metres).
  double cost = 0.0;
  double rms = 0.0;
  /// Eigenvalues (ascending) of the 6x6 information matrix J^T W J, in (rho, phi) order after
  /// scaling the rotation part by the mean point range, so translation and rotation compare.
  Vec6d eigenvalues = Vec6d::Zero();
  /// True when some direction was unconstrained; the update along it was suppressed.
  bool degenerate = false;
  /// Bitmask of suppressed eigen-directions (bit i = i-th smallest eigenvalue).
  unsigned degenerate_mask = 0;
  /// Covariance of the (rho, phi) left perturbation: sigma^2 (J^T W J)^+ with sigma^2 the
  /// weighted residual variance.
  Mat6d covariance = Mat6d::Identity();

  /// True when the pose came from the data (converged or hit the cap after real matching).
  bool ok() const {
    return status == RegistrationStatus::kConverged || status == RegistrationStatus::kMaxIterations;
  }
  double inlier_ratio() const {
    return source_points ? static_cast<double>(inliers) / static_cast<double>(source_points) : 0.0;
  }
};

}  // namespace fastlo
