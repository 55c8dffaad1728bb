// SPDX-License-Identifier: MIT
// Cost of the evaluation tools on a real KITTI ground truth (sequence 00, 4541 poses).
#include <fastlo/eval/ate.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/eval/plot.hpp>

#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

std::vector<fastlo::SE3d> load00() {
  std::vector<fastlo::SE3d> out;
  const std::filesystem::path p =
      std::filesystem::path(FASTLO_DEFAULT_DATA_DIR) / "kitti/gt_poses/00.txt";
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    fastlo::SE3d T = fastlo::SE3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) ss >> T.matrix()(r, c);
    }
    out.push_back(T);
  }
  return out;
}

/// The ground truth with a 1 % scale error, so that the metric has something to measure.
struct Data {
  std::vector<fastlo::SE3d> gt, est;
  Data() : gt(load00()), est(gt) {
    for (auto& T : est) T.translation() *= 1.01;
  }
};

const Data& data() {
  static const Data d;
  return d;
}

void BM_KittiSegments(benchmark::State& st) {
  const Data& d = data();
  if (d.gt.empty()) {
    st.SkipWithError("kitti/gt_poses/00.txt not found");
    return;
  }
  for (auto _ : st) {
    auto segs = fastlo::eval::kitti_segment_errors(d.gt, d.est);
    benchmark::DoNotOptimize(segs.data());
  }
}
BENCHMARK(BM_KittiSegments)->Unit(benchmark::kMillisecond);

void BM_AteSE3(benchmark::State& st) {
  const Data& d = data();
  if (d.gt.empty()) {
    st.SkipWithError("kitti/gt_poses/00.txt not found");
    return;
  }
  for (auto _ : st) benchmark::DoNotOptimize(fastlo::eval::ate(d.gt, d.est).rmse);
}
BENCHMARK(BM_AteSE3)->Unit(benchmark::kMillisecond);

void BM_TrajectorySvg(benchmark::State& st) {
  const Data& d = data();
  if (d.gt.empty()) {
    st.SkipWithError("kitti/gt_poses/00.txt not found");
    return;
  }
  std::size_t bytes = 0;
  for (auto _ : st) {
    const std::string s = fastlo::eval::trajectory_svg(d.gt, d.est);
    bytes = s.size();
    benchmark::DoNotOptimize(s.data());
  }
  st.counters["svg_bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_TrajectorySvg)->Unit(benchmark::kMillisecond);

}  // namespace
