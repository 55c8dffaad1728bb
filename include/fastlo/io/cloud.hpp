// SPDX-License-Identifier: MIT
#pragma once
/// read_cloud: one entry point for every point cloud format, chosen by the file extension.
#include <fastlo/io/error.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/io/options.hpp>
#include <fastlo/io/pcd.hpp>
#include <fastlo/io/ply.hpp>
#include <fastlo/point/types.hpp>

#include <cctype>
#include <filesystem>
#include <string>
#include <vector>

namespace fastlo::io {

/// Reads .bin (KITTI), .ply or .pcd (extension case-insensitive); another extension throws
/// IoError.
template <class P = PointXYZIT>
std::vector<P> read_cloud(const std::filesystem::path& path, const ReadOptions& opt = {},
                          ReadStats* stats = nullptr) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".bin") return read_kitti_bin<P>(path, opt, stats);
  if (ext == ".ply") return read_ply<P>(path, opt, stats);
  if (ext == ".pcd") return read_pcd<P>(path, opt, stats);
  detail::fail(path, "unknown point cloud extension '" + ext + "' (expected .bin, .ply or .pcd)");
}

}  // namespace fastlo::io
