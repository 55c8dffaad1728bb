// SPDX-License-Identifier: MIT
#pragma once
/// SurfelMap: a two-level hashed voxel map whose lookup is O(1) and returns a precomputed plane.
///
/// Level 0 (edge `voxel_size`, 0.5 m by default) counts the points that fell into each voxel,
/// up to `max_points_per_voxel`, so re-observing a wall does not keep growing its weight.
/// Level 1 (edge `cell_factor * voxel_size`, 1.5 m) owns the exact sufficient statistics of all
/// its level-0 children's points (count, sum, sum of outer products, in double, relative to the
/// cell's own corner so large world coordinates cost no precision) and a surfel fitted from them
/// by PCA: centroid, normal, eigenvalues and planarity (l1 - l0) / l2 (Surfel-LIO,
/// arXiv 2512.03397). A surfel is refitted whenever any child received a point, not only when
/// the child count changed. Cells that fail the planarity test stay in the map, marked, so that
/// they can become planar later and so that lookups know the space is occupied.
///
/// match(q) hashes q's own level-1 cell and, when q lies within `neighbor_margin` of a cell face
/// (or its own cell holds no planar surfel: `nonplanar_weight`), the cell across that face, and
/// returns the planar surfel with the smallest residual: no search, at most four probes, no
/// allocation. A per-point MatchCache lets the solver's later iterations skip the probes.
///
/// The level-0 table is our own (detail::VoxelHashMap) so that a keyframe insert can prefetch
/// the voxels of the blocks a few places ahead: each is otherwise a cache miss, and
/// tsl::robin_map (still used for the tiles) has no prefetch. Level-1 cells sit in dense arrays
/// found through hashed bricks of 4 x 4 x 4 cells (detail::BrickIndex): a lookup and its
/// neighbours' share a brick's cache lines instead of each missing the cache somewhere in a
/// table hashed by cell (docs/benchmarks.md).
///
/// Pruning: level-1 cells are grouped into coarse tiles; on insert, tiles whose nearest point is
/// beyond `max_range` of the sensor are dropped whole. The cost is proportional to the number of
/// tiles plus the cells removed, independent of the map size.
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/detail/brick_index.hpp>
#include <fastlo/detail/map_revision.hpp>
#include <fastlo/detail/prefetch.hpp>
#include <fastlo/detail/reserve.hpp>
#include <fastlo/detail/voxel_hash_map.hpp>

#include <tsl/robin_map.h>

#include <array>
#include <limits>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace fastlo::correspondence {

/// SurfelMap's configuration. Defaults suit KITTI (HDL-64, 10 Hz); see config/mid360 values in
/// the example configs.
struct SurfelMapConfig {
  /// Level-0 voxel edge in metres.
  double voxel_size = 0.5;
  /// Level-1 cell = cell_factor^3 level-0 voxels.
  int cell_factor = 3;
  /// Points counted per level-0 voxel; later points in a full voxel are ignored.
  int max_points_per_voxel = 20;
  /// A surfel needs this many points and this many distinct level-0 voxels.
  int min_points = 6;
  int min_voxels = 3;
  /// Planarity test, eigenvalues ascending l0 <= l1 <= l2: (l1 - l0) / l2 >= min_planarity,
  /// sqrt(l0) <= max_thickness (metres) and sqrt(l0 / l1) <= max_flatness. The last rejects
  /// cells that straddle an edge (a wall meeting the floor), whose fitted plane is tilted.
  /// min_planarity admits strips a third of a cell wide (a guard rail's beam in a 1.5 m cell):
  /// they fix the lateral and yaw motion along a road that little else fixes
  /// (docs/robustness.md, "Motion regimes", item 4).
  double min_planarity = 0.1;
  double max_thickness = 0.08;
  double max_flatness = 0.1;
  /// Prune cells farther than this from the sensor (metres).
  double max_range = 100.0;
  /// Probe the neighbouring cell when the query is within this distance of a face (metres);
  /// a neighbour's plane answers only when it passes within this distance of the query.
  double neighbor_margin = 0.3;
  /// A query whose own cell holds no planar surfel (a thick or curved cell, an edge, a cell too
  /// sparse, no cell) also probes the nearer neighbour on each of the three axes however far
  /// it lies from their faces, still taking a plane only within neighbor_margin: it finds the
  /// wall next to an edge cell. A plane found that way, beyond neighbor_margin of its face, is
  /// extrapolated, so it answers with its quality times this weight. 0 = no such probe.
  /// At full weight (1) the simulated drives' rotation drift grew 15-45 %; at 0.25 t_err drops
  /// 10-22 % and r_err too, and real6's surfel steps come closer to a dense reference run
  /// (3.43 -> 2.92 cm rms; docs/benchmarks.md).
  double nonplanar_weight = 0.25;
  /// A residual below this from the own cell is accepted without probing neighbours.
  double accept_residual = 0.05;
  /// Cells whose own points cannot fix a plane (too few, or on one scan line) take the plane of
  /// their 3x3x3 neighbourhood when it is planar and passes through them.
  bool neighborhood_fallback = true;
  /// Tile edge for pruning, metres.
  double tile_size = 32.0;
  /// Weak planes: a cell with at least min_points points whose fit fails the planarity test
  /// (thick, curved or blob-like: vegetation, rough or sparse ground) still answers queries that
  /// no planar surfel answers, with quality planarity * min(1, max_thickness^2 / l0) *
  /// weak_weight and PlaneMatch::planar = false. Cells whose fit has planarity below
  /// weak_min_planarity (lines, isotropic blobs: no meaningful normal) stay unusable. 0 (the
  /// default) disables.
  /// Off by default because it did not pay in the odometry (docs/benchmarks.md#weak-planes):
  /// it raises the matched share on real6 (21-30 % -> 36-49 %) and helps the small_gicp pair
  /// (1.98 -> 1.31 cm), but the simulated drives drift more (HDL-64 400 frames: ATE 1.8 -> 3.0 mm;
  /// 16-beam loop drive 19.9 -> 29.8 mm).
  double weak_weight = 0.0;
  double weak_min_planarity = 0.1;
};

/// SurfelMap settings for a Livox MID360 (the map of `mid360_pipeline()`): 0.25 m voxels (0.75 m
/// cells), 40 m range, and planarity tests that a flat surface passes at that cell size. The
/// flatness test compares a plane's thickness with its second extent, which shrinks with the
/// cell while the sensor's range noise does not: with the KITTI limits most MID360 walls fail
/// it, their points match nothing, and the odometry goes degenerate in pitch and height
/// (docs/robustness.md, "Motion regimes").
inline SurfelMapConfig mid360_surfel_map() {
  SurfelMapConfig c;
  c.voxel_size = 0.25;
  c.max_range = 40.0;
  c.min_planarity = 0.1;
  c.max_flatness = 0.2;
  return c;
}

namespace detail::surfel {
// Storage of SurfelMap, at namespace scope: nested types with default member initialisers
// cannot be used by the enclosing class's own members (the hash maps) before the class is
// complete, which GCC rejects in C++20.
struct Surfel {
  Eigen::Vector3f normal = Eigen::Vector3f::UnitZ();
  float quality = 0.0f;
  double offset = 0.0;
  bool planar = false;
  bool weak = false;  // not planar, but usable as a weak plane (SurfelMapConfig::weak_weight)
};
struct CellStats {
  Vec3d origin = Vec3d::Zero();  // cell corner; moments are relative to it
  double n = 0.0;
  Vec3d sum = Vec3d::Zero();
  std::array<double, 6> xx{};  // xx, xy, xz, yy, yz, zz
  std::uint64_t key = 0;
  std::uint32_t voxels = 0;
  bool dirty = false;
  bool live = false;
  Mat3d outer() const {
    Mat3d m;
    m << xx[0], xx[1], xx[2], xx[1], xx[3], xx[4], xx[2], xx[4], xx[5];
    return m;
  }
};
struct Voxel {
  Vec3f mean = Vec3f::Zero();
  std::uint32_t count = 0;
  std::uint32_t stats = 0;
};
}  // namespace detail::surfel

class SurfelMap {
 public:
  using Config = SurfelMapConfig;

  explicit SurfelMap(const Config& cfg = {}) : cfg_(cfg) {
    if (!(cfg_.voxel_size > 0.0) || cfg_.cell_factor < 1 || cfg_.max_points_per_voxel < 1 ||
        !(cfg_.tile_size > 0.0) || !(cfg_.max_range > 0.0))
      throw std::invalid_argument("fastlo::SurfelMap: invalid Config (sizes must be positive)");
    if (!(cfg_.nonplanar_weight >= 0.0 && cfg_.nonplanar_weight <= 1.0))
      throw std::invalid_argument("fastlo::SurfelMap: nonplanar_weight must lie in [0, 1]");
    inv_v0_ = 1.0 / cfg_.voxel_size;
    cell_size_ = cfg_.voxel_size * cfg_.cell_factor;
    cell_div_ = FloorDivider(cfg_.cell_factor);
    inv_cell_ = 1.0 / cell_size_;
    inv_tile_ = 1.0 / cfg_.tile_size;
    margin_frac_ = std::min(0.5, cfg_.neighbor_margin * inv_cell_);
  }

  const Config& config() const { return cfg_; }

  /// Size the tables for `voxels` level-0 voxels (and a quarter as many cells, whose statistics
  /// are written once here) now, so that a map growing to that size never rehashes, or
  /// first-touches its cells' memory, in the middle of a frame. Growing a table means
  /// first-touching fresh memory: doubling a 10^5-voxel table is 4-8 MB, 10-30 ms on this
  /// project's 2-core VM (docs/benchmarks.md). Odometry calls this at construction.
  void reserve(std::size_t voxels) {
    voxels_.reserve(voxels);
    cell_index_.reserve(voxels / 4 + 1);
    fastlo::detail::reserve_touched(stats_, voxels / 4 + 1, CellStats{});
    fastlo::detail::reserve_touched(surfels_, voxels / 4 + 1, Surfel{});
    // A keyframe's refits: at most one a cell it touches (real6's first frame: 2,448).
    const std::size_t refits = voxels / 16 + 1;
    fit_batch_.reserve(refits);
    fastlo::detail::reserve_touched(fits_, refits, PlaneFit{});
    fastlo::detail::reserve_touched(fit_cells_, refits, std::uint32_t{0});
    fastlo::detail::reserve_touched(dirty_, refits, std::uint32_t{0});
    fastlo::detail::reserve_touched(fallback_, refits, std::uint32_t{0});
  }

  /// Add a keyframe's points (world frame), refit the touched surfels, prune far tiles.
  void insert(const Cloud& world_points, const Vec3d& sensor_origin) {
    revision_.renew();
    dirty_.clear();
    for (const Vec3f& pf : world_points) insert_point(pf.cast<double>());
    refit_dirty();
    prune(sensor_origin);
  }

  /// Add a keyframe as per-voxel moments (world frame): the statistics of every raw point at the
  /// cost of one insertion per voxel. The odometry uses this when the map offers it.
  void insert_moments(const std::vector<VoxelMoments>& blocks, const Vec3d& sensor_origin) {
    revision_.renew();
    dirty_.clear();
    // Each block probes its level-0 voxel, a cache miss in a large map: the voxel of the block
    // kAhead places on is prefetched, and the one kAhead / 2 on is looked up (read only) to
    // prefetch its cell's statistics. Blocks are still added one by one, in order. A block
    // takes ~25 ns, a miss on this VM several times that: 8 places ahead left the lookup
    // waiting on its slot (real6 map update 0.665 -> 0.600 ms at 24; 32 gains nothing more).
    constexpr std::size_t kAhead = 24;
    const std::size_t nb = blocks.size();
    block_keys_.resize(nb);
    block_hashes_.resize(nb);  // each key hashed once for its prefetch and two lookups
    for (std::size_t i = 0; i < nb; ++i) {
      block_keys_[i] = voxel_key_of(blocks[i].anchor.cast<double>());
      block_hashes_[i] = mix64(block_keys_[i]);
    }
    for (std::size_t i = 0; i < nb; ++i) {
      if (i + kAhead < nb) voxels_.prefetch_hashed(block_hashes_[i + kAhead]);
      if (i + kAhead / 2 < nb) {
        const std::size_t j = i + kAhead / 2;
        if (const Voxel* v = voxels_.find_hashed(block_keys_[j], block_hashes_[j]))
          fastlo::detail::prefetch(stats_.data() + v->stats);
      }
      const VoxelMoments& b = blocks[i];
      if (!(b.n > 0.0f)) continue;
      const std::array<double, 6> xx = {b.xx[0], b.xx[1], b.xx[2], b.xx[3], b.xx[4], b.xx[5]};
      add_block(block_keys_[i], block_hashes_[i], b.anchor.cast<double>(), b.n,
                b.sum.cast<double>(), xx);
    }
    refit_dirty();
    prune(sensor_origin);
  }

  /// The planes match() may read for one source point, copied out of the map (see
  /// correspondence/concept.hpp): its own cell's and, once probed, those of the neighbouring
  /// cells across the faces it lies near. While the query stays in the same cell and near the
  /// same faces, match() reads only this cache, no hash slot: after the first Gauss-Newton
  /// iteration most points have not moved that far. The answer is match()'s without a cache,
  /// bit for bit: the same planes, tested in the same order. Valid while the map is not changed.
  struct MatchCache {
    struct Plane {
      float normal[3] = {0.0f, 0.0f, 1.0f};
      float quality = 0.0f;
      double offset = 0.0;
      bool planar = false;  // neither planar nor weak: no cell, or one that never answers
      bool weak = false;
    };
    static constexpr std::uint8_t kNoFaces = 0xff;  // nb holds nothing yet
    std::uint64_t key = kNoVoxelKey;  // the own cell's (none yet: kNoVoxelKey)
    std::uint8_t faces = kNoFaces;    // the neighbours in nb: 2 bits an axis (0 none, 1 -, 2 +)
    // Neither the own cell nor any of its six face neighbours answers (planar or weak): no
    // query in this cell can match, whatever faces it lies near. Two thirds of real6's queries.
    bool barren = false;
    std::uint32_t near[6] = {};  // the face neighbours' cells (x-, x+, y-, y+, z-, z+), or kNoCell
    Plane own;
    Plane nb[3];  // x, y, z
  };

  /// The best planar surfel near q, or false.
  bool match(const Vec3f& qf, PlaneMatch& out) const { return find_plane(qf, out, nullptr); }

  /// match(q, out), reading the planes from `cache` where it holds them (and filling it).
  bool match(const Vec3f& qf, PlaneMatch& out, MatchCache& cache) const {
    return find_plane(qf, out, &cache);
  }

  /// Number of occupied level-0 voxels.
  std::size_t size() const { return voxels_.size(); }
  bool empty() const { return voxels_.empty(); }
  /// Renewed by every change of the map (correspondence/concept.hpp).
  std::uint64_t revision() const { return revision_.value(); }
  /// Number of level-1 cells, and of those holding a planar surfel.
  std::size_t num_cells() const { return stats_.size() - free_stats_.size(); }
  std::size_t num_planar() const {
    std::size_t n = 0;
    for (std::size_t i = 0; i < stats_.size(); ++i) n += stats_[i].live && surfels_[i].planar;
    return n;
  }

  void clear() {
    voxels_.clear();
    cell_index_.clear();
    stats_.clear();
    surfels_.clear();
    free_stats_.clear();
    tiles_.clear();
    revision_.renew();
  }

  /// Level-0 voxel centroids (world frame), e.g. for export. Order follows the hash table.
  Cloud points() const {
    Cloud out;
    out.reserve(voxels_.size());
    voxels_.for_each([&](std::uint64_t, const Voxel& v) { out.push_back(v.mean); });
    return out;
  }

  /// The surfel fit of the cell containing q (planar or not), for inspection and tests.
  bool surfel_at(const Vec3d& q, PlaneFit& fit, bool& planar) const {
    const VoxelKey c = unpack_key(cell_key(q));
    const std::uint32_t si = cell_index(c.x, c.y, c.z);
    if (si == kNoCell) return false;
    const CellStats& st = stats_[si];
    fit = fit_plane_from_moments(st.n, st.sum, st.outer());
    fit.centroid += st.origin;
    planar = surfels_[si].planar;
    return true;
  }

 private:
  /// match() without (cache null) or with a cache: the same planes, tested in the same order, so
  /// the same answer. Without one the planes are read in place from the surfel array.
  bool find_plane(const Vec3f& qf, PlaneMatch& out, MatchCache* cache) const {
    using Plane = MatchCache::Plane;
    const Vec3d q = qf.cast<double>();
    const double sx = q.x() * inv_cell_, sy = q.y() * inv_cell_, sz = q.z() * inv_cell_;
    const double fx = std::floor(sx), fy = std::floor(sy), fz = std::floor(sz);
    if (!(scaled_coord_in_range(fx) && scaled_coord_in_range(fy) && scaled_coord_in_range(fz)))
      return false;
    const std::int32_t kx = static_cast<std::int32_t>(fx), ky = static_cast<std::int32_t>(fy),
                       kz = static_cast<std::int32_t>(fz);
    auto surfel_at = [&](std::uint32_t si) -> const Surfel* {
      return si == kNoCell ? nullptr : &surfels_[si];
    };
    auto surfel_of = [&](std::int32_t x, std::int32_t y, std::int32_t z) -> const Surfel* {
      if (x < kKeyMin || x > kKeyMax || y < kKeyMin || y > kKeyMax || z < kKeyMin || z > kKeyMax)
        return nullptr;
      return surfel_at(cell_index(x, y, z));
    };
    // The cache's copy of a cell's plane (a cell that is absent answers nothing).
    auto load = [](const Surfel* s, Plane& p) {
      p = Plane{};
      if (s) {
        p.normal[0] = s->normal.x();
        p.normal[1] = s->normal.y();
        p.normal[2] = s->normal.z();
        p.quality = s->quality;
        p.offset = s->offset;
        p.planar = s->planar;
        p.weak = s->weak;
      }
    };
    // The best candidates so far, planar and weak.
    struct Pick {
      const float* normal = nullptr;
      double offset = 0.0;
      float quality = 0.0f;
      double r = std::numeric_limits<double>::infinity();
    };
    Pick best, weak;
    // A neighbour's plane only counts when it passes within the margin of q: a floor cell next
    // to a wall must not claim points on the wall. Weak planes answer only when no planar
    // surfel does. Returns whether the plane became the best planar candidate.
    auto probe = [&](const float* normal, double offset, float quality, bool planar, bool is_weak,
                     double limit) {
      if (!planar && !is_weak) return false;
      const double r =
          std::abs(Eigen::Map<const Eigen::Vector3f>(normal).cast<double>().dot(q) + offset);
      if (r > limit) return false;
      Pick& p = planar ? best : weak;
      if (!(r < p.r)) return false;
      p = Pick{normal, offset, quality, r};
      return planar;
    };
    auto probe_plane = [&](const Plane& p, double limit) {
      return probe(p.normal, p.offset, p.quality, p.planar, p.weak, limit);
    };
    auto probe_surfel = [&](const Surfel* s, double limit) {
      return s && probe(s->normal.data(), s->offset, s->quality, s->planar, s->weak, limit);
    };
    const std::uint64_t key = pack_key_unchecked(kx, ky, kz);
    if (cache) {
      if (cache->key != key) {
        cache->key = key;
        cache->faces = MatchCache::kNoFaces;
        std::array<std::uint32_t, 7> cells;  // own, then the face neighbours
        cell_index_.find_faces(kx, ky, kz, cells);
        load(surfel_at(cells[0]), cache->own);
        bool answers = cache->own.planar || cache->own.weak;
        for (int k = 0; k < 6; ++k) {
          cache->near[k] = cells[1 + k];
          const Surfel* s = surfel_at(cells[1 + k]);
          answers = answers || (s && (s->planar || s->weak));
        }
        cache->barren = !answers;
      }
      // Without a cache the same query probes only cells among these seven, finds nothing,
      // and returns false too.
      if (cache->barren) return false;
      probe_plane(cache->own, std::numeric_limits<double>::infinity());
    } else {
      probe_surfel(surfel_of(kx, ky, kz), std::numeric_limits<double>::infinity());
    }
    bool extrapolated = false;  // the best plane is a neighbour's, beyond the margin of its face
    if (!(best.normal && best.r <= cfg_.accept_residual)) {
      // A query without a planar surfel of its own probes the nearer neighbour on every axis
      // however deep inside its cell it lies (nonplanar_weight > 0), else only across the faces
      // within neighbor_margin.
      const double m0 = margin_frac_;
      const double m = !best.normal && cfg_.nonplanar_weight > 0.0 ? 0.5 : m0;
      const double lim = cfg_.neighbor_margin;
      auto side = [m](double u) -> unsigned { return u < m ? 1u : (u > 1.0 - m ? 2u : 0u); };
      const double u[3] = {sx - fx, sy - fy, sz - fz};
      const unsigned a[3] = {side(u[0]), side(u[1]), side(u[2])};
      // The surfel of the neighbour across axis d's chosen face.
      auto neighbour = [&](int d) {
        std::int32_t c[3] = {kx, ky, kz};
        c[d] += a[d] == 1u ? -1 : 1;
        return surfel_of(c[0], c[1], c[2]);
      };
      if (cache) {
        const std::uint8_t faces = static_cast<std::uint8_t>(a[0] | (a[1] << 2) | (a[2] << 4));
        if (cache->faces != faces) {
          cache->faces = faces;
          for (int d = 0; d < 3; ++d) {
            if (!a[d]) continue;
            load(surfel_at(cache->near[2 * d + (a[d] == 2u ? 1 : 0)]), cache->nb[d]);
          }
        }
      }
      for (int d = 0; d < 3; ++d) {
        if (!a[d]) continue;
        const bool took =
            cache ? probe_plane(cache->nb[d], lim) : probe_surfel(neighbour(d), lim);
        if (took) extrapolated = !(u[d] < m0 || u[d] > 1.0 - m0);
      }
    }
    const bool planar = best.normal != nullptr;
    const Pick& p = planar ? best : weak;
    if (!p.normal) return false;
    out.normal = Eigen::Map<const Eigen::Vector3f>(p.normal).cast<double>();
    out.offset = p.offset;
    out.quality = p.quality;
    if (extrapolated) out.quality *= cfg_.nonplanar_weight;
    out.planar = planar;
    return true;
  }

  using Surfel = detail::surfel::Surfel;
  using CellStats = detail::surfel::CellStats;
  using Voxel = detail::surfel::Voxel;
  using VoxelTable = fastlo::detail::VoxelHashMap<Voxel>;

  std::uint64_t cell_key(const Vec3d& q) const {
    return pack_key_unchecked(static_cast<std::int32_t>(std::floor(q.x() * inv_cell_)),
                              static_cast<std::int32_t>(std::floor(q.y() * inv_cell_)),
                              static_cast<std::int32_t>(std::floor(q.z() * inv_cell_)));
  }

  /// Packed level-0 key of p, or kNoVoxelKey (no voxel) outside the key range.
  std::uint64_t voxel_key_of(const Vec3d& p) const {
    const double sx = std::floor(p.x() * inv_v0_), sy = std::floor(p.y() * inv_v0_),
                 sz = std::floor(p.z() * inv_v0_);
    if (!(scaled_coord_in_range(sx) && scaled_coord_in_range(sy) && scaled_coord_in_range(sz)))
      return kNoVoxelKey;
    return pack_key_unchecked(static_cast<std::int32_t>(sx), static_cast<std::int32_t>(sy),
                              static_cast<std::int32_t>(sz));
  }

  /// One point: the same statistics as add_block(p, 1, 0, 0), without the 3x3 moment shift.
  void insert_point(const Vec3d& p) {
    const std::uint64_t vkey = voxel_key_of(p);
    const std::uint32_t si = count_into_voxel(vkey, mix64(vkey), 1.0, p.cast<float>());
    if (si == kNoCell) return;
    CellStats& st = stats_[si];
    const Vec3d d = p - st.origin;
    st.n += 1.0;
    st.sum += d;
    st.xx[0] += d.x() * d.x();
    st.xx[1] += d.x() * d.y();
    st.xx[2] += d.x() * d.z();
    st.xx[3] += d.y() * d.y();
    st.xx[4] += d.y() * d.z();
    st.xx[5] += d.z() * d.z();
    mark_dirty(si);
  }

  /// Add n points with mean anchor + sum / n and second moments `xx` (upper triangle, as
  /// CellStats::xx) about the anchor. vkey = voxel_key_of(anchor).
  void add_block(std::uint64_t vkey, std::uint64_t vhash, const Vec3d& anchor, double n,
                 const Vec3d& sum, const std::array<double, 6>& xx) {
    const std::uint32_t si = count_into_voxel(vkey, vhash, n, (anchor + sum / n).cast<float>());
    if (si == kNoCell) return;
    CellStats& st = stats_[si];
    const Vec3d d = anchor - st.origin;
    // Shift the block's moments from its anchor to the cell corner.
    st.n += n;
    st.sum += sum + n * d;
    shift_add(st.xx, xx, n, sum, d);
    mark_dirty(si);
  }

  /// acc += (upper triangle of) xx + sum d^T + d sum^T + n d d^T: second moments of n points
  /// about some point o (xx, sum relative to o), moved to o - d and added to acc.
  static void shift_add(std::array<double, 6>& acc, const std::array<double, 6>& xx, double n,
                        const Vec3d& sum, const Vec3d& d) {
    const Vec3d nd = n * d;
    constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
    for (int k = 0; k < 6; ++k) {
      const int i = kRow[k], j = kCol[k];
      acc[k] += xx[k] + sum[i] * d[j] + d[i] * sum[j] + nd[i] * d[j];
    }
  }

  static constexpr std::uint32_t kNoCell = std::numeric_limits<std::uint32_t>::max();
  static_assert(kNoCell == fastlo::detail::BrickIndex::kNone, "kNoCell marks an absent cell");

  /// Counts n points of the given mean into level-0 voxel vkey (voxel_key_of their position;
  /// creating the voxel and its cell when new) and returns the cell's stats index; kNoCell when
  /// the voxel is full or vkey is kNoVoxelKey, out of the key range (the points are then
  /// ignored).
  std::uint32_t count_into_voxel(std::uint64_t vkey, std::uint64_t vhash, double n,
                                 const Vec3f& mean) {
    if (vkey == kNoVoxelKey) return kNoCell;
    if (Voxel* found = voxels_.find_hashed(vkey, vhash)) {
      Voxel& v = *found;
      if (v.count >= static_cast<std::uint32_t>(cfg_.max_points_per_voxel)) return kNoCell;
      const float nf = static_cast<float>(n);
      v.mean += (mean - v.mean) * (nf / (static_cast<float>(v.count) + nf));
      v.count += static_cast<std::uint32_t>(n);
      return v.stats;
    }
    const VoxelKey k = unpack_key(vkey);
    const std::uint32_t si = cell_for(cell_div_(k.x), cell_div_(k.y), cell_div_(k.z));
    Voxel& v = *voxels_.insert(vkey).first;
    v.mean = mean;
    v.count = static_cast<std::uint32_t>(n);
    v.stats = si;
    ++stats_[si].voxels;
    return si;
  }

  void mark_dirty(std::uint32_t si) {
    CellStats& st = stats_[si];
    if (!st.dirty) {
      st.dirty = true;
      dirty_.push_back(si);
    }
  }

  /// Index (into stats_ and surfels_) of level-1 cell (cx, cy, cz), or kNoCell. The
  /// coordinates must lie in the key range.
  std::uint32_t cell_index(std::int32_t cx, std::int32_t cy, std::int32_t cz) const {
    return cell_index_.find(cx, cy, cz);
  }

  /// Stats index of level-1 cell (cx, cy, cz), creating the cell (and its tile entry) if new.
  std::uint32_t cell_for(std::int32_t cx, std::int32_t cy, std::int32_t cz) {
    const auto [slot, inserted] = cell_index_.insert(cx, cy, cz);
    if (!inserted) return *slot;
    std::uint32_t si;
    if (!free_stats_.empty()) {
      si = free_stats_.back();
      free_stats_.pop_back();
      stats_[si] = CellStats{};
      surfels_[si] = Surfel{};
    } else {
      si = static_cast<std::uint32_t>(stats_.size());
      stats_.emplace_back();
      surfels_.emplace_back();
    }
    *slot = si;
    const std::uint64_t ckey = pack_key_unchecked(cx, cy, cz);
    CellStats& st = stats_[si];
    st.origin = Vec3d(cx, cy, cz) * cell_size_;
    st.key = ckey;
    st.live = true;
    const Vec3d centre = st.origin + Vec3d::Constant(0.5 * cell_size_);
    tiles_[tile_key(centre)].push_back(ckey);
    return si;
  }

  std::uint64_t tile_key(const Vec3d& p) const {
    return pack_key_unchecked(static_cast<std::int32_t>(std::floor(p.x() * inv_tile_)),
                              static_cast<std::int32_t>(std::floor(p.y() * inv_tile_)),
                              static_cast<std::int32_t>(std::floor(p.z() * inv_tile_)));
  }

  bool passes(const PlaneFit& f) const {
    const double l0 = f.eigenvalues[0], l1 = f.eigenvalues[1];
    return f.valid && f.planarity() >= cfg_.min_planarity && f.thickness() <= cfg_.max_thickness &&
           l0 <= cfg_.max_flatness * cfg_.max_flatness * l1;
  }

  void set_surfel(Surfel& s, const PlaneFit& f, const Vec3d& origin, double quality_scale) const {
    s.quality = static_cast<float>(f.planarity() * quality_scale);
    s.normal = f.normal.cast<float>();
    // Use the float-rounded normal for the offset so n . centroid + d == 0 holds exactly in use.
    s.offset = -s.normal.cast<double>().dot(f.centroid + origin);
    s.planar = true;
    s.weak = false;
  }

  /// A cell that failed the planarity test: usable as a weak plane when its fit has a normal.
  void set_weak(Surfel& s, const PlaneFit& f, const Vec3d& origin) const {
    if (!(cfg_.weak_weight > 0.0) || !f.valid || f.planarity() < cfg_.weak_min_planarity) return;
    set_surfel(s, f, origin, cfg_.weak_weight * f.thickness_weight(cfg_.max_thickness));
    s.planar = false;
    s.weak = true;
  }

  /// Refit every dirty cell. Two passes: each cell's own fit (its statistics and surfel
  /// prefetched kAhead cells early), then the cells that need the neighbourhood fallback, whose
  /// neighbours are looked up and their statistics prefetched two cells early: those are cache
  /// misses in a large map. Each pass gathers its fits first and solves them as one
  /// PlaneFitBatch (the fits' trigonometry overlaps), then decides cell by cell. A refit reads
  /// statistics and writes only its own surfel, so the order changes nothing.
  void refit_dirty() {
    constexpr std::size_t kAhead = 8;
    const std::size_t nd = dirty_.size();
    fallback_.clear();
    fit_batch_.clear();
    fit_cells_.clear();
    for (std::size_t i = 0; i < nd; ++i) {
      if (i + kAhead < nd) {
        const std::uint32_t ahead = dirty_[i + kAhead];
        fastlo::detail::prefetch(stats_.data() + ahead);
        fastlo::detail::prefetch(surfels_.data() + ahead);
      }
      const std::uint32_t si = dirty_[i];
      CellStats& st = stats_[si];
      st.dirty = false;
      if (!st.live) continue;
      Surfel& sf = surfels_[si];
      sf.planar = false;
      sf.weak = false;
      if (st.n < 3.0) continue;
      fit_batch_.add(st.n, st.sum, st.outer());
      fit_cells_.push_back(si);
    }
    fit_batch_.solve(fits_);
    for (std::size_t k = 0; k < fit_cells_.size(); ++k)
      if (refit_own(fit_cells_[k], fits_[k])) fallback_.push_back(fit_cells_[k]);
    const std::size_t nf = fallback_.size();
    Neighbourhood nbh[3];
    fit_batch_.clear();
    fit_cells_.clear();
    for (std::size_t j = 0; j < 2 && j < nf; ++j) neighbourhood(fallback_[j], nbh[j]);
    for (std::size_t j = 0; j < nf; ++j) {
      if (j + 2 < nf) neighbourhood(fallback_[j + 2], nbh[(j + 2) % 3]);
      if (gather_neighbourhood(nbh[j % 3])) fit_cells_.push_back(fallback_[j]);
    }
    fit_batch_.solve(fits_);
    for (std::size_t k = 0; k < fit_cells_.size(); ++k)
      refit_from_neighbourhood(fit_cells_[k], fits_[k]);
  }

  /// The indices of a cell's 3 x 3 x 3 neighbourhood (itself at the centre; kNoCell where
  /// there is no cell), dz fastest, then dy, then dx.
  using Neighbourhood = std::array<std::uint32_t, 27>;

  /// Looks up cell si's neighbourhood and prefetches the neighbours' statistics.
  void neighbourhood(std::uint32_t si, Neighbourhood& out) const {
    const VoxelKey c = unpack_key(stats_[si].key);
    // The 26 neighbours lie in at most 8 bricks, mostly in the cell's own: one hash lookup a
    // brick (detail::BrickIndex::find_box), not one a neighbour.
    cell_index_.find_box(c.x, c.y, c.z, out);  // out[13], the centre, is si
    for (const std::uint32_t ni : out) {
      if (ni == kNoCell || ni == si) continue;
      // A CellStats spans two cache lines.
      const char* p = reinterpret_cast<const char*>(stats_.data() + ni);
      fastlo::detail::prefetch(p);
      fastlo::detail::prefetch(p + sizeof(CellStats) - 1);
    }
  }

  /// The surfel of live cell si (n >= 3, surfel reset by refit_dirty) from f, the fit of its
  /// own moments. True when it is left to the neighbourhood fallback to decide.
  bool refit_own(std::uint32_t si, const PlaneFit& f) {
    const CellStats& st = stats_[si];
    Surfel& s = surfels_[si];
    const bool enough =
        st.n >= cfg_.min_points && st.voxels >= static_cast<std::uint32_t>(cfg_.min_voxels);
    // A weak plane unless the tests below (or the neighbourhood) give a planar surfel.
    if (st.n >= cfg_.min_points) set_weak(s, f, st.origin);
    if (enough && passes(f)) {
      set_surfel(s, f, st.origin, 1.0);
      return false;
    }
    // Too few points, or they lie on a line (one scan ring crossing the cell): the plane is
    // not determined by this cell alone. Fit the 3x3x3 neighbourhood's moments instead, and
    // keep the result only if it is planar and passes through this cell's own points. A cell
    // that is thick or curved on its own is not rescued.
    if (!cfg_.neighborhood_fallback) return false;
    if (enough && f.valid && (f.thickness() > cfg_.max_thickness ||
                              f.eigenvalues[0] > cfg_.max_flatness * cfg_.max_flatness *
                                                     f.eigenvalues[1]))
      return false;
    return true;
  }

  /// Queues the fit of a cell's neighbourhood moments in fit_batch_; false when the
  /// neighbourhood holds too few points or voxels to be fitted.
  bool gather_neighbourhood(const Neighbourhood& nbh) {
    // The neighbourhood's moments about this cell's corner: a neighbour's, shifted by its
    // offset D, add xx + sum D^T + D sum^T + n D D^T (upper triangle only: it is symmetric).
    double n = 0.0;
    Vec3d sum = Vec3d::Zero();
    std::array<double, 6> xx{};
    std::uint32_t voxels = 0;
    int k = 0;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz, ++k) {
          if (nbh[k] == kNoCell) continue;
          const CellStats* nb = &stats_[nbh[k]];
          const Vec3d D = Vec3d(dx, dy, dz) * cell_size_;
          n += nb->n;
          sum += nb->sum + nb->n * D;
          shift_add(xx, nb->xx, nb->n, nb->sum, D);
          voxels += nb->voxels;
        }
    if (n < 2.0 * cfg_.min_points || voxels < 2u * static_cast<std::uint32_t>(cfg_.min_voxels))
      return false;
    Mat3d outer;
    outer << xx[0], xx[1], xx[2], xx[1], xx[3], xx[4], xx[2], xx[4], xx[5];
    fit_batch_.add(n, sum, outer);
    return true;
  }

  /// Cell si's surfel from g, the fit of its neighbourhood's moments, when g is planar and
  /// passes through the cell's own points.
  void refit_from_neighbourhood(std::uint32_t si, const PlaneFit& g) {
    if (!passes(g)) return;
    const CellStats& st = stats_[si];
    // This cell's own points must lie on the neighbourhood's plane.
    const Vec3d own_mean = st.sum / st.n;
    const double spread = g.normal.dot(st.outer() * g.normal) / st.n -
                          std::pow(g.normal.dot(own_mean), 2.0);
    if (std::abs(g.normal.dot(own_mean - g.centroid)) > cfg_.max_thickness ||
        spread > cfg_.max_thickness * cfg_.max_thickness)
      return;
    set_surfel(surfels_[si], g, st.origin, 0.5);
  }

  void prune(const Vec3d& origin) {
    const double r2 = cfg_.max_range * cfg_.max_range;
    std::vector<std::uint64_t> dead_tiles;
    for (const auto& kv : tiles_) {
      const VoxelKey tk = unpack_key(kv.first);
      const Vec3d lo = Vec3d(tk.x, tk.y, tk.z) * cfg_.tile_size;
      const Vec3d hi = lo + Vec3d::Constant(cfg_.tile_size);
      const Vec3d nearest = origin.cwiseMax(lo).cwiseMin(hi);
      if ((nearest - origin).squaredNorm() > r2) dead_tiles.push_back(kv.first);
    }
    for (std::uint64_t tkey : dead_tiles) {
      auto it = tiles_.find(tkey);
      for (std::uint64_t ckey : it->second) erase_cell(ckey);
      tiles_.erase(it);
    }
  }

  void erase_cell(std::uint64_t ckey) {
    const VoxelKey c = unpack_key(ckey);
    const std::uint32_t si = cell_index_.erase(c.x, c.y, c.z);
    if (si == kNoCell) return;
    const std::int32_t f = cfg_.cell_factor;
    for (std::int32_t dx = 0; dx < f; ++dx)
      for (std::int32_t dy = 0; dy < f; ++dy)
        for (std::int32_t dz = 0; dz < f; ++dz)
          voxels_.erase(pack_key_unchecked(c.x * f + dx, c.y * f + dy, c.z * f + dz));
    stats_[si].live = false;
    stats_[si].dirty = false;
    free_stats_.push_back(si);
  }

  Config cfg_;
  double inv_v0_ = 2.0, cell_size_ = 1.5, inv_cell_ = 1.0 / 1.5, inv_tile_ = 1.0 / 32.0;
  FloorDivider cell_div_{3};  // level-0 key -> level-1 key, per axis (cell_factor)
  double margin_frac_ = 0.2;
  VoxelTable voxels_;
  // Level-1 cells: statistics and surfel at one index (dense; free ones, reused, in
  // free_stats_), found through the brick index.
  fastlo::detail::BrickIndex cell_index_;
  std::vector<CellStats> stats_;
  std::vector<Surfel> surfels_;
  std::vector<std::uint32_t> free_stats_;
  fastlo::detail::MapRevision revision_;
  std::vector<std::uint32_t> dirty_;
  std::vector<std::uint32_t> fallback_;  // refit_dirty scratch
  PlaneFitBatch fit_batch_;               // refit_dirty scratch: the fits of one pass
  std::vector<std::uint32_t> fit_cells_;  // the cell of each fit in fit_batch_
  std::vector<PlaneFit> fits_;
  std::vector<std::uint64_t> block_keys_;    // insert_moments scratch
  std::vector<std::uint64_t> block_hashes_;  // mix64 of block_keys_
  tsl::robin_map<std::uint64_t, std::vector<std::uint64_t>, PackedKeyHash> tiles_;
};

}  // namespace fastlo::correspondence
