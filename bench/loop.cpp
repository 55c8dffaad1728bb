// SPDX-License-Identifier: MIT
// Loop closure: descriptor computation, candidate retrieval, pose-graph optimisation.
#include <fastlo/loop/lidar_iris.hpp>
#include <fastlo/loop/loop_detector.hpp>
#include <fastlo/loop/pose_graph.hpp>
#include <fastlo/loop/scan_context.hpp>

#include <benchmark/benchmark.h>

#include "../tests/unit/loop_scene.hpp"

#include <random>

using namespace fastlo;
using namespace fastlo::loop;

namespace {

const Cloud& scan_cloud(bool dense) {
  static const loop_scene::Scene scene = loop_scene::random_scene(42);
  static const Cloud sparse = loop_scene::scan(scene, SE3d::Identity(), loop_scene::sparse_lidar());
  static const Cloud full = loop_scene::scan(scene, SE3d::Identity(), loop_scene::dense_lidar());
  return dense ? full : sparse;
}

template <class Policy>
void BM_descriptor(benchmark::State& state) {
  const Cloud& cloud = scan_cloud(state.range(0) != 0);
  const Policy policy;
  for (auto _ : state) {
    auto d = policy.compute(cloud);
    benchmark::DoNotOptimize(d);
  }
  state.counters["points"] = static_cast<double>(cloud.size());
}

template <class Policy>
void BM_compare(benchmark::State& state) {
  const Policy policy;
  const auto a = policy.compute(scan_cloud(false));
  const auto b = policy.compute(loop_scene::rotate_yaw(scan_cloud(false), 1.0));
  for (auto _ : state) benchmark::DoNotOptimize(policy.compare(a, b));
}

/// A detector holding n keyframes: 40 distinct ray-cast places, each added at several yaws, so
/// keys and descriptors vary like a real map's (retrieval cost does not depend on content).
template <class Policy>
LoopDetector<Policy> make_detector(std::size_t n) {
  const Policy policy;
  const loop_scene::Scene scene = loop_scene::street_scene(7);
  const auto path = loop_scene::street_path(10.0, 1.0);
  std::vector<typename Policy::Descriptor> base;
  for (std::size_t i = 0; i < 40 && i < path.size(); ++i) {
    base.push_back(policy.compute(loop_scene::scan(scene, path[i], loop_scene::sparse_lidar())));
  }
  LoopDetector<Policy> det(policy);
  for (std::size_t i = 0; i < n; ++i) {
    SE3d pose = SE3d::Identity();
    pose.translation() = Vec3d(static_cast<double>(i), 0.0, 0.0);
    det.add_descriptor(base[i % base.size()], pose);
  }
  return det;
}

template <class Policy>
void BM_retrieval(benchmark::State& state) {
  const auto det = make_detector<Policy>(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(det.query_last());
  state.counters["keyframes"] = static_cast<double>(det.size());
}

/// A 5,000-node drive (a pose every metre around a 600 m block, several laps) with odometry
/// drift and ~300 loop edges, 5 of them false.
PoseGraph make_graph(int nodes, int loops) {
  std::mt19937 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  auto noise = [&](double st, double sr) {
    Vec6d xi;
    xi << st * n(rng), st * n(rng), st * n(rng), sr * n(rng), sr * n(rng), sr * n(rng);
    return se3::exp(xi);
  };
  const auto gt = loop_scene::street_path(1.0, nodes / 400.0, 120.0, 80.0);
  PoseGraph g;
  const Mat6d odom_info = information_from_sigmas(0.02, 0.001);
  const Mat6d loop_info = information_from_sigmas(0.05, 0.005);
  g.add_node(gt[0]);
  Vec6d bias = Vec6d::Zero();
  bias[5] = 0.0005;
  for (int k = 1; k < nodes; ++k) {
    const SE3d z = se3::inverse(gt[static_cast<std::size_t>(k - 1)]) *
                   gt[static_cast<std::size_t>(k)] * noise(0.01, 0.0005) * se3::exp(bias);
    g.add_node(g.pose(static_cast<std::size_t>(k - 1)) * z);
    g.add_edge(static_cast<std::size_t>(k - 1), static_cast<std::size_t>(k), z, odom_info);
  }
  std::uniform_int_distribution<int> pick(400, nodes - 1);
  for (int l = 0; l < loops; ++l) {
    const int j = pick(rng);
    const int i = j % 400 + 400 * static_cast<int>(std::uniform_int_distribution<int>(0, j / 400 - 1)(rng));
    SE3d z = se3::inverse(gt[static_cast<std::size_t>(i)]) * gt[static_cast<std::size_t>(j)] *
             noise(0.05, 0.005);
    if (l % 60 == 0) z.translation() += Vec3d(8.0, -5.0, 0.0);  // a few false loops
    g.add_edge(static_cast<std::size_t>(i), static_cast<std::size_t>(j), z, loop_info, true);
  }
  g.fix(0);
  return g;
}

void BM_pose_graph(benchmark::State& state) {
  const PoseGraph base = make_graph(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  int iterations = 0;
  bool converged = true;
  for (auto _ : state) {
    state.PauseTiming();
    PoseGraph g = base;
    state.ResumeTiming();
    const auto r = g.optimize();
    iterations = r.iterations;
    converged = converged && r.converged();
    benchmark::DoNotOptimize(g.pose(1));
  }
  state.counters["iterations"] = iterations;
  state.counters["converged"] = converged ? 1.0 : 0.0;
}

}  // namespace

BENCHMARK_TEMPLATE(BM_descriptor, ScanContext)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_descriptor, LidarIris)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_compare, ScanContext)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_compare, LidarIris)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_retrieval, ScanContext)->Arg(1000)->Arg(5000)->Unit(benchmark::kMicrosecond);
BENCHMARK_TEMPLATE(BM_retrieval, LidarIris)->Arg(1000)->Arg(5000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_pose_graph)->Args({5000, 300})->Unit(benchmark::kMillisecond);
