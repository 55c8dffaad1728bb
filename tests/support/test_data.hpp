// SPDX-License-Identifier: MIT
#pragma once
/// Helpers shared by the tests: where the real data is, and a temporary directory.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace fastlo_test {

/// The shared data directory: $FASTLO_DATA_DIR, else ../shared/data beside the source tree.
/// Empty when neither exists.
inline std::filesystem::path data_dir() {
  if (const char* env = std::getenv("FASTLO_DATA_DIR"); env && *env) {
    std::filesystem::path p(env);
    if (std::filesystem::is_directory(p)) return p;
  }
  std::filesystem::path p(FASTLO_DEFAULT_DATA_DIR);
  if (std::filesystem::is_directory(p)) return p;
  return {};
}

/// data_dir()/rel when it exists, else empty.
inline std::filesystem::path data_path(const std::string& rel) {
  auto d = data_dir();
  if (d.empty()) return {};
  auto p = d / rel;
  return std::filesystem::exists(p) ? p : std::filesystem::path{};
}

/// A fresh directory under the build tree for files a test writes.
inline std::filesystem::path tmp_dir(const std::string& name) {
  std::filesystem::path p = std::filesystem::path(FASTLO_TEST_TMP_DIR) / name;
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}

}  // namespace fastlo_test

/// Skip the rest of a test case when a data file is absent. ctest reports such a test as skipped
/// (SKIP_REGULAR_EXPRESSION "SKIPPED:").
#define FASTLO_REQUIRE_DATA(var, rel)                                                   \
  const std::filesystem::path var = ::fastlo_test::data_path(rel);                      \
  if (var.empty()) {                                                                    \
    WARN("SKIPPED: test data '" << (rel) << "' not found (set FASTLO_DATA_DIR or put "  \
                                   "it at ../shared/data)");                            \
    return;                                                                             \
  }
