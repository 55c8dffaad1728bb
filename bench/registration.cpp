// SPDX-License-Identifier: MIT
// Registration core at KITTI density, on the real6 scans (../shared/data or FASTLO_DATA_DIR):
// the odometry runs scans 0-4 (deskew off, as for KITTI), then on scan 5
//  - BM_Lookup<Map>: one correspondence lookup per query point (the scan's registration source,
//    placed by the true pose, so lookups hit the map as they do in the last ICP iterations);
//  - BM_Register<Map>: one full registration of scan 5 against the map from the
//    constant-velocity guess (correspondences re-found every iteration);
//  - BM_RegisterPko<Map>/R: the same with PKO, warm from one registration before the timing,
//    with RegistrationConfig::reweight_iterations = R (0: one weighting per Gauss-Newton step);
//  - BM_Frame<Map>: one whole odometry frame (crop, downsample, register, map update) on a copy
//    of the odometry state, the copy excluded from the timing.
// Without the data the benchmarks report an error instead of a figure. Also, without data:
//  - BM_PlaneFit / BM_PlaneFitEigenDirect: fit_plane_from_moments (the maps' refit, once per
//    touched surfel cell or k-NN neighbourhood) against the same fit through Eigen's
//    SelfAdjointEigenSolver::computeDirect, which it replaced, on 4,096 synthetic patches.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/odometry/odometry.hpp>
#include <fastlo/point/types.hpp>

#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "bench_data.hpp"

using namespace fastlo;

namespace {

template <class Map>
struct Fixture {
  using Odo = Odometry<PointXYZI, Map, kernel::Huber>;
  std::vector<std::vector<PointXYZI>> scans;  // real6 000000-000005
  std::unique_ptr<Odo> odo;                   // state after scans 0-4
  Cloud source;                               // scan 5's registration source (sensor frame)
  Cloud queries;                              // the same, placed by the pose the odometry finds
  SE3d guess = SE3d::Identity();
  std::string error;

  /// A fresh odometry that has processed scans 0-4 (maps are not copyable: rebuilt each time).
  std::unique_ptr<Odo> after_five() const {
    typename Odo::Config cfg;
    cfg.pipeline.deskew = false;  // KITTI scans are motion-compensated
    auto o = std::make_unique<Odo>(cfg);
    for (int i = 0; i < 5; ++i) o->process(scans[i]);
    return o;
  }

  Fixture() {
    const std::filesystem::path dir = fastlo_bench::data_file("kitti/real6/velodyne");
    if (dir.empty()) {
      error = "KITTI real6 data not found (set FASTLO_DATA_DIR)";
      return;
    }
    for (int i = 0; i < 6; ++i) {
      char name[16];
      std::snprintf(name, sizeof name, "%06d.bin", i);
      scans.push_back(io::read_kitti_bin<PointXYZI>(dir / name));
    }
    odo = after_five();
    const std::vector<SE3d>& p = odo->poses();
    guess = p[4] * (se3::inverse(p[3]) * p[4]);  // constant velocity
    const std::unique_ptr<Odo> probe = after_five();
    probe->process(scans[5]);
    source = probe->source_points();
    const SE3d pose = probe->poses().back();
    for (const Vec3f& q : source)
      queries.push_back((pose * q.template cast<double>()).template cast<float>());
  }
  static const Fixture& get() {
    static const Fixture f;
    return f;
  }
};

template <class Map>
void BM_Lookup(benchmark::State& state) {
  const Fixture<Map>& f = Fixture<Map>::get();
  if (!f.error.empty()) return state.SkipWithError(f.error.c_str());
  const Map& map = f.odo->map();
  std::size_t hits = 0, total = 0;
  PlaneMatch m;
  for (auto _ : state) {
    for (const Vec3f& q : f.queries) {
      const bool ok = map.match(q, m);
      benchmark::DoNotOptimize(ok);
      hits += ok ? 1 : 0;
    }
    benchmark::DoNotOptimize(m);
    total += f.queries.size();
  }
  state.counters["us_per_query"] = benchmark::Counter(
      static_cast<double>(total) * 1e-6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["match_rate"] = static_cast<double>(hits) / static_cast<double>(total);
  state.counters["queries"] = static_cast<double>(f.queries.size());
}
BENCHMARK_TEMPLATE(BM_Lookup, correspondence::SurfelMap)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_Lookup, correspondence::KdTreePlaneMap)->Unit(benchmark::kMicrosecond);

template <class Map>
void BM_Register(benchmark::State& state) {
  const Fixture<Map>& f = Fixture<Map>::get();
  if (!f.error.empty()) return state.SkipWithError(f.error.c_str());
  const RegistrationConfig rc = f.odo->config().pipeline.registration;
  int iterations = 0;
  for (auto _ : state) {
    kernel::Huber k;
    const RegistrationResult r = register_point_to_plane(f.source, f.odo->map(), k, f.guess, rc);
    benchmark::DoNotOptimize(r.pose);
    iterations = r.iterations;
  }
  state.counters["iterations"] = iterations;
  state.counters["source_points"] = static_cast<double>(f.source.size());
}
BENCHMARK_TEMPLATE(BM_Register, correspondence::SurfelMap)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_Register, correspondence::KdTreePlaneMap)->Unit(benchmark::kMillisecond);

template <class Map>
void BM_RegisterPko(benchmark::State& state) {
  const Fixture<Map>& f = Fixture<Map>::get();
  if (!f.error.empty()) return state.SkipWithError(f.error.c_str());
  RegistrationConfig rc = f.odo->config().pipeline.registration;
  rc.reweight_iterations = static_cast<int>(state.range(0));
  kernel::Pko warm;  // its tables are built once; copies share them
  register_point_to_plane(f.source, f.odo->map(), warm, f.guess, rc);
  int iterations = 0;
  for (auto _ : state) {
    kernel::Pko k = warm;
    const RegistrationResult r = register_point_to_plane(f.source, f.odo->map(), k, f.guess, rc);
    benchmark::DoNotOptimize(r.pose);
    iterations = r.iterations;
  }
  state.counters["iterations"] = iterations;
}
BENCHMARK_TEMPLATE(BM_RegisterPko, correspondence::SurfelMap)
    ->ArgName("reweight")->Arg(0)->Arg(10)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_RegisterPko, correspondence::KdTreePlaneMap)
    ->ArgName("reweight")->Arg(0)->Arg(10)->Unit(benchmark::kMillisecond);

template <class Map>
void BM_Frame(benchmark::State& state) {
  const Fixture<Map>& f = Fixture<Map>::get();
  if (!f.error.empty()) return state.SkipWithError(f.error.c_str());
  FrameTiming sum;
  bool keyframe = false;
  for (auto _ : state) {
    state.PauseTiming();
    std::unique_ptr<typename Fixture<Map>::Odo> odo = f.after_five();
    state.ResumeTiming();
    const FrameResult r = odo->process(f.scans[5]);
    benchmark::DoNotOptimize(r.pose);
    sum.preprocess_ms += r.timing.preprocess_ms;
    sum.register_ms += r.timing.register_ms;
    sum.map_ms += r.timing.map_ms;
    keyframe = r.keyframe;
    state.PauseTiming();
    odo.reset();  // destroyed outside the timing
    state.ResumeTiming();
  }
  // The pipeline's own stage clocks (wall), averaged over the iterations.
  const double n = static_cast<double>(state.iterations());
  state.counters["preprocess_ms"] = sum.preprocess_ms / n;
  state.counters["register_ms"] = sum.register_ms / n;
  state.counters["map_ms"] = sum.map_ms / n;
  state.counters["keyframe"] = keyframe ? 1 : 0;
}
BENCHMARK_TEMPLATE(BM_Frame, correspondence::SurfelMap)->Unit(benchmark::kMillisecond)->Iterations(30);
BENCHMARK_TEMPLATE(BM_Frame, correspondence::KdTreePlaneMap)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(30);

/// Moments of 40-point patches: a random orientation, extents 0.5 / 0.3 m, 2 cm thick, about a
/// corner 1 m away (a surfel cell's moments are relative to its corner).
struct Patch {
  Vec3d sum;
  Mat3d outer;
};
const std::vector<Patch>& patches() {
  static const std::vector<Patch> p = [] {
    std::mt19937_64 rng(1);
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<Patch> out(4096);
    for (Patch& q : out) {
      const Mat3d r = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().matrix();
      q.sum.setZero();
      q.outer.setZero();
      for (int k = 0; k < 40; ++k) {
        const Vec3d x = r * Vec3d(0.5 * g(rng), 0.3 * g(rng), 0.02 * g(rng)) + Vec3d::Ones();
        q.sum += x;
        q.outer += x * x.transpose();
      }
    }
    return out;
  }();
  return p;
}

void BM_PlaneFit(benchmark::State& state) {
  const std::vector<Patch>& p = patches();
  for (auto _ : state)
    for (const Patch& q : p) benchmark::DoNotOptimize(fit_plane_from_moments(40.0, q.sum, q.outer));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * p.size()));
}
BENCHMARK(BM_PlaneFit)->Unit(benchmark::kMicrosecond);

/// The fit as it was: covariance by division, Eigen's closed form with all three eigenvectors.
void BM_PlaneFitEigenDirect(benchmark::State& state) {
  const std::vector<Patch>& p = patches();
  for (auto _ : state)
    for (const Patch& q : p) {
      PlaneFit f;
      f.centroid = q.sum / 40.0;
      Mat3d cov = q.outer / 40.0 - f.centroid * f.centroid.transpose();
      cov = 0.5 * (cov + cov.transpose());
      Eigen::SelfAdjointEigenSolver<Mat3d> es;
      es.computeDirect(cov);
      f.eigenvalues = es.eigenvalues().cwiseMax(0.0);
      f.normal = es.eigenvectors().col(0).normalized();
      f.valid = std::isfinite(f.normal.x()) && f.eigenvalues[2] > 0.0;
      benchmark::DoNotOptimize(f);
    }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * p.size()));
}
BENCHMARK(BM_PlaneFitEigenDirect)->Unit(benchmark::kMicrosecond);

}  // namespace
