// SPDX-License-Identifier: MIT
// libFuzzer target: TUM trajectories, parsed, written and parsed again. Stamps and translations
// must come back exactly; rotations (through a quaternion) to rounding.
#include <fastlo/io/trajectory.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  return fastlo_fuzz::expect_io_errors([&] {
    const auto poses = io::parse_tum(fastlo_fuzz::as_text(data, size), "tum.txt");
    for (const auto& p : poses) {
      FASTLO_FUZZ_CHECK(p.pose.matrix().allFinite());
      const Mat3d R = p.pose.linear();
      FASTLO_FUZZ_CHECK((R.transpose() * R - Mat3d::Identity()).norm() < 1e-12);
    }
    const auto back = io::parse_tum(io::detail::tum_text(poses), "again.txt");
    FASTLO_FUZZ_CHECK(back.size() == poses.size());
    for (std::size_t i = 0; i < poses.size(); ++i) {
      FASTLO_FUZZ_CHECK(back[i].stamp == poses[i].stamp);
      FASTLO_FUZZ_CHECK(back[i].pose.translation() == poses[i].pose.translation());
      FASTLO_FUZZ_CHECK((back[i].pose.linear() - poses[i].pose.linear()).norm() < 1e-12);
    }
  });
}
