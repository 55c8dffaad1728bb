// SPDX-License-Identifier: MIT
#pragma once
/// Value types shared by the loop-closure module: descriptor matches, loop candidates, verified
/// loop edges, and the descriptor-policy concept check (see docs/loop_closure.md).
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>

#include <cmath>
#include <cstddef>
#include <type_traits>
#include <utility>

namespace fastlo::loop {

/// Result of comparing two place descriptors.
struct Match {
  /// Descriptor distance in [0, 1]; smaller is more similar. Accept when <= accept_distance.
  double distance = 1.0;
  /// Rotation about z (rad, in (-pi, pi]) that brings the query scan into the candidate's frame:
  /// p_candidate ~= Rz(yaw) p_query when both scans were taken at nearly the same place.
  double yaw = 0.0;
  /// True when the best alignment came from the half-turn alternative of the coarse shift
  /// estimate (LiDAR Iris tries both; see LidarIris::Config::try_flipped).
  bool flipped = false;
};

/// A retrieved place-recognition candidate: keyframe `query` looks like older keyframe `match`.
struct LoopCandidate {
  std::size_t query = 0;
  std::size_t match = 0;
  /// Full-descriptor distance (the policy's Match::distance).
  double distance = 1.0;
  /// Match::yaw: Rz(yaw) is the descriptor's estimate of the rotation T_match_query.
  double yaw = 0.0;
  /// Distance between the retrieval keys (L2 of the policy's Key); for diagnostics.
  double key_distance = 0.0;
};

/// A verified loop closure, ready for PoseGraph::add_edge(match, query, T_match_query,
/// information, /*robust=*/true).
struct LoopEdge {
  std::size_t query = 0;
  std::size_t match = 0;
  /// Relative pose T_match_query (maps points of the query keyframe's sensor frame into the
  /// matched keyframe's sensor frame), as estimated by the caller's registration.
  SE3d T_match_query = SE3d::Identity();
  /// Information (inverse covariance) of the measurement in the (rho, phi) tangent ordering.
  Mat6d information = Mat6d::Identity();
};

/// Wrap an angle to (-pi, pi].
inline double wrap_angle(double a) {
  a = std::fmod(a + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

/// The initial relative guess T_match_query a descriptor match implies: rotation Rz(yaw) about the
/// sensor's z axis, zero translation. Loop revisits are rarely more than a few metres apart, so
/// ICP converges from here; the drifted odometry poses are deliberately not used.
inline SE3d yaw_guess(double yaw) {
  SE3d T = SE3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Vec3d::UnitZ()).toRotationMatrix();
  return T;
}

/// Information matrix for independent translation / rotation standard deviations (m, rad),
/// in the (rho, phi) ordering.
inline Mat6d information_from_sigmas(double sigma_translation, double sigma_rotation) {
  Mat6d info = Mat6d::Zero();
  info.diagonal().head<3>().setConstant(1.0 / (sigma_translation * sigma_translation));
  info.diagonal().tail<3>().setConstant(1.0 / (sigma_rotation * sigma_rotation));
  return info;
}

namespace detail {
template <class P, class = void>
struct is_descriptor_policy : std::false_type {};
template <class P>
struct is_descriptor_policy<
    P, std::void_t<typename P::Config, typename P::Descriptor, typename P::Key,
                   decltype(std::declval<const P&>().compute(std::declval<const Cloud&>())),
                   decltype(std::declval<const P&>().compare(
                       std::declval<const typename P::Descriptor&>(),
                       std::declval<const typename P::Descriptor&>())),
                   decltype(std::declval<const P&>().key(
                       std::declval<const typename P::Descriptor&>())),
                   decltype(std::declval<const P&>().config().accept_distance),
                   decltype(P::kKeySize)>>
    : std::bool_constant<
          std::is_same_v<decltype(std::declval<const P&>().compute(std::declval<const Cloud&>())),
                         typename P::Descriptor> &&
          std::is_same_v<std::decay_t<decltype(std::declval<const P&>().compare(
                             std::declval<const typename P::Descriptor&>(),
                             std::declval<const typename P::Descriptor&>()))>,
                         Match>> {};
}  // namespace detail

/// True when P satisfies the descriptor-policy concept (docs/loop_closure.md#descriptor-policies).
template <class P>
inline constexpr bool is_descriptor_policy_v = detail::is_descriptor_policy<P>::value;

/// The one check at the loop detector's entry point.
template <class P>
constexpr void require_descriptor_policy() {
  static_assert(is_descriptor_policy_v<P>,
                "fastlo: a loop descriptor policy needs nested Config (with accept_distance), "
                "Descriptor and Key (Eigen float vector of kKeySize), static constexpr int "
                "kKeySize, and const members compute(const Cloud&) -> Descriptor, "
                "compare(const Descriptor&, const Descriptor&) -> fastlo::loop::Match, "
                "key(const Descriptor&) -> Key, config() (see "
                "docs/loop_closure.md#descriptor-policies)");
}

}  // namespace fastlo::loop
