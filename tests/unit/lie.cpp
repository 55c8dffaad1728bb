// SPDX-License-Identifier: MIT
#include <fastlo/core/lie.hpp>

#include <catch2/catch.hpp>

#include <random>

using namespace fastlo;

namespace {
std::vector<Vec3d> sample_rotations() {
  std::mt19937 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Vec3d> out;
  for (double angle : {0.0, 1e-12, 1e-9, 1e-6, 1e-4, 3e-4, 0.1, 1.0, 2.5, M_PI - 1e-3,
                       M_PI - 1e-6, M_PI - 1e-9}) {
    for (int i = 0; i < 8; ++i) {
      Vec3d axis(n(rng), n(rng), n(rng));
      out.push_back(axis.normalized() * angle);
    }
  }
  return out;
}
}  // namespace

TEST_CASE("so3 exp/log round trip, tiny and near-pi angles", "[lie]") {
  for (const Vec3d& phi : sample_rotations()) {
    const Mat3d R = so3::exp(phi);
    CHECK((R.transpose() * R - Mat3d::Identity()).norm() < 1e-14);
    CHECK(R.determinant() == Approx(1.0).epsilon(1e-14));
    const Vec3d back = so3::log(R);
    // Near pi the axis sign is ambiguous only at exactly pi; below it log must give phi back.
    CHECK((back - phi).norm() < 1e-8 * std::max(1.0, 1.0 / (M_PI - phi.norm() + 1e-16)) + 1e-14);
    CHECK((so3::exp(back) - R).norm() < 1e-13);
  }
}

TEST_CASE("so3 log of exactly pi gives angle pi", "[lie]") {
  const Mat3d R = Eigen::AngleAxisd(M_PI, Vec3d(1, 2, 3).normalized()).toRotationMatrix();
  const Vec3d phi = so3::log(R);
  CHECK(phi.norm() == Approx(M_PI).epsilon(1e-12));
  CHECK((so3::exp(phi) - R).norm() < 1e-12);
}

TEST_CASE("se3 exp/log round trip", "[lie]") {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 3.0);
  for (const Vec3d& phi : sample_rotations()) {
    Vec6d xi;
    xi << n(rng), n(rng), n(rng), phi;
    const SE3d T = se3::exp(xi);
    const Vec6d back = se3::log(T);
    const double tol = phi.norm() > M_PI - 1e-5 ? 1e-4 : 1e-9;
    CHECK((back - xi).norm() < tol);
    CHECK((se3::exp(back).matrix() - T.matrix()).norm() < 1e-10);
    CHECK((se3::inverse(T) * T).matrix().isIdentity(1e-12));
  }
}

TEST_CASE("so3 Jacobians match finite differences", "[lie]") {
  const double h = 1e-6;
  for (const Vec3d& phi : sample_rotations()) {
    if (phi.norm() > 3.0) continue;  // J_l^-1 grows near 2 pi only; near pi FD is fine but skip
    const Mat3d R = so3::exp(phi);
    Mat3d Jl_fd, Jr_fd;
    for (int k = 0; k < 3; ++k) {
      Vec3d d = Vec3d::Zero();
      d[k] = h;
      // exp(phi + d) = exp(J_l d) exp(phi)  =>  log(exp(phi + d) R^T) / h = J_l e_k
      Jl_fd.col(k) = (so3::log(so3::exp(phi + d) * R.transpose()) -
                      so3::log(so3::exp(phi - d) * R.transpose())) / (2 * h);
      Jr_fd.col(k) = (so3::log(R.transpose() * so3::exp(phi + d)) -
                      so3::log(R.transpose() * so3::exp(phi - d))) / (2 * h);
    }
    CHECK((Jl_fd - so3::left_jacobian(phi)).norm() < 1e-7);
    CHECK((Jr_fd - so3::right_jacobian(phi)).norm() < 1e-7);
    CHECK((so3::left_jacobian(phi) * so3::left_jacobian_inverse(phi) - Mat3d::Identity()).norm() <
          1e-10);
  }
}

TEST_CASE("se3 left Jacobian matches finite differences", "[lie]") {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const double h = 1e-6;
  for (const Vec3d& phi : sample_rotations()) {
    if (phi.norm() > 3.0) continue;
    Vec6d xi;
    xi << n(rng), n(rng), n(rng), phi;
    const SE3d T = se3::exp(xi);
    Mat6d J_fd;
    for (int k = 0; k < 6; ++k) {
      Vec6d d = Vec6d::Zero();
      d[k] = h;
      J_fd.col(k) = (se3::log(se3::exp(xi + d) * se3::inverse(T)) -
                     se3::log(se3::exp(xi - d) * se3::inverse(T))) / (2 * h);
    }
    CHECK((J_fd - se3::left_jacobian(xi)).norm() < 1e-6);
    CHECK((se3::left_jacobian(xi) * se3::left_jacobian_inverse(xi) - Mat6d::Identity()).norm() <
          1e-9);
  }
}

TEST_CASE("se3 adjoint", "[lie]") {
  Vec6d a, b;
  a << 0.3, -1.0, 2.0, 0.4, -0.2, 0.9;
  b << -0.5, 0.25, 1.0, -0.1, 0.3, 0.2;
  const SE3d T = se3::exp(a);
  const SE3d lhs = T * se3::exp(b) * se3::inverse(T);
  const SE3d rhs = se3::exp(se3::adjoint(T) * b);
  CHECK((lhs.matrix() - rhs.matrix()).norm() < 1e-12);
}
