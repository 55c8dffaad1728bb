// SPDX-License-Identifier: MIT
#pragma once
/// SO(3) and SE(3) on Eigen types, in double.
///
/// Conventions (Barfoot, "State Estimation for Robotics", ch. 7): a tangent vector of SE(3) is
/// xi = (rho, phi), translation part first; T = exp(xi^) = [exp(phi^), J_l(phi) rho; 0, 1].
/// Left Jacobian: exp((xi + d)^) ~= exp((J_l(xi) d)^) exp(xi^); right: exp(xi^) exp((J_r(xi) d)^).
/// Every function is exact (to rounding) near zero angle, where it switches to Taylor series, and
/// near pi, where the logarithm goes through a quaternion.
#include <fastlo/core/types.hpp>

#include <cmath>

namespace fastlo {

/// Skew-symmetric matrix: hat(v) * w == v.cross(w).
inline Mat3d hat(const Vec3d& v) {
  Mat3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

/// Inverse of hat for a skew-symmetric matrix (averages the two copies of each entry).
inline Vec3d vee(const Mat3d& m) {
  return Vec3d(m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)) * 0.5;
}

namespace so3 {

/// Below this angle (rad) the closed forms are replaced by Taylor series.
inline constexpr double kSmallAngle = 1e-4;

/// Rodrigues' formula: exp(phi^).
inline Mat3d exp(const Vec3d& phi) {
  const double t2 = phi.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;  // R = I + a phi^ + b phi^2
  if (t < kSmallAngle) {
    a = 1.0 - t2 / 6.0;
    b = 0.5 - t2 / 24.0;
  } else {
    a = std::sin(t) / t;
    b = (1.0 - std::cos(t)) / t2;
  }
  const Mat3d K = hat(phi);
  return Mat3d::Identity() + a * K + b * K * K;
}

/// Logarithm of a rotation matrix, angle in [0, pi]. Goes through a unit quaternion so that it
/// stays accurate near pi, where the matrix form loses the axis.
inline Vec3d log(const Mat3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Vec3d v = q.vec();
  const double n = v.norm();
  const double w = q.w();
  if (n < 1e-10) {
    // angle = 2 atan2(n, w) ~= 2 n / w; phi = angle * v / n.
    return (2.0 / w) * (1.0 - n * n / (3.0 * w * w)) * v;
  }
  const double angle = 2.0 * std::atan2(n, w);
  return (angle / n) * v;
}

/// Left Jacobian J_l(phi) = sum_k (phi^)^k / (k+1)!.
inline Mat3d left_jacobian(const Vec3d& phi) {
  const double t2 = phi.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;  // I + a phi^ + b phi^2
  if (t < kSmallAngle) {
    a = 0.5 - t2 / 24.0;
    b = 1.0 / 6.0 - t2 / 120.0;
  } else {
    a = (1.0 - std::cos(t)) / t2;
    b = (t - std::sin(t)) / (t2 * t);
  }
  const Mat3d K = hat(phi);
  return Mat3d::Identity() + a * K + b * K * K;
}

/// Inverse of the left Jacobian (singular only at angle 2 pi, outside log's range).
inline Mat3d left_jacobian_inverse(const Vec3d& phi) {
  const double t2 = phi.squaredNorm();
  const double t = std::sqrt(t2);
  double b;  // I - 1/2 phi^ + b phi^2
  if (t < kSmallAngle) {
    b = 1.0 / 12.0 + t2 / 720.0;
  } else {
    const double half = 0.5 * t;
    b = (1.0 - half * std::cos(half) / std::sin(half)) / t2;
  }
  const Mat3d K = hat(phi);
  return Mat3d::Identity() - 0.5 * K + b * K * K;
}

/// J_r(phi) = J_l(-phi).
inline Mat3d right_jacobian(const Vec3d& phi) { return left_jacobian(-phi); }
inline Mat3d right_jacobian_inverse(const Vec3d& phi) { return left_jacobian_inverse(-phi); }

/// Project a nearly orthonormal matrix onto SO(3) (via its quaternion).
inline Mat3d normalize(const Mat3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  return q.toRotationMatrix();
}

}  // namespace so3

namespace se3 {

/// exp(xi^), xi = (rho, phi).
inline SE3d exp(const Vec6d& xi) {
  const Vec3d rho = xi.head<3>();
  const Vec3d phi = xi.tail<3>();
  SE3d T = SE3d::Identity();
  T.linear() = so3::exp(phi);
  T.translation() = so3::left_jacobian(phi) * rho;
  return T;
}

/// log(T) = (rho, phi).
inline Vec6d log(const SE3d& T) {
  Vec6d xi;
  const Vec3d phi = so3::log(T.linear());
  xi.head<3>() = so3::left_jacobian_inverse(phi) * T.translation();
  xi.tail<3>() = phi;
  return xi;
}

/// Inverse of a rigid transform (exact, no general matrix inverse).
inline SE3d inverse(const SE3d& T) {
  SE3d inv = SE3d::Identity();
  inv.linear() = T.linear().transpose();
  inv.translation() = -(inv.linear() * T.translation());
  return inv;
}

/// Adjoint: Ad(T) xi = log(T exp(xi^) T^-1) for the (rho, phi) ordering.
inline Mat6d adjoint(const SE3d& T) {
  Mat6d A = Mat6d::Zero();
  const Mat3d& R = T.linear();
  A.topLeftCorner<3, 3>() = R;
  A.topRightCorner<3, 3>() = hat(T.translation()) * R;
  A.bottomRightCorner<3, 3>() = R;
  return A;
}

/// The Q(rho, phi) block of the SE(3) left Jacobian (Barfoot eq. 7.86).
inline Mat3d left_jacobian_q(const Vec3d& rho, const Vec3d& phi) {
  const double t2 = phi.squaredNorm();
  const double t = std::sqrt(t2);
  double c1, c2, c3;
  if (t < 1e-3) {
    c1 = 1.0 / 6.0 - t2 / 120.0;
    c2 = 1.0 / 24.0 - t2 / 720.0;
    c3 = 0.5 * (c2 - 3.0 * (1.0 / 120.0 - t2 / 5040.0));
  } else {
    const double s = std::sin(t);
    const double c = std::cos(t);
    c1 = (t - s) / (t2 * t);
    c2 = (0.5 * t2 + c - 1.0) / (t2 * t2);
    c3 = 0.5 * (c2 + 3.0 * (t - s - t2 * t / 6.0) / (t2 * t2 * t));
  }
  const Mat3d P = hat(phi);
  const Mat3d Rh = hat(rho);
  const Mat3d PR = P * Rh;
  const Mat3d RP = Rh * P;
  const Mat3d PRP = PR * P;
  return 0.5 * Rh + c1 * (PR + RP + PRP) + c2 * (P * PR + RP * P - 3.0 * PRP) +
         c3 * (PRP * P + P * PRP);
}

/// 6x6 left Jacobian of SE(3).
inline Mat6d left_jacobian(const Vec6d& xi) {
  const Vec3d rho = xi.head<3>();
  const Vec3d phi = xi.tail<3>();
  Mat6d J = Mat6d::Zero();
  const Mat3d Jl = so3::left_jacobian(phi);
  J.topLeftCorner<3, 3>() = Jl;
  J.bottomRightCorner<3, 3>() = Jl;
  J.topRightCorner<3, 3>() = left_jacobian_q(rho, phi);
  return J;
}

/// 6x6 inverse left Jacobian of SE(3).
inline Mat6d left_jacobian_inverse(const Vec6d& xi) {
  const Vec3d rho = xi.head<3>();
  const Vec3d phi = xi.tail<3>();
  Mat6d J = Mat6d::Zero();
  const Mat3d Ji = so3::left_jacobian_inverse(phi);
  J.topLeftCorner<3, 3>() = Ji;
  J.bottomRightCorner<3, 3>() = Ji;
  J.topRightCorner<3, 3>() = -Ji * left_jacobian_q(rho, phi) * Ji;
  return J;
}

inline Mat6d right_jacobian(const Vec6d& xi) { return left_jacobian(-xi); }
inline Mat6d right_jacobian_inverse(const Vec6d& xi) { return left_jacobian_inverse(-xi); }

/// Rotation angle of T in radians, in [0, pi].
inline double angle(const SE3d& T) { return so3::log(T.linear()).norm(); }

}  // namespace se3
}  // namespace fastlo
