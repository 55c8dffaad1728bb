// SPDX-License-Identifier: MIT
#pragma once
/// Shared by the io_*.cpp tests: writing raw bytes, and checking an IoError's path and message.
#include <fastlo/io/error.hpp>
#include <fastlo/io/file.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <initializer_list>
#include <string>
#include <string_view>

namespace fastlo_test {

inline std::filesystem::path write_bytes(const std::filesystem::path& p, std::string_view bytes) {
  fastlo::io::detail::write_file(p, bytes);
  return p;
}

/// Runs f, which must throw fastlo::io::IoError about path whose message starts with
/// "<path>: " and contains every one of parts.
template <class F>
void require_io_error(F&& f, const std::filesystem::path& path,
                      std::initializer_list<std::string> parts) {
  try {
    f();
  } catch (const fastlo::io::IoError& e) {
    const std::string msg = e.what();
    INFO("message: " << msg);
    CHECK(e.path() == path);
    CHECK_THAT(msg, Catch::StartsWith(path.string() + ": "));
    for (const std::string& part : parts) CHECK_THAT(msg, Catch::Contains(part));
    return;
  }
  FAIL("no IoError was thrown");
}

}  // namespace fastlo_test
