// SPDX-License-Identifier: MIT
#pragma once
/// Where the benchmarks find the real data: $FASTLO_DATA_DIR, else ../shared/data beside the
/// source tree (FASTLO_DEFAULT_DATA_DIR, set by bench/CMakeLists.txt).
#include <cstdlib>
#include <filesystem>
#include <string>

namespace fastlo_bench {
/// <data dir>/rel when it exists, else empty.
inline std::filesystem::path data_file(const std::string& rel) {
  std::filesystem::path base = FASTLO_DEFAULT_DATA_DIR;
  if (const char* env = std::getenv("FASTLO_DATA_DIR"); env && *env) base = env;
  const auto p = base / rel;
  return std::filesystem::exists(p) ? p : std::filesystem::path{};
}
}  // namespace fastlo_bench
