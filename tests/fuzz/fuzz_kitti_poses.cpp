// SPDX-License-Identifier: MIT
// libFuzzer target: KITTI poses (12 numbers a line) and indexed poses (13), each parsed, written
// and parsed again, which must give back exactly the same values.
#include <fastlo/io/trajectory.hpp>

#include "fuzz_common.hpp"

namespace {
bool same(const fastlo::SE3d& a, const fastlo::SE3d& b) {
  return (a.matrix().array() == b.matrix().array()).all();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  const auto text = fastlo_fuzz::as_text(data, size);
  fastlo_fuzz::expect_io_errors([&] {
    const auto poses = io::parse_kitti_poses(text, "poses.txt");
    const auto back = io::parse_kitti_poses(io::detail::kitti_poses_text(poses), "again.txt");
    FASTLO_FUZZ_CHECK(back.size() == poses.size());
    for (std::size_t i = 0; i < poses.size(); ++i) FASTLO_FUZZ_CHECK(same(back[i], poses[i]));
  });
  return fastlo_fuzz::expect_io_errors([&] {
    const auto poses = io::parse_kitti_indexed_poses(text, "indexed.txt");
    const auto back =
        io::parse_kitti_indexed_poses(io::detail::kitti_indexed_poses_text(poses), "again.txt");
    FASTLO_FUZZ_CHECK(back.size() == poses.size());
    for (std::size_t i = 0; i < poses.size(); ++i) {
      FASTLO_FUZZ_CHECK(back[i].index == poses[i].index);
      FASTLO_FUZZ_CHECK(same(back[i].pose, poses[i].pose));
    }
  });
}
