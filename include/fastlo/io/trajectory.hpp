// SPDX-License-Identifier: MIT
#pragma once
/// Trajectory files: KITTI poses (12 numbers a line, the 3x4 matrix row-major), KITTI poses with
/// a leading frame index (13 numbers), and TUM (t tx ty tz qx qy qz qw).
///
/// Readers skip blank lines and lines starting with '#'. A line with the wrong count of numbers,
/// a token that is not a number or a non-finite value throws IoError naming the line. An empty
/// file gives an empty vector; a missing file throws. KITTI rotations are taken as stored (not
/// re-orthonormalised); TUM quaternions are normalised. Writers print the shortest decimal text
/// that reads back as exactly the same double.
#include <fastlo/core/types.hpp>
#include <fastlo/io/error.hpp>
#include <fastlo/io/file.hpp>
#include <fastlo/io/text.hpp>

#include <cmath>
#include <cstddef>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

namespace fastlo::io {

/// A pose with the frame index it belongs to.
struct IndexedPose {
  long index = 0;
  SE3d pose = SE3d::Identity();
};

/// A pose with its time stamp in seconds.
struct StampedPose {
  double stamp = 0.0;
  SE3d pose = SE3d::Identity();
};

namespace detail {

inline std::string line_prefix(std::size_t line_no) {
  return "line " + std::to_string(line_no) + ": ";
}

inline void require_finite(const double* v, std::size_t n, const std::filesystem::path& name,
                           std::size_t line_no) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i]))
      fail(name, line_prefix(line_no) + "value " + std::to_string(i + 1) + " is not finite");
}

/// The transform whose top 3x4 block is v, row-major.
inline SE3d se3_from_rows(const double* v) {
  SE3d T = SE3d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = v[4 * r + c];
  return T;
}

inline void append_rows(std::string& s, const SE3d& T) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      if (r + c > 0) s += ' ';
      append_real(s, T.matrix()(r, c));
    }
}

/// Calls f(values, line_no) for each line with numbers, after checking it has exactly want of
/// them (want <= 16), all finite.
template <class F>
void for_each_record(std::string_view text, const std::string& name, std::size_t want,
                     const char* what, F&& f) {
  Lines lines(text);
  std::string_view line;
  double v[16];
  while (lines.next(line)) {
    if (is_blank_or_comment(line)) continue;
    const std::size_t n = parse_line_numbers(line, v, want, name, lines.number());
    if (n != want)
      fail(name, line_prefix(lines.number()) + "expected " + std::to_string(want) + " numbers (" +
                     what + "), found " + std::to_string(n));
    require_finite(v, want, name, lines.number());
    f(static_cast<const double*>(v), lines.number());
  }
}

}  // namespace detail

inline std::vector<SE3d> parse_kitti_poses(std::string_view text, const std::string& name) {
  std::vector<SE3d> out;
  detail::for_each_record(text, name, 12, "a 3x4 pose, row-major",
                          [&](const double* v, std::size_t) {
                            out.push_back(detail::se3_from_rows(v));
                          });
  return out;
}

inline std::vector<SE3d> read_kitti_poses(const std::filesystem::path& path) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_kitti_poses(bytes.view(), path.string());
}

namespace detail {
inline std::string kitti_poses_text(const std::vector<SE3d>& poses) {
  std::string s;
  s.reserve(poses.size() * 200);
  for (const SE3d& T : poses) {
    append_rows(s, T);
    s += '\n';
  }
  return s;
}
}  // namespace detail

inline void write_kitti_poses(const std::filesystem::path& path, const std::vector<SE3d>& poses) {
  detail::write_file(path, detail::kitti_poses_text(poses));
}

/// The frame index must be an integer (written as "12", or as a real with no fraction).
inline std::vector<IndexedPose> parse_kitti_indexed_poses(std::string_view text,
                                                          const std::string& name) {
  std::vector<IndexedPose> out;
  detail::for_each_record(
      text, name, 13, "a frame index and a 3x4 pose, row-major",
      [&](const double* v, std::size_t line_no) {
        // 2^53: every integer below it is exact in a double and fits a 64-bit long.
        if (v[0] != std::floor(v[0]) || std::fabs(v[0]) > 9007199254740992.0 ||
            std::fabs(v[0]) > static_cast<double>(std::numeric_limits<long>::max()))
          detail::fail(name, detail::line_prefix(line_no) +
                                 "frame index is not an integer (or is out of range)");
        out.push_back({static_cast<long>(v[0]), detail::se3_from_rows(v + 1)});
      });
  return out;
}

inline std::vector<IndexedPose> read_kitti_indexed_poses(const std::filesystem::path& path) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_kitti_indexed_poses(bytes.view(), path.string());
}

namespace detail {
inline std::string kitti_indexed_poses_text(const std::vector<IndexedPose>& poses) {
  std::string s;
  s.reserve(poses.size() * 210);
  for (const IndexedPose& p : poses) {
    append_int(s, p.index);
    s += ' ';
    append_rows(s, p.pose);
    s += '\n';
  }
  return s;
}
}  // namespace detail

inline void write_kitti_indexed_poses(const std::filesystem::path& path,
                                      const std::vector<IndexedPose>& poses) {
  detail::write_file(path, detail::kitti_indexed_poses_text(poses));
}

inline std::vector<StampedPose> parse_tum(std::string_view text, const std::string& name) {
  std::vector<StampedPose> out;
  detail::for_each_record(
      text, name, 8, "t tx ty tz qx qy qz qw", [&](const double* v, std::size_t line_no) {
        Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
        const double norm = q.norm();
        if (!(norm > 1e-12) || !std::isfinite(norm))
          detail::fail(name, detail::line_prefix(line_no) +
                                 "quaternion has zero (or non-finite) norm");
        q.coeffs() /= norm;
        StampedPose p;
        p.stamp = v[0];
        p.pose.linear() = q.toRotationMatrix();
        p.pose.translation() = Vec3d(v[1], v[2], v[3]);
        out.push_back(p);
      });
  return out;
}

inline std::vector<StampedPose> read_tum(const std::filesystem::path& path) {
  const auto bytes = detail::FileBytes::read(path);
  return parse_tum(bytes.view(), path.string());
}

namespace detail {
inline std::string tum_text(const std::vector<StampedPose>& poses) {
  std::string s;
  s.reserve(poses.size() * 160);
  for (const StampedPose& p : poses) {
    Eigen::Quaterniond q(p.pose.linear());
    q.normalize();
    if (q.w() < 0.0) q.coeffs() = -q.coeffs();
    const double v[8] = {p.stamp, p.pose.translation().x(), p.pose.translation().y(),
                         p.pose.translation().z(), q.x(), q.y(), q.z(), q.w()};
    for (int i = 0; i < 8; ++i) {
      if (i) s += ' ';
      append_real(s, v[i]);
    }
    s += '\n';
  }
  return s;
}
}  // namespace detail

/// One line per pose: stamp, translation, unit quaternion (x y z w, w >= 0).
inline void write_tum(const std::filesystem::path& path, const std::vector<StampedPose>& poses) {
  detail::write_file(path, detail::tum_text(poses));
}

}  // namespace fastlo::io
