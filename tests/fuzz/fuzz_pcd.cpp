// SPDX-License-Identifier: MIT
// libFuzzer target: the PCD parser (ascii, binary, binary_compressed with its LZF decoder), then
// both writers: parse -> write (binary and ascii) -> parse must give back bit-identical points.
#include <fastlo/io/pcd.hpp>

#include "fuzz_common.hpp"

#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  return fastlo_fuzz::expect_io_errors([&] {
    io::ReadStats st;
    const auto pts = io::parse_pcd(fastlo_fuzz::as_text(data, size), "fuzz.pcd", {}, &st);
    fastlo_fuzz::check_points(pts, st);
    for (const auto& p : pts) FASTLO_FUZZ_CHECK(std::isfinite(p.time));
    for (bool binary : {true, false}) {
      const auto back = io::parse_pcd(io::detail::pcd_bytes(pts, binary), "again.pcd");
      FASTLO_FUZZ_CHECK(back.size() == pts.size());
      for (std::size_t i = 0; i < pts.size(); ++i) {
        FASTLO_FUZZ_CHECK(std::memcmp(&back[i].x, &pts[i].x, 4 * sizeof(float)) == 0);
        FASTLO_FUZZ_CHECK(std::memcmp(&back[i].time, &pts[i].time, sizeof(double)) == 0);
      }
    }
  });
}
