// SPDX-License-Identifier: MIT
#pragma once
/// Common Eigen aliases. Poses are double; stored points may be float.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace fastlo {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;
using Vec6d = Eigen::Matrix<double, 6, 1>;
using Mat3d = Eigen::Matrix3d;
using Mat6d = Eigen::Matrix<double, 6, 6>;
/// A rigid transform T_a_b (maps points of frame b into frame a).
using SE3d = Eigen::Isometry3d;

/// The library's internal point cloud: positions only, float, contiguous. Eigen::Vector3f has no
/// alignment requirement, so a plain std::vector is fine.
using Cloud = std::vector<Vec3f>;

}  // namespace fastlo
