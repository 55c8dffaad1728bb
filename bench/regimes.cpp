// SPDX-License-Identifier: MIT
// The regime matrix of tests/integration/regimes.cpp on longer drives at the sensors' full
// resolution: one run of each regime with each map policy, reported as counters (KITTI metric
// on 10-80 m segments, ATE, median and p99 per-frame time, frames not trusted). The table in
// docs/benchmarks.md ("Regimes") comes from:
//   build/release/bench/bench_regimes --benchmark_counters_tabular=true
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>

#include <benchmark/benchmark.h>

#include "sim_regimes.hpp"

namespace {

using namespace fastlo;

template <class Map>
void run_regime(benchmark::State& state, const regime::Regime& r) {
  regime::Outcome o;
  for (auto _ : state) o = regime::run<Map>(r);
  state.counters["t_err_%"] = o.t_err_percent;
  state.counters["ate_m"] = o.ate_m;
  state.counters["median_ms"] = o.median_ms;
  state.counters["p99_ms"] = o.p99_ms;
  state.counters["untrusted_%"] = 100.0 * o.untrusted_share;
  state.counters["frames"] = static_cast<double>(o.frames);
  state.counters["path_m"] = o.path_m;
}

regime::Regime full(regime::Regime r) {
  r.azimuth_steps = 2000;
  r.prerender = true;
  return r;
}

void register_all() {
  const regime::Regime regimes[] = {
      full(regime::city_loop(400)),         full(regime::straight(300)),
      full(regime::zigzag(400)),            full(regime::highway(400)),
      full(regime::distorted_zigzag(400, true)), full(regime::distorted_zigzag(400, false)),
      full(regime::walk(1200))};
  for (const regime::Regime& r : regimes) {
    benchmark::RegisterBenchmark(("surfel/" + r.name).c_str(),
                                 [r](benchmark::State& s) {
                                   run_regime<correspondence::SurfelMap>(s, r);
                                 })
        ->Iterations(1)
        ->Unit(benchmark::kSecond);
    benchmark::RegisterBenchmark(("kdtree/" + r.name).c_str(),
                                 [r](benchmark::State& s) {
                                   run_regime<correspondence::KdTreePlaneMap>(s, r);
                                 })
        ->Iterations(1)
        ->Unit(benchmark::kSecond);
  }
}

const int kRegistered = (register_all(), 0);

}  // namespace
