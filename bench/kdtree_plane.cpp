// SPDX-License-Identifier: MIT
// KdTreePlaneMap timings: match() per query and insert() per keyframe.
//
// - KITTI: map = real scans 000000-000002 (ground-truth poses unknown: each scan is shifted by
//   the ~0.72 m forward motion per scan that independent ICP runs agree on), queries = 5,000
//   voxel-downsampled points of scan 000003. Falls back to the synthetic street when absent.
// - Street: a procedural town (ground, 30 m x 30 m x 12 m buildings on a 50 m grid, bushes),
//   scanned LiDAR-like (density ~ 1/range) in keyframes of 20,000 points every 1 m along x;
//   after 150 keyframes the map holds ~200k points within max_range = 100 m.
// Counters: us_per_query / ms_per_insert, match_rate (fraction of queries with a plane),
// map_points.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/io/kitti.hpp>

#include <benchmark/benchmark.h>
#include <tsl/robin_set.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "bench_data.hpp"

using fastlo::Cloud;
using fastlo::Vec3d;
using fastlo::Vec3f;
using fastlo::correspondence::KdTreePlaneMap;

namespace {

struct Rng {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform(double a = 0.0, double b = 1.0) {
    return a + (b - a) * static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0);
  }
  double normal() {
    const double u1 = std::max(uniform(), 1e-300), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
};

/// One point per 0.5 m voxel (the first), as a preprocessor would hand the map.
Cloud voxelize(const Cloud& in, double voxel) {
  tsl::robin_set<std::uint64_t, fastlo::PackedKeyHash> seen;
  Cloud out;
  for (const Vec3f& p : in) {
    const auto k = fastlo::voxel_key(p, 1.0 / voxel);
    if (fastlo::key_in_range(k) && seen.insert(fastlo::pack_key(k)).second) out.push_back(p);
  }
  return out;
}

/// A LiDAR-like keyframe of the procedural town, sensor at (x0, 0, 1.7).
Cloud street_keyframe(double x0, std::uint64_t seed, int n = 20000) {
  Rng rng{seed};
  Cloud pts;
  pts.reserve(static_cast<std::size_t>(n));
  auto in_building = [](double x, double y) {
    const double cx = std::floor(x / 50.0) * 50.0 + 25.0, cy = std::floor(y / 50.0) * 50.0 + 25.0;
    return std::abs(x - cx) < 15.0 && std::abs(y - cy) < 15.0;
  };
  auto add = [&](double x, double y, double z) {
    pts.push_back(Vec3d(x + 0.01 * rng.normal(), y + 0.01 * rng.normal(), z + 0.01 * rng.normal())
                      .cast<float>());
  };
  const int n_ground = n * 55 / 100, n_wall = n * 35 / 100;
  while (static_cast<int>(pts.size()) < n_ground) {  // density ~ 1 / range
    const double r = rng.uniform(3.0, 100.0), t = rng.uniform(0.0, 2.0 * M_PI);
    const double x = x0 + r * std::cos(t), y = r * std::sin(t);
    if (!in_building(x, y)) add(x, y, 0.0);
  }
  while (static_cast<int>(pts.size()) < n_ground + n_wall) {
    // A building face point, accepted with probability ~ 1 / range^2 beyond 15 m.
    const double bx = std::floor((x0 + rng.uniform(-100, 100)) / 50.0) * 50.0 + 25.0;
    const double by = std::floor(rng.uniform(-100, 100) / 50.0) * 50.0 + 25.0;
    const int face = static_cast<int>(rng.next() % 4);
    const double s = rng.uniform(-15, 15), z = rng.uniform(0, 12);
    const double x = bx + (face == 0 ? -15 : face == 1 ? 15 : s);
    const double y = by + (face == 2 ? -15 : face == 3 ? 15 : s);
    const double r = std::hypot(x - x0, y);
    if (r > 100.0 || rng.uniform() > std::min(1.0, 225.0 / (r * r))) continue;
    add(x, y, z);
  }
  while (static_cast<int>(pts.size()) < n) {  // bushes every 20 m on both kerbs
    const double bx = std::floor((x0 + rng.uniform(-60, 60)) / 20.0) * 20.0;
    const double by = (rng.next() % 2) ? 8.0 : -8.0;
    Vec3d d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1));
    if (d.norm() > 1.0) continue;
    add(bx + 1.5 * d.x(), by + 1.5 * d.y(), 1.6 + 1.5 * d.z());
  }
  return voxelize(pts, 0.5);
}

/// A steady-state street map: 150 keyframes, sensor ending at x = 150.
std::unique_ptr<KdTreePlaneMap> street_map(const KdTreePlaneMap::Config& cfg, int keyframes = 150) {
  auto map = std::make_unique<KdTreePlaneMap>(cfg);
  for (int f = 0; f < keyframes; ++f)
    map->insert(street_keyframe(f, 1000 + static_cast<std::uint64_t>(f)), Vec3d(f, 0, 1.7));
  return map;
}

struct KittiSet {
  std::vector<Cloud> scans;  // world frame (shifted), voxelised
  bool real = false;
};
const KittiSet& kitti() {
  static const KittiSet set = [] {
    KittiSet s;
    for (int i = 0; i < 4; ++i) {
      char name[64];
      std::snprintf(name, sizeof(name), "kitti/real6/velodyne/%06d.bin", i);
      const auto p = fastlo_bench::data_file(name);
      if (p.empty()) break;
      Cloud c = fastlo::io::read_kitti_bin<Vec3f>(p);
      for (Vec3f& q : c) q.x() += 0.72f * static_cast<float>(i);
      s.scans.push_back(voxelize(c, 0.5));
    }
    s.real = s.scans.size() == 4;
    if (!s.real) {
      s.scans.clear();
      for (int i = 0; i < 4; ++i) s.scans.push_back(street_keyframe(0.72 * i, 7 + i));
    }
    return s;
  }();
  return set;
}

Cloud pick_queries(const Cloud& src, std::size_t n, std::uint64_t seed) {
  Rng rng{seed};
  Cloud q;
  for (std::size_t i = 0; i < n; ++i) q.push_back(src[rng.next() % src.size()]);
  return q;
}

void run_queries(benchmark::State& state, const KdTreePlaneMap& map, const Cloud& queries) {
  std::size_t hits = 0, total = 0;
  fastlo::PlaneMatch m;
  for (auto _ : state) {
    for (const Vec3f& q : queries) {
      const bool ok = map.match(q, m);
      benchmark::DoNotOptimize(ok);
      hits += ok ? 1 : 0;
    }
    total += queries.size();
    benchmark::DoNotOptimize(m);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(total));
  state.counters["us_per_query"] = benchmark::Counter(
      static_cast<double>(total) * 1e-6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["match_rate"] = static_cast<double>(hits) / static_cast<double>(total);
  state.counters["map_points"] = static_cast<double>(map.size());
  state.counters["chunks"] = static_cast<double>(map.chunk_count());
}

/// Args: cache_planes, leaf_size, k.
void BM_MatchKitti(benchmark::State& state) {
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = state.range(0) != 0;
  cfg.leaf_size = static_cast<int>(state.range(1));
  cfg.k = static_cast<int>(state.range(2));
  const KittiSet& set = kitti();
  KdTreePlaneMap map(cfg);
  for (int i = 0; i < 3; ++i) map.insert(set.scans[i], Vec3d(0.72 * i, 0, 0));
  if (!set.real) state.SetLabel("synthetic (KITTI data absent)");
  run_queries(state, map, pick_queries(set.scans[3], 5000, 42));
}
BENCHMARK(BM_MatchKitti)
    ->ArgNames({"cache", "leaf", "k"})
    ->Args({1, 8, 5})
    ->Args({1, 16, 5})
    ->Args({1, 32, 5})
    ->Args({0, 16, 5})
    ->Args({1, 16, 8})
    ->Args({0, 16, 8});

/// Args: cache_planes, leaf_size. Map ~200k points.
void BM_MatchStreet(benchmark::State& state) {
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = state.range(0) != 0;
  cfg.leaf_size = static_cast<int>(state.range(1));
  const auto map = street_map(cfg);
  const Cloud next = street_keyframe(150.0, 5000);
  run_queries(state, *map, pick_queries(next, 5000, 43));
}
BENCHMARK(BM_MatchStreet)
    ->ArgNames({"cache", "leaf"})
    ->Args({1, 8})
    ->Args({1, 16})
    ->Args({1, 32})
    ->Args({0, 16})
    ->Unit(benchmark::kMicrosecond);

/// One keyframe (20k points, ~0.5 m voxels) into the ~200k-point street map; the sensor keeps
/// moving 1 m per iteration, so every iteration is a realistic steady-state keyframe.
/// Args: cache_planes, rebuild_pending, k.
void BM_InsertStreet(benchmark::State& state) {
  KdTreePlaneMap::Config cfg;
  cfg.cache_planes = state.range(0) != 0;
  cfg.rebuild_pending = static_cast<int>(state.range(1));
  cfg.k = static_cast<int>(state.range(2));
  auto map = street_map(cfg);
  int f = 150;
  std::size_t points = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const Cloud kf = street_keyframe(f, 1000 + static_cast<std::uint64_t>(f));
    points += kf.size();
    state.ResumeTiming();
    map->insert(kf, Vec3d(f, 0, 1.7));
    ++f;
  }
  state.counters["ms_per_insert"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * 1e-3,
      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["keyframe_points"] =
      static_cast<double>(points) / static_cast<double>(state.iterations());
  state.counters["map_points"] = static_cast<double>(map->size());
}
BENCHMARK(BM_InsertStreet)
    ->ArgNames({"cache", "pending", "k"})
    ->Args({1, 16, 5})
    ->Args({1, 32, 5})
    ->Args({1, 64, 5})
    ->Args({1, 32, 8})
    ->Args({0, 32, 5})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(60);

// ---- Baselines: what the reference's KD mode does, on the same maps and queries ----------

struct FlatCloud {
  const Cloud* pts;
  std::size_t kdtree_get_point_count() const { return pts->size(); }
  float kdtree_get_pt(std::uint32_t i, std::size_t d) const { return (*pts)[i][d]; }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using FlatTree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<float, FlatCloud, float, std::uint32_t>, FlatCloud, 3,
    std::uint32_t>;

/// One tree over the whole map, 5-NN + PCA plane per query (the reference's per-query work).
void run_reference_queries(benchmark::State& state, const Cloud& map_pts, const Cloud& queries) {
  FlatCloud fc{&map_pts};
  FlatTree tree(3, fc, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  std::size_t hits = 0, total = 0;
  for (auto _ : state) {
    for (const Vec3f& q : queries) {
      std::uint32_t idx[5];
      float d2[5];
      const std::size_t n = tree.knnSearch(q.data(), 5, idx, d2);
      if (n < 5 || d2[4] > 1.0f) continue;
      Vec3d sum = Vec3d::Zero();
      fastlo::Mat3d outer = fastlo::Mat3d::Zero();
      const Vec3d ref = map_pts[idx[0]].cast<double>();
      for (int j = 0; j < 5; ++j) {
        const Vec3d d = map_pts[idx[j]].cast<double>() - ref;
        sum += d;
        outer += d * d.transpose();
      }
      const fastlo::PlaneFit f = fastlo::fit_plane_from_moments(5.0, sum, outer);
      benchmark::DoNotOptimize(f);
      hits += f.valid ? 1 : 0;
    }
    total += queries.size();
  }
  state.counters["us_per_query"] = benchmark::Counter(
      static_cast<double>(total) * 1e-6, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["match_rate"] = static_cast<double>(hits) / static_cast<double>(total);
  state.counters["map_points"] = static_cast<double>(map_pts.size());
}

void BM_ReferenceMatchKitti(benchmark::State& state) {
  const KittiSet& set = kitti();
  KdTreePlaneMap map;
  for (int i = 0; i < 3; ++i) map.insert(set.scans[i], Vec3d(0.72 * i, 0, 0));
  run_reference_queries(state, map.points(), pick_queries(set.scans[3], 5000, 42));
}
BENCHMARK(BM_ReferenceMatchKitti);

void BM_ReferenceMatchStreet(benchmark::State& state) {
  const auto map = street_map({});
  run_reference_queries(state, map->points(), pick_queries(street_keyframe(150.0, 5000), 5000, 43));
}
BENCHMARK(BM_ReferenceMatchStreet)->Unit(benchmark::kMicrosecond);

/// The reference's map update in KD mode: rebuild one tree over the whole map per keyframe.
void BM_ReferenceRebuildStreet(benchmark::State& state) {
  const auto map = street_map({});
  const Cloud pts = map->points();
  FlatCloud fc{&pts};
  for (auto _ : state) {
    FlatTree tree(3, fc, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    benchmark::DoNotOptimize(tree.root_node);
  }
  state.counters["ms_per_rebuild"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * 1e-3,
      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["map_points"] = static_cast<double>(pts.size());
}
BENCHMARK(BM_ReferenceRebuildStreet)->Unit(benchmark::kMillisecond);

}  // namespace
