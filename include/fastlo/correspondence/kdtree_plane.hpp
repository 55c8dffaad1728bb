// SPDX-License-Identifier: MIT
#pragma once
/// KdTreePlaneMap: the k-nearest-neighbour plane policy, on nanoflann 1.4.3 KD-trees.
///
/// What it answers: for a query q, the plane fitted by PCA to the k map points nearest q's
/// nearest map point (the classic LOAM / FAST-LIO "k-NN plane", no voxel quantisation of the
/// surface), with the same quality semantics as SurfelMap: quality = planarity (l1 - l0) / l2
/// (ascending eigenvalues, Surfel-LIO arXiv 2512.03397), non-planar neighbourhoods rejected.
///
/// Why it is not one tree rebuilt per keyframe (what the reference does, ~22 ms a frame):
/// - Storage: one point per `voxel_size` voxel (the first one seen), so re-observed surfaces
///   do not grow the map and insert() is a hash-set test per point.
/// - Chunks: the map is cut into cubes of edge `chunk_size`; each owns a static nanoflann tree
///   over its first `built` points plus a short unindexed tail of at most `rebuild_pending`
///   newer points that queries scan linearly. A chunk's tree is rebuilt only when its tail
///   overflows, so a keyframe costs the rebuild of the chunks that received many new points,
///   not of the whole map. After each build the chunk's arrays are permuted into the tree's
///   leaf order (nanoflann's public vAcc becomes the identity), so a leaf is contiguous memory.
/// - Planes are cached per map point (`cache_planes`, default): at insert time every new point
///   gets its k-NN plane, and every older point whose k-NN ball the new point entered (found
///   among the new point's own 2k neighbours, using the cached k-th neighbour distance) is
///   refitted. For k <= kMaxListK every point keeps its k nearest (positions and distances, 16
///   bytes each): the new point is merged into that list and the plane refitted from it, with
///   no search (the searches were half of a KITTI keyframe's map update). Lists that may name
///   a pruned point are dropped, and those points are refitted by a bounded search instead.
///   match() is then one bounded 1-NN search plus a table read. With
///   `cache_planes = false` match() runs the k-NN search and the 3x3 eigen solve
///   (fit_plane_from_moments) itself: exact for the query, ~3x slower.
///
/// Neighbour searches cross chunk faces: the query's own chunk is searched first, then each
/// adjacent chunk whose face (and tight bounding box) is nearer than the current k-th distance;
/// `chunk_size` must therefore be >= `max_neighbor_distance`.
///
/// Pruning, at the start of insert(): chunks whose bounding box lies wholly beyond `max_range`
/// of the new sensor origin are dropped (cost O(number of chunks), independent of the number of
/// points); chunks straddling the range sphere are filtered point by point and re-indexed (cost
/// O(points in those chunks)). Incoming points beyond `max_range` are not inserted. So after
/// insert() no map point is farther than max_range from the latest origin.
///
/// Determinism: no hash-table iteration order reaches a result; the same inserts in the same
/// order give bit-identical matches. The class is move-only (the trees reference their chunk).
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/map_revision.hpp>
#include <fastlo/detail/voxel_hash_map.hpp>

#include <nanoflann.hpp>
#include <tsl/robin_map.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace fastlo::correspondence {

/// KdTreePlaneMap's configuration (a plain aggregate; defaults suit KITTI HDL-64 at 10 Hz).
struct KdTreePlaneMapConfig {
  /// Map points are voxel-downsampled: at most one point (the first seen) per voxel of this edge.
  double voxel_size = 0.5;
  /// Points farther than this from the latest sensor origin are pruned (metres).
  double max_range = 100.0;
  /// Neighbours per plane fit (3 <= k <= KdTreePlaneMap::kMaxK).
  int k = 5;
  /// All k neighbours must lie within this of the point they are searched around, and a query
  /// within this of its nearest map point (metres).
  double max_neighbor_distance = 1.0;
  /// Planarity test on the eigenvalues l0 <= l1 <= l2 of the neighbours' covariance:
  /// thickness sqrt(l0) <= max_plane_thickness (metres), flatness sqrt(l0 / l1) <= max_flatness
  /// (the normal's tilt uncertainty, ~ noise / extent; rejects blobs and, noise-aware, collinear
  /// sets whose l1 is noise-sized) and (l1 - l0) / l2 >= min_planarity. With k = 5 the latter
  /// does not separate blobs from planes (measured: floor and ball have the same distribution,
  /// median ~0.35), so it defaults to 0 and flatness does the work; quality reports it anyway.
  /// max_flatness 0.15 (it was 0.2): a corner neighbourhood (floor and wall points) that passes
  /// at 0.2 answers with a tilted plane. Simulated HDL-64 drive, 400 frames: KITTI t_err 0.0083
  /// -> 0.0054 %, ATE 4.0 -> 3.4 mm; corridor roll/pitch 0.109 -> 0.066 deg. 0.1 (the
  /// SurfelMap's) is better still on the simulation (0.0047 %) but moves the real6 steps 3.7 cm
  /// away from the SurfelMap's (docs/benchmarks.md).
  double max_plane_thickness = 0.1;
  double max_flatness = 0.15;
  double min_planarity = 0.0;
  /// Weak planes: a neighbourhood that fails the tests above but has planarity >=
  /// weak_min_planarity is still used, with quality planarity * min(1, max_plane_thickness^2 /
  /// l0) * weak_weight and PlaneMatch::planar = false (see SurfelMapConfig). 0 (the default)
  /// disables: unlike a 1.5 m surfel cell, a k = 5 neighbourhood that fails these tests is mostly
  /// an edge or a corner whose normal is noise (measured with weak_weight 1: noise-free recovery
  /// error 1.04 mm instead of < 1 mm; Tukey under biased outliers worse than L2).
  double weak_weight = 0.0;
  double weak_min_planarity = 0.1;
  /// Edge of the cubic chunks that own one KD-tree each (metres; rounded to a whole number of
  /// voxels, >= max_neighbor_distance).
  double chunk_size = 8.0;
  /// nanoflann leaf size (see bench/kdtree_plane.cpp for the measured optimum).
  int leaf_size = 16;
  /// A chunk's tree is rebuilt once more than this many points wait, unindexed, in its tail.
  int rebuild_pending = 32;
  /// Cache one plane per map point at insert time (fast match) instead of fitting per query.
  bool cache_planes = true;
};

namespace detail::kdtree_plane {

/// CachedPlane::listed of a point without a neighbour list.
inline constexpr std::uint8_t kNoList = 0xff;

/// Plane cached for one map point. quality < 0: no valid plane.
struct CachedPlane {
  float nx = 0.0f, ny = 0.0f, nz = 1.0f;
  float quality = -1.0f;
  double offset = 0.0;
  /// Squared distance of the k-th neighbour of the fit (max_neighbor_distance^2 when fewer
  /// than k were found): a new point nearer than this changes the fit.
  float reach2 = 0.0f;
  std::uint8_t state = 0;
  std::uint8_t planar = 1;  // 0: a weak plane (KdTreePlaneMapConfig::weak_weight)
  /// Entries of the point's neighbour list (Chunk::nbrs), or kNoList: none kept, or one that
  /// may name a pruned point.
  std::uint8_t listed = kNoList;
};
enum PlaneState : std::uint8_t { kFitted = 0, kNew = 1, kFresh = 2, kStale = 3 };

/// One entry of a map point's neighbour list: a neighbour and its squared distance.
struct Neighbour {
  Vec3f p;
  float d2;
};

/// nanoflann dataset adaptor over the indexed prefix of a chunk's points.
struct ChunkCloud {
  const Vec3f* data = nullptr;
  std::size_t n = 0;
  std::size_t kdtree_get_point_count() const { return n; }
  float kdtree_get_pt(std::uint32_t i, std::size_t d) const { return data[i][d]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<float, ChunkCloud, float, std::uint32_t>, ChunkCloud, 3,
    std::uint32_t>;

struct Chunk {
  VoxelKey key;
  /// [0, built) in tree leaf order, [built, size) the unindexed tail.
  Cloud points;
  std::vector<CachedPlane> planes;
  /// Point i's k nearest (nearest first) at nbrs[i * k, i * k + planes[i].listed), when the map
  /// keeps neighbour lists (KdTreePlaneMap::kMaxListK).
  std::vector<Neighbour> nbrs;
  std::uint32_t built = 0;
  Vec3f lo = Vec3f::Constant(std::numeric_limits<float>::max());
  Vec3f hi = Vec3f::Constant(std::numeric_limits<float>::lowest());
  bool touched = false;   // received new points in the current insert()
  bool rebuilt = false;   // re-indexed in the current insert()
  ChunkCloud cloud;       // the tree keeps a reference: a Chunk never moves (held by unique_ptr)
  std::unique_ptr<Tree> tree;

  void expand(const Vec3f& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  void recompute_box() {
    lo = Vec3f::Constant(std::numeric_limits<float>::max());
    hi = Vec3f::Constant(std::numeric_limits<float>::lowest());
    for (const Vec3f& p : points) expand(p);
  }
  /// Squared distance from q to the tight bounding box (0 inside).
  float box_dist2(const float* q) const {
    float d2 = 0.0f;
    for (int a = 0; a < 3; ++a) {
      const float e = std::max({lo[a] - q[a], 0.0f, q[a] - hi[a]});
      d2 += e * e;
    }
    return d2;
  }
};

/// The nearest point within an initial radius (nanoflann ResultSet interface), over several
/// chunks; `current` names the chunk being searched.
struct NearestSet {
  float d1;  // squared distance; the radius while unfilled
  std::uint32_t i1 = 0;
  const Chunk* c1 = nullptr;
  const Chunk* current = nullptr;
  explicit NearestSet(float radius2) : d1(radius2) {}
  std::size_t size() const { return c1 != nullptr ? 1 : 0; }
  bool full() const { return true; }
  float worstDist() const { return d1; }
  bool addPoint(float d, std::uint32_t i) {
    if (d < d1) {
      d1 = d;
      i1 = i;
      c1 = current;
    }
    return true;
  }
};

/// The two nearest points within an initial radius (nanoflann ResultSet interface), over several
/// chunks; `current` names the chunk being searched. A point offered twice (a warm start's seed
/// found again by the search) is kept once.
struct Nearest2Set {
  float d1, d2;  // squared distances, d1 <= d2; the radius while unfilled
  std::uint32_t i1 = 0, i2 = 0;
  const Chunk* c1 = nullptr;
  const Chunk* c2 = nullptr;
  const Chunk* current = nullptr;
  explicit Nearest2Set(float radius2) : d1(radius2), d2(radius2) {}
  std::size_t size() const { return (c1 != nullptr ? 1 : 0) + (c2 != nullptr ? 1 : 0); }
  bool full() const { return true; }
  float worstDist() const { return d2; }
  bool addPoint(float d, std::uint32_t i) {
    if (!(d < d2) || (i == i1 && current == c1)) return true;
    if (d < d1) {
      d2 = d1;
      i2 = i1;
      c2 = c1;
      d1 = d;
      i1 = i;
      c1 = current;
    } else {
      d2 = d;
      i2 = i;
      c2 = current;
    }
    return true;
  }
};

/// Bounded k-NN result set that accumulates over several chunks (nanoflann ResultSet
/// interface); `current` names the chunk being searched.
template <int MaxK>
struct KnnSet {
  int k;
  float radius2;
  int count = 0;
  const Chunk* current = nullptr;
  float d2[MaxK];
  const Chunk* chunk[MaxK];
  std::uint32_t index[MaxK];
  KnnSet(int k_, float radius2_) : k(k_), radius2(radius2_) {}
  std::size_t size() const { return static_cast<std::size_t>(count); }
  bool full() const { return count == k; }
  float worstDist() const { return count < k ? radius2 : d2[k - 1]; }
  bool addPoint(float d, std::uint32_t i) {
    if (!(d < worstDist())) return true;
    int j = count < k ? count++ : k - 1;
    for (; j > 0 && d2[j - 1] > d; --j) {
      d2[j] = d2[j - 1];
      chunk[j] = chunk[j - 1];
      index[j] = index[j - 1];
    }
    d2[j] = d;
    chunk[j] = current;
    index[j] = i;
    return true;
  }
};

}  // namespace detail::kdtree_plane

class KdTreePlaneMap {
 public:
  using Config = KdTreePlaneMapConfig;
  /// Upper bound on Config::k (fixed-size result sets keep match() allocation-free).
  static constexpr int kMaxK = 32;
  /// With cache_planes and k up to this, every map point keeps its k nearest neighbours
  /// (16 bytes each), so that a new point entering its k-NN ball refits it without a search.
  static constexpr int kMaxListK = 8;

  explicit KdTreePlaneMap(const Config& cfg = {}) : cfg_(cfg) {
    auto fail = [](const std::string& what) {
      throw std::invalid_argument(
          "fastlo::correspondence::KdTreePlaneMap (correspondence/kdtree_plane.hpp): Config::" +
          what);
    };
    auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
    if (!positive(cfg_.voxel_size)) fail("voxel_size must be > 0");
    if (!positive(cfg_.max_range)) fail("max_range must be > 0");
    if (cfg_.k < 3 || cfg_.k > kMaxK) fail("k must be in [3, 32], got " + std::to_string(cfg_.k));
    if (!positive(cfg_.max_neighbor_distance)) fail("max_neighbor_distance must be > 0");
    if (!positive(cfg_.max_plane_thickness)) fail("max_plane_thickness must be > 0");
    if (!positive(cfg_.max_flatness)) fail("max_flatness must be > 0");
    if (!(cfg_.min_planarity >= 0.0 && cfg_.min_planarity <= 1.0))
      fail("min_planarity must be in [0, 1]");
    if (cfg_.leaf_size < 1) fail("leaf_size must be >= 1");
    if (cfg_.rebuild_pending < 0) fail("rebuild_pending must be >= 0");
    if (!positive(cfg_.chunk_size)) fail("chunk_size must be > 0");
    inv_voxel_ = 1.0 / cfg_.voxel_size;
    const double vpc = std::max(1.0, std::round(cfg_.chunk_size / cfg_.voxel_size));
    if (vpc > 65536.0) fail("chunk_size / voxel_size must be <= 65536");
    vpc_ = static_cast<std::int32_t>(vpc);
    vpc_div_ = FloorDivider(vpc_);
    chunk_edge_ = vpc * cfg_.voxel_size;
    if (chunk_edge_ < cfg_.max_neighbor_distance)
      fail("chunk_size (rounded to whole voxels) must be >= max_neighbor_distance");
    radius2_ = static_cast<float>(cfg_.max_neighbor_distance * cfg_.max_neighbor_distance);
    list_k_ = cfg_.cache_planes && cfg_.k <= kMaxListK ? cfg_.k : 0;
  }

  KdTreePlaneMap(const KdTreePlaneMap&) = delete;
  KdTreePlaneMap& operator=(const KdTreePlaneMap&) = delete;
  KdTreePlaneMap(KdTreePlaneMap&&) noexcept = default;
  KdTreePlaneMap& operator=(KdTreePlaneMap&&) noexcept = default;
  ~KdTreePlaneMap() = default;

  const Config& config() const { return cfg_; }

  /// Size the voxel set for `points` map points now, so that a growing map does not rehash it
  /// in the middle of a frame (see SurfelMap::reserve). Odometry calls this at construction.
  void reserve(std::size_t points) { voxels_.reserve(points); }

  /// Add a keyframe's points (world frame): prune beyond max_range of sensor_origin, keep the
  /// first point of every new voxel, re-index overflowing chunks, fit the affected planes.
  /// Non-finite points are skipped. Throws std::invalid_argument for a non-finite origin.
  void insert(const Cloud& world_points, const Vec3d& sensor_origin) {
    if (!sensor_origin.allFinite())
      throw std::invalid_argument(
          "fastlo::correspondence::KdTreePlaneMap::insert (correspondence/kdtree_plane.hpp): "
          "sensor_origin is not finite");
    revision_.renew();
    prune(sensor_origin);
    append(world_points, sensor_origin);
    for (auto& c : chunks_) {
      c->cloud.data = c->points.data();
      c->rebuilt = false;
      if (c->points.size() - c->built > static_cast<std::size_t>(cfg_.rebuild_pending))
        rebuild(*c);
    }
    if (cfg_.cache_planes) refit_planes();
    for (auto& c : chunks_) c->touched = false;
  }

  /// What the last search of one source point found (see correspondence/concept.hpp): its two
  /// nearest map points and the nearest one's plane. The next query of that point is answered
  /// without a search when it lies within `safe` of the searched one: by the triangle inequality
  /// the nearest point cannot have changed (nor left the search radius) while the query moved
  /// less than half the gap between the nearest and second-nearest distance. Otherwise the
  /// search starts bounded by the two points' distances, so it prunes from the first node on.
  /// Either way match() finds the same nearest point as a fresh search; only among points at
  /// exactly the same distance may it keep the previous one. Valid while the map is not changed.
  struct MatchCache {
    const detail::kdtree_plane::Chunk* chunk = nullptr;   // the nearest point (none: nullptr)
    const detail::kdtree_plane::Chunk* chunk2 = nullptr;  // the second nearest
    std::uint32_t index = 0, index2 = 0;
    float q[3] = {0.0f, 0.0f, 0.0f};  // the searched query
    float safe2 = -1.0f;              // squared radius of the search-free ball around q
    detail::kdtree_plane::CachedPlane plane;  // the nearest point's
  };

  /// The plane of the k-NN neighbourhood at q, or false when q is farther than
  /// max_neighbor_distance from the map or the neighbourhood is not planar.
  bool match(const Vec3f& q, PlaneMatch& out) const {
    if (chunks_.empty() || !q.allFinite()) return false;
    if (cfg_.cache_planes) {
      detail::kdtree_plane::NearestSet best(radius2_);
      search(q, best);
      return best.c1 != nullptr && from_plane(best.c1->planes[best.i1], out);
    }
    detail::kdtree_plane::KnnSet<kMaxK> knn(cfg_.k, radius2_);
    search(q, knn);
    detail::kdtree_plane::CachedPlane pl;
    return fit(knn, pl) && from_plane(pl, out);
  }

  /// match(q, out), answered from `cache` when q is near enough to its last search, else
  /// searched with the bound the cache gives (and the cache updated).
  bool match(const Vec3f& q, PlaneMatch& out, MatchCache& cache) const {
    if (!cfg_.cache_planes || chunks_.empty() || !q.allFinite()) return match(q, out);
    if (squared_distance(q.data(), cache.q) < cache.safe2) return from_plane(cache.plane, out);
    detail::kdtree_plane::Nearest2Set best(radius2_);
    auto seed = [&](const detail::kdtree_plane::Chunk* c, std::uint32_t i) {
      if (c == nullptr) return;
      best.current = c;
      best.addPoint(squared_distance(c->points[i].data(), q.data()), i);
    };
    seed(cache.chunk, cache.index);
    seed(cache.chunk2, cache.index2);
    search(q, best);
    cache.chunk = best.c1;
    cache.index = best.i1;
    cache.chunk2 = best.c2;
    cache.index2 = best.i2;
    std::copy(q.data(), q.data() + 3, cache.q);
    cache.safe2 = -1.0f;
    if (best.c1 == nullptr) return false;
    cache.plane = best.c1->planes[best.i1];
    // Half the gap between the two nearest distances (the second capped by the search
    // radius), less a margin far above float rounding of these distances.
    const float r1 = std::sqrt(best.d1), r2 = std::sqrt(best.d2);
    const float safe = 0.5f * (r2 - r1) - 1e-5f * (1.0f + r2);
    if (safe > 0.0f) cache.safe2 = safe * safe;
    return from_plane(cache.plane, out);
  }

  /// Number of stored map points (occupied voxels).
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  /// Renewed by every change of the map (correspondence/concept.hpp).
  std::uint64_t revision() const { return revision_.value(); }
  /// Number of chunks (each with its own tree), for inspection and benchmarks.
  std::size_t chunk_count() const { return chunks_.size(); }
  void clear() {
    chunks_.clear();
    chunk_index_.clear();
    voxels_.clear();
    size_ = 0;
    revision_.renew();
  }

  /// The map points (world frame), chunk by chunk in creation order, e.g. for export.
  Cloud points() const {
    Cloud out;
    out.reserve(size_);
    for (const auto& c : chunks_) out.insert(out.end(), c->points.begin(), c->points.end());
    return out;
  }

 private:
  using Chunk = detail::kdtree_plane::Chunk;
  using CachedPlane = detail::kdtree_plane::CachedPlane;
  template <int N>
  using KnnSet = detail::kdtree_plane::KnnSet<N>;

  const Chunk* find_chunk(std::int32_t x, std::int32_t y, std::int32_t z) const {
    const VoxelKey k{x, y, z};
    if (!key_in_range(k)) return nullptr;
    const auto it = chunk_index_.find(pack_key(k));
    return it == chunk_index_.end() ? nullptr : chunks_[it->second].get();
  }

  /// Calls search(chunk) on q's own chunk, then on every adjacent chunk whose face is nearer
  /// than bound() (which the searches shrink). Neighbours beyond one chunk are never needed
  /// because bound() <= max_neighbor_distance^2 <= chunk edge^2.
  template <class Bound, class Search>
  void visit(const Vec3f& q, Bound&& bound, Search&& search) const {
    const VoxelKey vk = voxel_key(q, inv_voxel_);
    if (!key_in_range(vk)) return;
    const std::int32_t cx = vpc_div_(vk.x), cy = vpc_div_(vk.y), cz = vpc_div_(vk.z);
    if (const Chunk* c = find_chunk(cx, cy, cz)) search(*c);
    // Squared distances from q to the lower / upper face on each axis.
    double face[3][3];
    const std::int32_t ck[3] = {cx, cy, cz};
    for (int a = 0; a < 3; ++a) {
      const double lo = static_cast<double>(ck[a]) * chunk_edge_;
      const double dl = std::max(0.0, static_cast<double>(q[a]) - lo);
      const double dh = std::max(0.0, lo + chunk_edge_ - static_cast<double>(q[a]));
      face[a][0] = dl * dl;
      face[a][1] = 0.0;
      face[a][2] = dh * dh;
    }
    for (int ox = -1; ox <= 1; ++ox) {
      const double ex = face[0][ox + 1];
      if (ex >= bound()) continue;
      for (int oy = -1; oy <= 1; ++oy) {
        const double ey = ex + face[1][oy + 1];
        if (ey >= bound()) continue;
        for (int oz = -1; oz <= 1; ++oz) {
          if (ox == 0 && oy == 0 && oz == 0) continue;
          const double ez = ey + face[2][oz + 1];
          if (ez >= bound()) continue;
          if (const Chunk* c = find_chunk(cx + ox, cy + oy, cz + oz)) search(*c);
        }
      }
    }
  }

  static float squared_distance(const float* a, const float* b) {
    const float dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
    return dx * dx + dy * dy + dz * dz;
  }

  static bool from_plane(const CachedPlane& pl, PlaneMatch& out) {
    if (!(pl.quality >= 0.0f)) return false;
    out.normal = Vec3d(pl.nx, pl.ny, pl.nz);
    out.offset = pl.offset;
    out.quality = pl.quality;
    out.planar = pl.planar != 0;
    return true;
  }

  /// Offers set (NearestSet, Nearest2Set, KnnSet) the points of chunk c (tree, then unindexed
  /// tail) when its box is nearer than the set's bound.
  template <class Set>
  static void search_in(const Chunk& c, const float* q, Set& set) {
    if (!(c.box_dist2(q) < set.worstDist())) return;
    set.current = &c;
    if (c.built > 0) c.tree->findNeighbors(set, q, nanoflann::SearchParams());
    const std::size_t n = c.points.size();
    for (std::size_t i = c.built; i < n; ++i)
      set.addPoint(squared_distance(c.points[i].data(), q), static_cast<std::uint32_t>(i));
  }

  /// Offers set the map points near q, chunk by chunk, within its shrinking bound.
  template <class Set>
  void search(const Vec3f& q, Set& set) const {
    visit(q, [&] { return static_cast<double>(set.worstDist()); },
          [&](const Chunk& c) { search_in(c, q.data(), set); });
  }

  /// PCA plane of the k neighbours in knn; false (and quality -1) unless all k were found and
  /// the neighbourhood passes the planarity test. Sets reach2 either way.
  template <int N>
  bool fit(const KnnSet<N>& knn, CachedPlane& pl) const {
    Vec3f p[N];
    for (int j = 0; j < knn.count; ++j) p[j] = knn.chunk[j]->points[knn.index[j]];
    return fit_points(p, knn.count, knn.count < cfg_.k ? radius2_ : knn.d2[cfg_.k - 1], pl);
  }

  /// fit() of the count points p, nearest first, whose k-th lies at squared distance reach2.
  bool fit_points(const Vec3f* p, int count, float reach2, CachedPlane& pl) const {
    pl.quality = -1.0f;
    pl.reach2 = reach2;
    if (count < cfg_.k) return false;
    // Moments relative to the nearest neighbour keep float-sized world coordinates exact.
    const Vec3d ref = p[0].cast<double>();
    Vec3d sum = Vec3d::Zero();
    Mat3d outer = Mat3d::Zero();
    for (int j = 0; j < count; ++j) {
      const Vec3d d = p[j].cast<double>() - ref;
      sum += d;
      outer.noalias() += d * d.transpose();
    }
    const PlaneFit f = fit_plane_from_moments(static_cast<double>(count), sum, outer);
    if (!f.valid) return false;
    const double planarity = f.planarity();
    const double l0 = f.eigenvalues[0], l1 = f.eigenvalues[1];
    double quality = planarity;
    pl.planar = 1;
    if (!(f.thickness() <= cfg_.max_plane_thickness && planarity >= cfg_.min_planarity &&
          l0 <= cfg_.max_flatness * cfg_.max_flatness * l1)) {
      if (!(cfg_.weak_weight > 0.0) || planarity < cfg_.weak_min_planarity) return false;
      quality = planarity * cfg_.weak_weight * f.thickness_weight(cfg_.max_plane_thickness);
      pl.planar = 0;
    }
    const Eigen::Vector3f nf = f.normal.cast<float>();
    pl.nx = nf.x();
    pl.ny = nf.y();
    pl.nz = nf.z();
    // Offset from the float-rounded normal so that n . centroid + d == 0 holds in use.
    pl.offset = -nf.cast<double>().dot(f.centroid + ref);
    pl.quality = static_cast<float>(quality);
    return true;
  }

  /// Refit the plane of point i of chunk c from its own k-NN, searched within reach2 (the
  /// squared distance that held its k neighbours before: new points only shrink the ball, so a
  /// search bounded just above it finds the same k nearest, with the same ties, as an unbounded
  /// one whenever k are still there; else, after pruning, it is redone unbounded).
  template <int N>
  void refit_point(Chunk& c, std::uint32_t i, KnnSet<N>& knn, float reach2) const {
    const float bound = std::nextafter(reach2, std::numeric_limits<float>::infinity());
    knn.k = cfg_.k;
    knn.count = 0;
    knn.radius2 = reach2 > 0.0f && bound < radius2_ ? bound : radius2_;
    search(c.points[i], knn);
    if (knn.count < cfg_.k && knn.radius2 < radius2_) {
      knn.count = 0;
      knn.radius2 = radius2_;
      search(c.points[i], knn);
    }
    fit(knn, c.planes[i]);
  }

  /// Keeps knn's first entries (at most k) as point i's neighbour list.
  template <int N>
  void store_list(Chunk& c, std::uint32_t i, const KnnSet<N>& knn) const {
    const int n = std::min(knn.count, cfg_.k);
    detail::kdtree_plane::Neighbour* list = c.nbrs.data() + std::size_t{i} * list_k_;
    for (int j = 0; j < n; ++j) list[j] = {knn.chunk[j]->points[knn.index[j]], knn.d2[j]};
    c.planes[i].listed = static_cast<std::uint8_t>(n);
  }

  /// Offers p, at squared distance d2, to point i's neighbour list as KnnSet::addPoint would
  /// (ties keep the older entry first), and updates reach2. True when p entered the list.
  bool list_insert(Chunk& c, std::uint32_t i, const Vec3f& p, float d2) const {
    CachedPlane& pl = c.planes[i];
    // reach2 is the list's bound (its k-th distance, or the radius while shorter): most points
    // offered do not enter, and are turned away without touching the list's cache lines.
    if (!(d2 < pl.reach2)) return false;
    detail::kdtree_plane::Neighbour* list = c.nbrs.data() + std::size_t{i} * list_k_;
    const int k = cfg_.k;
    int n = pl.listed;
    int j = n < k ? n++ : k - 1;
    for (; j > 0 && list[j - 1].d2 > d2; --j) list[j] = list[j - 1];
    list[j] = {p, d2};
    pl.listed = static_cast<std::uint8_t>(n);
    pl.reach2 = n < k ? radius2_ : list[k - 1].d2;
    return true;
  }

  /// Refit point i's plane from its neighbour list.
  void refit_from_list(Chunk& c, std::uint32_t i) const {
    CachedPlane& pl = c.planes[i];
    const detail::kdtree_plane::Neighbour* list = c.nbrs.data() + std::size_t{i} * list_k_;
    Vec3f p[kMaxListK];
    for (int j = 0; j < pl.listed; ++j) p[j] = list[j].p;
    fit_points(p, pl.listed, pl.reach2, pl);
  }

  void refit_planes() {
    using detail::kdtree_plane::kFitted;
    using detail::kdtree_plane::kFresh;
    using detail::kdtree_plane::kNew;
    using detail::kdtree_plane::kNoList;
    using detail::kdtree_plane::kStale;
    work_.clear();
    stale_.clear();
    // New points: in re-indexed chunks anywhere, otherwise only in the tail.
    for (auto& c : chunks_) {
      if (!c->touched) continue;
      const std::uint32_t start = c->rebuilt ? 0u : c->built;
      for (std::uint32_t i = start; i < c->points.size(); ++i)
        if (c->planes[i].state == kNew) work_.emplace_back(c.get(), i);
    }
    // A new point's plane is the fit of its k nearest; older points whose k-NN ball it entered
    // are refitted. They are looked for among its 2k nearest: the k-NN relation is not
    // symmetric (a point at the edge of a sparse patch has a wide ball that a new point can
    // enter without that point being among the new one's own k nearest), and with only k a
    // twelfth of the planes of a map built over many keyframes were stale
    // (tests/unit/kdtree_plane.cpp; docs/benchmarks.md).
    const int k_search = std::min(kMaxK, 2 * cfg_.k);
    KnnSet<kMaxK> knn(k_search, radius2_);
    for (auto& [c, i] : work_) {
      knn.count = 0;
      knn.radius2 = radius2_;
      search(c->points[i], knn);
      const int found = knn.count;
      knn.count = std::min(found, cfg_.k);  // fit the k nearest, in order
      fit(knn, c->planes[i]);
      c->planes[i].state = kFresh;
      if (list_k_) store_list(*c, i, knn);
      const Vec3f& p = c->points[i];
      for (int j = 0; j < found; ++j) {
        Chunk* nc = const_cast<Chunk*>(knn.chunk[j]);
        const std::uint32_t ni = knn.index[j];
        CachedPlane& np = nc->planes[ni];
        // An older point with a neighbour list takes p into it (and is refitted from it
        // below); new points' lists and fits already hold every new point.
        if (list_k_ && np.listed != kNoList && (np.state == kFitted || np.state == kStale)) {
          if (list_insert(*nc, ni, p, knn.d2[j]) && np.state == kFitted) {
            np.state = kStale;
            stale_.emplace_back(nc, ni);
          }
          continue;
        }
        if (np.state != kFitted) continue;
        if ((nc->points[ni] - p).squaredNorm() < np.reach2) {
          np.state = kStale;
          stale_.emplace_back(nc, ni);
        }
      }
    }
    for (auto& [c, i] : work_) c->planes[i].state = kFitted;
    for (auto& [c, i] : stale_) {
      if (list_k_ && c->planes[i].listed != kNoList) {
        refit_from_list(*c, i);
      } else {
        refit_point(*c, i, knn, c->planes[i].reach2);
        if (list_k_) store_list(*c, i, knn);
      }
      c->planes[i].state = kFitted;
    }
  }

  Chunk& chunk_for(const VoxelKey& ck) {
    const std::uint64_t key = pack_key(ck);
    const auto it = chunk_index_.find(key);
    if (it != chunk_index_.end()) return *chunks_[it->second];
    chunk_index_.emplace(key, static_cast<std::uint32_t>(chunks_.size()));
    chunks_.push_back(std::make_unique<Chunk>());
    Chunk& c = *chunks_.back();
    c.key = ck;
    c.tree = std::make_unique<detail::kdtree_plane::Tree>(
        3, c.cloud,
        nanoflann::KDTreeSingleIndexAdaptorParams(
            static_cast<std::size_t>(cfg_.leaf_size),
            nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex));
    return c;
  }

  void append(const Cloud& pts, const Vec3d& origin) {
    const double r2 = cfg_.max_range * cfg_.max_range;
    // Every point's voxel key first (kEmpty: not inserted), so that the voxel set's slot of the
    // point kAhead places on can be prefetched: each test is a cache miss in a large map
    // (real6 map update 2.06 -> 2.02 ms at 24 places, against 8).
    constexpr std::size_t kAhead = 24;
    const std::size_t n = pts.size();
    keys_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3f& p = pts[i];
      keys_[i] = VoxelSet::kEmpty;
      if (!p.allFinite() || (p.cast<double>() - origin).squaredNorm() > r2) continue;
      const VoxelKey vk = voxel_key(p, inv_voxel_);
      if (key_in_range(vk)) keys_[i] = pack_key(vk);
    }
    Chunk* last = nullptr;
    VoxelKey last_key{};
    for (std::size_t i = 0; i < n; ++i) {
      if (i + kAhead < n && keys_[i + kAhead] != VoxelSet::kEmpty)
        voxels_.prefetch(keys_[i + kAhead]);
      if (keys_[i] == VoxelSet::kEmpty || !voxels_.insert(keys_[i]).second) continue;
      const Vec3f& p = pts[i];
      const VoxelKey vk = unpack_key(keys_[i]);
      const VoxelKey ck{vpc_div_(vk.x), vpc_div_(vk.y), vpc_div_(vk.z)};
      if (last == nullptr || ck != last_key) {
        last = &chunk_for(ck);
        last_key = ck;
      }
      last->points.push_back(p);
      CachedPlane pl;
      pl.state = detail::kdtree_plane::kNew;
      last->planes.push_back(pl);
      if (list_k_) last->nbrs.resize(last->nbrs.size() + static_cast<std::size_t>(list_k_));
      last->expand(p);
      last->touched = true;
      ++size_;
    }
  }

  /// Index all points of c and permute its arrays into leaf order.
  void rebuild(Chunk& c) {
    const std::size_t n = c.points.size();
    c.built = static_cast<std::uint32_t>(n);
    c.cloud.data = c.points.data();
    c.cloud.n = n;
    c.rebuilt = true;
    c.tree->buildIndex();
    auto& order = c.tree->vAcc;
    scratch_points_.resize(n);
    scratch_planes_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      scratch_points_[i] = c.points[order[i]];
      scratch_planes_[i] = c.planes[order[i]];
    }
    std::copy(scratch_points_.begin(), scratch_points_.end(), c.points.begin());
    std::copy(scratch_planes_.begin(), scratch_planes_.end(), c.planes.begin());
    if (list_k_) {
      // Only kept lists move: a new point has none yet (a map's first frame has no other).
      const std::size_t k = static_cast<std::size_t>(list_k_);
      scratch_nbrs_.resize(n * k);
      bool any = false;
      for (std::size_t i = 0; i < n; ++i)
        if (scratch_planes_[i].listed != detail::kdtree_plane::kNoList) {
          std::copy_n(c.nbrs.begin() + static_cast<std::ptrdiff_t>(order[i] * k),
                      scratch_planes_[i].listed,
                      scratch_nbrs_.begin() + static_cast<std::ptrdiff_t>(i * k));
          any = true;
        }
      if (any) std::copy(scratch_nbrs_.begin(), scratch_nbrs_.end(), c.nbrs.begin());
    }
    for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<std::uint32_t>(i);
  }

  /// Squared distance from origin to the farthest corner of c's bounding box.
  static double farthest2(const Chunk& c, const Vec3d& origin) {
    const Vec3d lo = c.lo.cast<double>(), hi = c.hi.cast<double>();
    return (origin - lo).cwiseAbs().cwiseMax((hi - origin).cwiseAbs()).squaredNorm();
  }

  void prune(const Vec3d& origin) {
    const double r2 = cfg_.max_range * cfg_.max_range;
    bool dropped = false, removed = false;
    std::size_t keep = 0;
    for (std::size_t ci = 0; ci < chunks_.size(); ++ci) {
      Chunk& c = *chunks_[ci];
      const Vec3d nearest = origin.cwiseMax(c.lo.cast<double>()).cwiseMin(c.hi.cast<double>());
      if (c.points.empty() || (nearest - origin).squaredNorm() > r2) {
        for (const Vec3f& p : c.points) voxels_.erase(pack_key(voxel_key(p, inv_voxel_)));
        size_ -= c.points.size();
        removed = removed || !c.points.empty();
        dropped = true;
        continue;
      }
      if (farthest2(c, origin) > r2) removed = filter(c, origin, r2) || removed;
      if (keep != ci) chunks_[keep] = std::move(chunks_[ci]);
      ++keep;
    }
    if (list_k_ && removed) forget_lists(origin, keep);
    if (!dropped) return;
    chunks_.resize(keep);
    chunk_index_.clear();
    for (std::size_t ci = 0; ci < chunks_.size(); ++ci)
      chunk_index_.emplace(pack_key(chunks_[ci]->key), static_cast<std::uint32_t>(ci));
  }

  /// Drops the neighbour lists that may name a point just pruned: those of the points within
  /// max_neighbor_distance of the range sphere (of the first `chunks` chunks). Such a point is
  /// refitted by a search when a new point next enters its k-NN ball.
  void forget_lists(const Vec3d& origin, std::size_t chunks) {
    const double inner = std::max(0.0, cfg_.max_range - cfg_.max_neighbor_distance);
    const double inner2 = inner * inner;
    for (std::size_t ci = 0; ci < chunks; ++ci) {
      Chunk& c = *chunks_[ci];
      if (!(farthest2(c, origin) > inner2)) continue;
      for (std::size_t i = 0; i < c.points.size(); ++i)
        if ((c.points[i].cast<double>() - origin).squaredNorm() > inner2)
          c.planes[i].listed = detail::kdtree_plane::kNoList;
    }
  }

  /// Remove the points of c beyond the range sphere; the chunk is re-indexed from scratch.
  /// True when any was removed.
  bool filter(Chunk& c, const Vec3d& origin, double r2) {
    std::size_t w = 0;
    const std::size_t n = c.points.size();
    for (std::size_t i = 0; i < n; ++i) {
      if ((c.points[i].cast<double>() - origin).squaredNorm() > r2) {
        voxels_.erase(pack_key(voxel_key(c.points[i], inv_voxel_)));
        continue;
      }
      c.points[w] = c.points[i];
      c.planes[w] = c.planes[i];
      if (list_k_ && w != i) {
        const std::size_t k = static_cast<std::size_t>(list_k_);
        std::copy_n(c.nbrs.begin() + static_cast<std::ptrdiff_t>(i * k), k,
                    c.nbrs.begin() + static_cast<std::ptrdiff_t>(w * k));
      }
      ++w;
    }
    if (w == n) return false;
    size_ -= n - w;
    c.points.resize(w);
    c.planes.resize(w);
    c.nbrs.resize(w * static_cast<std::size_t>(list_k_));
    c.recompute_box();
    c.built = 0;
    c.cloud.data = c.points.data();
    return true;
  }

  Config cfg_;
  double inv_voxel_ = 2.0;
  double chunk_edge_ = 8.0;
  std::int32_t vpc_ = 16;
  FloorDivider vpc_div_{16};  // voxel key -> chunk key, per axis (vpc_)
  float radius2_ = 1.0f;
  int list_k_ = 0;  // k when the points keep neighbour lists (kMaxListK), else 0
  std::size_t size_ = 0;
  fastlo::detail::MapRevision revision_;
  std::vector<std::unique_ptr<Chunk>> chunks_;
  tsl::robin_map<std::uint64_t, std::uint32_t, PackedKeyHash> chunk_index_;
  /// Occupied voxels of the whole map (dedup on insert; erased with their point). Our table,
  /// not tsl::robin_set, for its prefetch (append).
  using VoxelSet = fastlo::detail::VoxelHashMap<std::uint8_t>;
  VoxelSet voxels_;
  std::vector<std::uint64_t> keys_;  // append scratch
  std::vector<std::pair<Chunk*, std::uint32_t>> work_, stale_;
  Cloud scratch_points_;
  std::vector<CachedPlane> scratch_planes_;
  std::vector<detail::kdtree_plane::Neighbour> scratch_nbrs_;
};

}  // namespace fastlo::correspondence
