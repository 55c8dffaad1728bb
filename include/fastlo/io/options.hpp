// SPDX-License-Identifier: MIT
#pragma once
/// Options and statistics shared by the point cloud readers.
#include <cstddef>

namespace fastlo::io {

struct ReadOptions {
  /// A file that holds (or whose header claims) more points than this is rejected with IoError
  /// before anything is allocated.
  std::size_t max_points = 20'000'000;
  /// KITTI .bin only: rotate each point by this angle (degrees) about the horizontal axis
  /// perpendicular to its direction, raising its elevation and keeping its range and azimuth.
  /// This is the intrinsic-calibration correction of KISS-ICP and CT-ICP for KITTI's HDL-64
  /// (0.205 deg; DESIGN.md, "KITTI's vertical bias"). 0 leaves the points bit for bit as stored.
  double vertical_correction_deg = 0.0;
};

/// What a read saw. A reader given a ReadStats* overwrites it with the counts of that call.
struct ReadStats {
  /// Points the file holds (before any is dropped).
  std::size_t points_in_file = 0;
  /// Points dropped because a value read for them (x, y, z, intensity or time) was NaN or
  /// infinite. Such points are never passed on.
  std::size_t dropped_nonfinite = 0;
};

}  // namespace fastlo::io
