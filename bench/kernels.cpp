// SPDX-License-Identifier: MIT
// Robust kernels: cost of weight() per residual, and of the PKO update per GN iteration and per
// frame, ours vs the reference reproduction, on n = 5000 residuals from the test mixture
// (80 % |N(0, 2 cm)|, 20 % U[0, 1 m]; KITTI registrations see ~5,000 residuals x ~4 iterations).
#include "../tests/unit/kernel_mixture.hpp"

#include <fastlo/kernel/cauchy.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/kernel/geman_mcclure.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/l2.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/kernel/pko_reference.hpp>
#include <fastlo/kernel/tukey.hpp>
#include <fastlo/kernel/welsch.hpp>

#include <benchmark/benchmark.h>

#include <vector>

using namespace fastlo::kernel;

namespace {

constexpr std::size_t kN = 5000;
constexpr int kIterations = 4;

/// 16 consecutive "frames": inlier sigma drifting by a few percent, fresh samples each.
const std::vector<std::vector<double>>& frames() {
  static const std::vector<std::vector<double>> f = [] {
    std::vector<std::vector<double>> out;
    for (int i = 0; i < 16; ++i)
      out.push_back(fastlo_test::residual_mixture(kN, 0.02 * (1.0 + 0.03 * (i % 5)), 0.2, 1.0,
                                                  1000 + static_cast<std::uint64_t>(i)).r);
    return out;
  }();
  return f;
}

/// Residuals of GN iteration `it` of a frame: the spread shrinks a little as the pose settles.
std::vector<std::vector<double>> iteration_residuals(const std::vector<double>& r) {
  std::vector<std::vector<double>> its;
  for (int it = 0; it < kIterations; ++it) {
    std::vector<double> v(r);
    const double f = 1.0 - 0.05 * it;
    for (double& x : v) x *= f;
    its.push_back(std::move(v));
  }
  return its;
}

template <class K>
void BM_weight(benchmark::State& state) {
  const auto& r = frames()[0];
  K k{};
  if constexpr (has_update_v<K>) k.update(r.data(), r.size(), 0);
  for (auto _ : state) {
    double s = 0.0;
    for (double v : r) s += k.weight(v);
    benchmark::DoNotOptimize(s);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * r.size()));
}
BENCHMARK_TEMPLATE(BM_weight, L2);
BENCHMARK_TEMPLATE(BM_weight, Huber);
BENCHMARK_TEMPLATE(BM_weight, Cauchy);
BENCHMARK_TEMPLATE(BM_weight, GemanMcClure);
BENCHMARK_TEMPLATE(BM_weight, Tukey);
BENCHMARK_TEMPLATE(BM_weight, Welsch);
BENCHMARK_TEMPLATE(BM_weight, Pko);
BENCHMARK_TEMPLATE(BM_weight, PkoCauchy);

/// One GN iteration's update: what the reference pays at every iteration.
void BM_PkoReference_update(benchmark::State& state) {
  const auto& f = frames();
  PkoReference k;
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& r = f[i++ % f.size()];
    k.update(r.data(), r.size(), 0);
    benchmark::DoNotOptimize(k.alpha());
  }
}
BENCHMARK(BM_PkoReference_update)->Unit(benchmark::kMicrosecond);

/// Our update on a new frame without history (first frame of a sequence).
void BM_Pko_update_cold(benchmark::State& state) {
  const auto& f = frames();
  Pko k;
  std::size_t i = 0;
  for (auto _ : state) {
    k.reset();
    const auto& r = f[i++ % f.size()];
    k.update(r.data(), r.size(), 0);
    benchmark::DoNotOptimize(k.alpha());
  }
}
BENCHMARK(BM_Pko_update_cold)->Unit(benchmark::kMicrosecond);

/// Our update on a new frame, warm-started from the previous one (the steady state).
void BM_Pko_update_warm(benchmark::State& state) {
  const auto& f = frames();
  Pko k;
  k.update(f[0].data(), f[0].size(), 0);
  std::size_t i = 1;
  double em = 0.0, cand = 0.0;
  for (auto _ : state) {
    const auto& r = f[i++ % f.size()];
    k.update(r.data(), r.size(), 0);
    em += k.last_stats().em_iterations;
    cand += k.last_stats().candidates_evaluated;
    benchmark::DoNotOptimize(k.alpha());
  }
  state.counters["em_iters"] = benchmark::Counter(em, benchmark::Counter::kAvgIterations);
  state.counters["js_evals"] = benchmark::Counter(cand, benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_Pko_update_warm)->Unit(benchmark::kMicrosecond);

/// A whole registration's kernel work: kIterations updates on a frame (ours: iteration 0 refits,
/// the later ones check the spread; the reference refits every time).
template <class K>
void BM_frame(benchmark::State& state) {
  std::vector<std::vector<std::vector<double>>> its;
  for (const auto& r : frames()) its.push_back(iteration_residuals(r));
  K k{};
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& fr = its[i++ % its.size()];
    for (int it = 0; it < kIterations; ++it) {
      k.update(fr[static_cast<std::size_t>(it)].data(), fr[static_cast<std::size_t>(it)].size(), it);
      benchmark::DoNotOptimize(k.alpha());
    }
  }
}
BENCHMARK_TEMPLATE(BM_frame, PkoReference)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_frame, Pko)->Unit(benchmark::kMicrosecond);

}  // namespace
