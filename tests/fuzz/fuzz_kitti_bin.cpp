// SPDX-License-Identifier: MIT
// libFuzzer target: the KITTI .bin parser, with and without the vertical correction, and its
// writer (parse -> write -> parse must give the same points).
#include <fastlo/io/kitti.hpp>

#include "fuzz_common.hpp"

#include <cstring>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  return fastlo_fuzz::expect_io_errors([&] {
    io::ReadStats st;
    const auto pts = io::parse_kitti_bin(fastlo_fuzz::as_text(data, size), "fuzz.bin", {}, &st);
    fastlo_fuzz::check_points(pts, st);
    io::ReadOptions opt;
    opt.vertical_correction_deg = 0.205;
    io::ReadStats cst;
    const auto corrected =
        io::parse_kitti_bin(fastlo_fuzz::as_text(data, size), "fuzz.bin", opt, &cst);
    fastlo_fuzz::check_points(corrected, cst);
    FASTLO_FUZZ_CHECK(corrected.size() <= pts.size());
    const std::string again = io::detail::kitti_bin_bytes(pts);
    const auto back = io::parse_kitti_bin(again, "again.bin");
    FASTLO_FUZZ_CHECK(back.size() == pts.size());
    FASTLO_FUZZ_CHECK(back.empty() ||
                      std::memcmp(back.data(), pts.data(), pts.size() * sizeof(pts[0])) == 0);
  });
}
