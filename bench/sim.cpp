// SPDX-License-Identifier: MIT
// Simulator throughput: world building, one KITTI-density HDL-64 sweep (128k rays, ~124k
// returns, motion distortion on) in the default 6 x 6 block city, one MID360-like scan.
#include <simulator.hpp>

#include <benchmark/benchmark.h>

using namespace fastlo;
using namespace fastlo::sim;

namespace {

const World& city() {
  static const World w(WorldConfig{}, 1);
  return w;
}

void BM_WorldBuild(benchmark::State& state) {
  for (auto _ : state) {
    World w(WorldConfig{}, 1);
    benchmark::DoNotOptimize(w.boxes().data());
  }
}
BENCHMARK(BM_WorldBuild)->Unit(benchmark::kMillisecond);

void BM_RenderSpinning(benchmark::State& state) {
  const World& w = city();
  const Trajectory traj = Trajectory::loop_up_to(w, 450.0);
  SpinningConfig cfg;
  cfg.distortion = state.range(0) != 0;
  std::uint64_t frame = 0;
  std::size_t points = 0;
  for (auto _ : state) {
    const auto pts =
        render_spinning(w, traj, 0.1 * static_cast<double>(frame % 500), cfg, 7, frame);
    points += pts.size();
    ++frame;
    benchmark::DoNotOptimize(pts.data());
  }
  state.counters["points"] =
      benchmark::Counter(static_cast<double>(points) / static_cast<double>(frame));
  state.counters["rays/s"] =
      benchmark::Counter(static_cast<double>(frame) * 64.0 * 2000.0, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderSpinning)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_RenderLivox(benchmark::State& state) {
  const World& w = city();
  const Trajectory traj = Trajectory::loop_up_to(w, 450.0);
  const LivoxConfig cfg;
  std::uint64_t frame = 0;
  for (auto _ : state) {
    const auto pts = render_livox(w, traj, 0.1 * static_cast<double>(frame % 500), cfg, 7, frame);
    ++frame;
    benchmark::DoNotOptimize(pts.data());
  }
}
BENCHMARK(BM_RenderLivox)->Unit(benchmark::kMillisecond);

}  // namespace
