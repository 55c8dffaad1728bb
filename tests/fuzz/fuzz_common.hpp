// SPDX-License-Identifier: MIT
#pragma once
/// Shared by the libFuzzer targets: run a parser on the input, treat IoError as the expected
/// answer to bad input, and turn a broken invariant into a crash. Any other exception escapes
/// and crashes the target too, which is the point.
#include <fastlo/io/error.hpp>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

namespace fastlo_fuzz {

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// Runs f; an IoError is fine, anything else propagates.
template <class F>
int expect_io_errors(F&& f) {
  try {
    f();
  } catch (const fastlo::io::IoError& e) {
    // The message must name the input (every IoError starts with "<name>: ").
    if (std::string_view(e.what()).substr(0, e.path().string().size() + 2) !=
        e.path().string() + ": ")
      std::abort();
  }
  return 0;
}

#define FASTLO_FUZZ_CHECK(cond)                                                   \
  do {                                                                            \
    if (!(cond)) {                                                                \
      std::fprintf(stderr, "fuzz invariant failed: %s (%s:%d)\n", #cond, __FILE__, \
                   __LINE__);                                                     \
      std::abort();                                                               \
    }                                                                             \
  } while (0)

/// Points read must be finite (non-finite ones are dropped) and counted.
template <class Points, class Stats>
void check_points(const Points& pts, const Stats& st) {
  FASTLO_FUZZ_CHECK(pts.size() + st.dropped_nonfinite == st.points_in_file);
  for (const auto& p : pts) {
    FASTLO_FUZZ_CHECK(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
    FASTLO_FUZZ_CHECK(std::isfinite(p.intensity));
  }
}

}  // namespace fastlo_fuzz
