// SPDX-License-Identifier: MIT
// libFuzzer target: the PLY parser, then both writers: parse -> write (binary and ascii) ->
// parse must give back bit-identical points.
#include <fastlo/io/ply.hpp>

#include "fuzz_common.hpp"

#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  return fastlo_fuzz::expect_io_errors([&] {
    io::ReadStats st;
    const auto pts = io::parse_ply(fastlo_fuzz::as_text(data, size), "fuzz.ply", {}, &st);
    fastlo_fuzz::check_points(pts, st);
    for (const auto& p : pts) FASTLO_FUZZ_CHECK(std::isfinite(p.time));
    for (bool binary : {true, false}) {
      const auto back = io::parse_ply(io::detail::ply_bytes(pts, binary), "again.ply");
      FASTLO_FUZZ_CHECK(back.size() == pts.size());
      for (std::size_t i = 0; i < pts.size(); ++i) {
        FASTLO_FUZZ_CHECK(std::memcmp(&back[i].x, &pts[i].x, 4 * sizeof(float)) == 0);
        FASTLO_FUZZ_CHECK(std::memcmp(&back[i].time, &pts[i].time, sizeof(double)) == 0);
      }
    }
  });
}
