// SPDX-License-Identifier: MIT
// libFuzzer target: the KITTI calib.txt parser and the times.txt parser.
#include <fastlo/io/kitti.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  const auto text = fastlo_fuzz::as_text(data, size);
  fastlo_fuzz::expect_io_errors([&] {
    const SE3d tr = io::parse_kitti_calib(text, "calib.txt");
    FASTLO_FUZZ_CHECK(tr.matrix().allFinite());
  });
  return fastlo_fuzz::expect_io_errors([&] {
    for (double t : io::parse_times(text, "times.txt")) FASTLO_FUZZ_CHECK(std::isfinite(t));
  });
}
