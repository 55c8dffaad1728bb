// SPDX-License-Identifier: MIT
#pragma once
/// Point-to-plane ICP: Gauss-Newton on SE(3) with IRLS weights from a robust kernel.
///
/// Parameterisation. A pose T = (R, t) is updated by delta = (rho, phi) as
///   R <- exp(phi^) R,  t <- t + rho,
/// i.e. a rotation about the sensor's own position, not the world origin. The residual of a
/// source point p against its plane (n, d) is r = n . (R p + t) + d, with Jacobian
///   dr / d(rho, phi) = [ n^T, ((R p) x n)^T ],
/// whose rotation part has the sensor range as lever arm: well conditioned anywhere in the
/// world, which the degeneracy test below relies on.
///
/// Each iteration re-finds the correspondences (map.match at the current pose), lets an
/// adaptive kernel see the residuals (kernel::maybe_update), accumulates J^T W J and J^T W r in
/// double, and solves the 6x6 system. Degeneracy (Zhang, Kaess & Singh, ICRA 2016): the
/// information matrix is scaled so that rotation is measured as arc length at the mean range,
/// eigen-decomposed, and directions whose eigenvalue per unit weight is below
/// Config::degeneracy_threshold are removed from the update (solution remapping), so a corridor
/// or an open field does not drift along its unconstrained axes.
///
/// Accumulation runs over fixed chunks of points whose partial sums are added in chunk order, so
/// the result is bit-identical for any Reduction policy and thread count.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/correspondence/concept.hpp>
#include <fastlo/detail/reserve.hpp>
#include <fastlo/detail/select.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/registration/result.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <type_traits>
#include <vector>

namespace fastlo {

/// The spread of the points a source point stands for, when it is their mean: the Cholesky
/// factor L of their covariance C (lower triangular, L L^T = C), in the source's frame. Against
/// one plane (n, d) their squared distances sum to N ((n . q + d)^2 + |L^T R^T n|^2), q the mean
/// moved by the pose: a point with its spread registers as all its points would against the
/// plane found at their mean, at the cost of one match (PointToPlaneIcp::align). A zero L is a
/// point alone; the solver tells it by L(0, 0) == 0, so factor C plus a tiny ridge (the
/// odometry adds 1e-10 m^2) when its first variance may be zero.
using PointSpread = Eigen::Matrix3f;

struct RegistrationConfig {
  int max_iterations = 15;
  /// Converged when |rho| < translation_tolerance (m) and |phi| < rotation_tolerance (rad).
  double translation_tolerance = 1e-5;
  double rotation_tolerance = 1e-5;
  /// Matches with |r| above the gate are ignored. The first iteration's gate is
  /// max_correspondence_distance (metres); later ones are gate_sigmas robust standard
  /// deviations of the previous residuals, clamped to [min, max]. gate_sigmas = 0 keeps it fixed.
  double max_correspondence_distance = 1.0;
  double min_correspondence_distance = 0.1;
  double gate_sigmas = 3.0;
  /// Widen the kernel's scale with the gate (graduated non-convexity); see align().
  bool graduated = true;
  /// Fewer matches than this: give up and return the initial guess.
  std::size_t min_matches = 30;
  /// Kernels with an update hook (PKO): IRLS re-weightings of each linearisation before its
  /// step is taken (see align()); 0 = one weighting per linearisation, as for fixed kernels.
  int reweight_iterations = 10;
  /// Levenberg-Marquardt (Marquardt) damping: solve (H + lambda diag(H)) delta = -g.
  /// 0 = plain Gauss-Newton.
  double lm_lambda = 0.0;
  /// An eigenvalue of the scaled, unweighted information matrix below threshold * (matches)
  /// marks a degenerate direction.
  double degeneracy_threshold = 2e-3;
  /// Multiply the kernel weight by the plane's quality (planarity). Weak planes
  /// (PlaneMatch::planar false) are always weighted by their quality.
  bool weight_by_quality = true;
  /// Points per reduction chunk (fixes the summation order).
  std::size_t chunk_size = 512;
};

/// Runs chunks one after another. Parallel policies (registration/reduction_tbb.hpp) have the
/// same interface.
struct SequentialReduction {
  template <class F>
  void for_each_chunk(std::size_t n, F&& f) const {
    for (std::size_t i = 0; i < n; ++i) f(i);
  }
};

namespace detail {
/// J^T W J, J^T W r, cost, weight sum, count and lever-arm sum. The 6x6 sums are kept as full
/// row-major matrices although only the upper triangle is read: a full row of six is two
/// vector FMAs, the triangle's 21 entries 21 scalar ones. Entry (a, b), a <= b, receives exactly
/// the triangle's terms, (w J_a) J_b, in point order.
struct NormalEquations {
  alignas(32) std::array<double, 36> h{};
  // Unweighted J^T J of the planar matches: the geometry alone, for degeneracy (weak planes are
  // left out, so they never make a free direction look constrained).
  alignas(32) std::array<double, 36> geo{};
  std::array<double, 6> g{};
  double cost = 0.0;
  double wsum = 0.0;
  double range2 = 0.0;
  std::size_t count = 0;
  std::size_t planar = 0;  // matches in geo

  /// One match: Jacobian J (normal, lever arm x normal), residual r, weight w.
  inline void add(const double* J, double r, double w, bool on_plane) {
    for (int a = 0; a < 6; ++a) {
      const double wa = w * J[a];
      for (int b = 0; b < 6; ++b) h[6 * a + b] += wa * J[b];
      g[a] += wa * r;
    }
    if (on_plane) {
      for (int a = 0; a < 6; ++a)
        for (int b = 0; b < 6; ++b) geo[6 * a + b] += J[a] * J[b];
    }
    cost += 0.5 * w * r * r;
    wsum += w;
    range2 += J[3] * J[3] + J[4] * J[4] + J[5] * J[5];
    ++count;
    planar += on_plane ? 1 : 0;
  }
  /// A row of a source point's spread (PointSpread): Jacobian (0, c), residual r, the weight
  /// w of its point's own match. It adds to J^T W J and J^T W r only: the cost, the weights,
  /// the count and the geometry stay those of the matches.
  inline void add_spread(const double* c, double r, double w) {
    for (int a = 0; a < 3; ++a) {
      const double wa = w * c[a];
      for (int b = 0; b < 3; ++b) h[6 * (3 + a) + 3 + b] += wa * c[b];
      g[3 + a] += wa * r;
    }
  }
  void operator+=(const NormalEquations& o) {
    for (int k = 0; k < 36; ++k) h[k] += o.h[k];
    for (int k = 0; k < 36; ++k) geo[k] += o.geo[k];
    for (int k = 0; k < 6; ++k) g[k] += o.g[k];
    cost += o.cost;
    wsum += o.wsum;
    range2 += o.range2;
    count += o.count;
    planar += o.planar;
  }
  /// The symmetric matrix of the upper triangle of u.
  static Mat6d unpack(const std::array<double, 36>& u) {
    Mat6d H;
    for (int a = 0; a < 6; ++a)
      for (int b = a; b < 6; ++b) {
        H(a, b) = u[6 * a + b];
        H(b, a) = u[6 * a + b];
      }
    return H;
  }
  Mat6d hessian() const { return unpack(h); }
  Mat6d geometry() const { return unpack(geo); }
  Vec6d gradient() const { return Eigen::Map<const Vec6d>(g.data()); }
};
/// The constrained subspace of the last solve: projector in scaled coordinates, and the scale.
struct Subspace {
  Mat6d projector = Mat6d::Identity();
  Vec6d scale = Vec6d::Ones();
};

#if defined(__GNUC__) || defined(__clang__)
#define FASTLO_ICP_NOINLINE __attribute__((noinline))
#elif defined(_MSC_VER)
#define FASTLO_ICP_NOINLINE __declspec(noinline)
#else
#define FASTLO_ICP_NOINLINE
#endif

/// Map::MatchCache, or an empty stand-in for maps without one.
struct NoMatchCache {};
template <class Map, class = void>
struct MatchCacheSelect {
  using type = NoMatchCache;
};
template <class Map>
struct MatchCacheSelect<Map, std::enable_if_t<correspondence::has_match_cache_v<Map>>> {
  using type = typename Map::MatchCache;
};
template <class Map>
using MatchCacheOf = typename MatchCacheSelect<Map>::type;

/// What one iteration's chunk work reads and writes, per source point.
template <class Map>
struct IcpBuffers {
  const Vec3f* source = nullptr;
  MatchCacheOf<Map>* caches = nullptr;  // null: the map has no cache
  double* residual = nullptr;           // NaN: no match
  std::uint8_t* planar = nullptr;
  double* quality = nullptr;            // two-pass only
  std::array<double, 6>* jacobian = nullptr;  // two-pass only
  const PointSpread* spread = nullptr;        // null: points alone
  std::array<double, 12>* spread_rows = nullptr;  // two-pass with spread only
};

/// The rows a match's spread adds (PointSpread): for each column l of R L, the rotation
/// Jacobian l x n and the residual n . l, four doubles a row. L is lower triangular (a Cholesky
/// factor) or zero.
inline void spread_rows(const PointSpread& L, const Mat3d& R, const Vec3d& n, double* rows) {
  const Mat3d RL = R * L.cast<double>();
  for (int k = 0; k < 3; ++k) {
    const Vec3d l = RL.col(k);
    const Vec3d c = l.cross(n);
    rows[4 * k + 0] = c.x();
    rows[4 * k + 1] = c.y();
    rows[4 * k + 2] = c.z();
    rows[4 * k + 3] = n.dot(l);
  }
}

template <class Map>
inline bool linearize(const Vec3f& pf, const Map& map, const Mat3d& R, const Vec3d& t,
                      double gate, double* J, double& r, double& quality, bool& planar,
                      MatchCacheOf<Map>* cache) {
  const Vec3d rp = R * pf.cast<double>();
  const Vec3d q = rp + t;
  PlaneMatch m;
  bool found;
  if constexpr (correspondence::has_match_cache_v<Map>)
    found = map.match(q.cast<float>(), m, *cache);
  else
    found = map.match(q.cast<float>(), m);
  if (!found) return false;
  r = m.normal.dot(q) + m.offset;
  if (!(std::abs(r) <= gate)) return false;
  const Vec3d c = rp.cross(m.normal);
  J[0] = m.normal.x();
  J[1] = m.normal.y();
  J[2] = m.normal.z();
  J[3] = c.x();
  J[4] = c.y();
  J[5] = c.z();
  quality = m.quality;
  planar = m.planar;
  return true;
}

/// The factor a match's kernel weight is multiplied by: the plane's quality when weighting by
/// quality, and always for a weak plane (its quality is what makes it weak); else 1.
inline double quality_factor(double quality, bool planar, bool by_quality) {
  return by_quality || !planar ? quality : 1.0;
}

/// The IRLS weight of a residual: the kernel's at |r| / widen, times the quality factor.
template <class Kernel>
inline double irls_weight(const Kernel& k, double r, double quality, bool planar, double widen,
                          bool by_quality) {
  return k.weight(std::abs(r) / widen) * quality_factor(quality, planar, by_quality);
}

// The chunk bodies are functions of the map and kernel types only, compiled once and called by
// every Reduction policy: a chunk's sums are then the same machine code whatever runs the
// chunks. Inlined into each policy's loop, the compiler may contract a * b + c into FMAs
// differently per instantiation (GCC's default -ffp-contract=fast), and sequential and
// parallel results differed in the last bit.

/// Pass 1 of an iteration over points [b, e): matches, residuals and, when kFused (a kernel
/// without an update hook), the weighted sums into p; otherwise the Jacobians and qualities
/// for pass 2.
template <bool kFused, class Map, class Kernel>
FASTLO_ICP_NOINLINE void linearize_chunk(const IcpBuffers<Map>& buf, std::size_t b,
                                         std::size_t e, const Map& map, const Kernel& kernel,
                                         const Mat3d& R, const Vec3d& t, double gate,
                                         double widen, bool by_quality, NormalEquations& p) {
  if constexpr (kFused) p = NormalEquations{};
  std::array<double, 6> own{};        // the fused path's Jacobian
  std::array<double, 12> own_rows{};  // and its spread's rows
  for (std::size_t i = b; i < e; ++i) {
    double r = 0.0, q = 0.0;
    bool planar = true;
    double* J = kFused ? own.data() : buf.jacobian[i].data();
    const bool found = linearize(buf.source[i], map, R, t, gate, J, r, q, planar,
                                 buf.caches ? buf.caches + i : nullptr);
    buf.residual[i] = found ? r : std::numeric_limits<double>::quiet_NaN();
    buf.planar[i] = planar ? 1 : 0;
    // A point alone (a zero PointSpread: its first column is zero) adds no rows; in the
    // two-pass path its stored rows are zeros.
    const bool spread = buf.spread && buf.spread[i](0, 0) != 0.0f;
    double* rows = kFused ? own_rows.data() : (buf.spread ? buf.spread_rows[i].data() : nullptr);
    if (found && spread)
      spread_rows(buf.spread[i], R, Vec3d(J[0], J[1], J[2]), rows);
    else if (!kFused && found && buf.spread)
      std::fill(rows, rows + 12, 0.0);
    if constexpr (kFused) {
      if (found) {
        const double w = irls_weight(kernel, r, q, planar, widen, by_quality);
        p.add(J, r, w, planar);
        if (spread)
          for (int k = 0; k < 3; ++k) p.add_spread(rows + 4 * k, rows[4 * k + 3], w);
      }
    } else {
      buf.quality[i] = q;
    }
  }
}

/// Pass 2 (kernels with an update hook) over points [b, e): the weighted sums into p.
template <class Map, class Kernel>
FASTLO_ICP_NOINLINE void accumulate_chunk(const IcpBuffers<Map>& buf, std::size_t b,
                                          std::size_t e, const Kernel& kernel, double widen,
                                          bool by_quality, NormalEquations& p) {
  p = NormalEquations{};
  for (std::size_t i = b; i < e; ++i) {
    const double r = buf.residual[i];
    if (std::isnan(r)) continue;
    const bool planar = buf.planar[i] != 0;
    // A local copy: p's sums cannot alias it, so add() keeps it in registers.
    const std::array<double, 6> J = buf.jacobian[i];
    const double w = irls_weight(kernel, r, buf.quality[i], planar, widen, by_quality);
    p.add(J.data(), r, w, planar);
    if (buf.spread) {
      const double* rows = buf.spread_rows[i].data();
      for (int k = 0; k < 3; ++k) p.add_spread(rows + 4 * k, rows[4 * k + 3], w);
    }
  }
}
#undef FASTLO_ICP_NOINLINE
}  // namespace detail

/// A reusable point-to-plane ICP solver. Keeping one across frames keeps its buffers.
template <class Reduction = SequentialReduction>
class PointToPlaneIcp {
 public:
  explicit PointToPlaneIcp(const RegistrationConfig& cfg = {}, Reduction red = {})
      : cfg_(cfg), red_(red) {}

  const RegistrationConfig& config() const { return cfg_; }
  RegistrationConfig& config() { return cfg_; }

  /// Allocate, and touch, the buffers align() needs for up to n source points against a Map
  /// with a Kernel, so that the first registrations do not page-fault on them (a first touch
  /// costs ~10 us a 4 KiB page on a VM; real6's first registration touched ~120 pages).
  template <class Map, class Kernel>
  void reserve(std::size_t n) {
    detail::reserve_touched(partial_, chunks_for(n), detail::NormalEquations{});
    detail::reserve_touched(residual_, n, 0.0);
    detail::reserve_touched(planar_, n, std::uint8_t{0});
    detail::reserve_touched(abs_, n, 0.0);
    detail::reserve_touched(select_, n, 0.0);
    if constexpr (kernel::has_update_v<Kernel>) {
      detail::reserve_touched(qual_, n, 0.0);
      detail::reserve_touched(jac_, n, std::array<double, 6>{});
      if (cfg_.reweight_iterations > 0) detail::reserve_touched(lin_, 8 * n, 0.0);
    }
    if constexpr (correspondence::has_match_cache_v<Map>)
      detail::reserve_touched(cache_bytes_, cache_bytes_for<Map>(n), static_cast<unsigned char>(0));
  }

  /// Whether align() may start from the match caches its previous call left (maps with a
  /// MatchCache; the others have nothing to keep).
  enum class Caches {
    kFresh,  ///< start without them
    /// Keep them: source holds the previous call's points in the same order (moved or not), and
    /// the map is the previous call's, unchanged. Each cache is then still exact (a match
    /// answers as without it, bit for bit, only sooner). Taken as kFresh when the previous call
    /// had another map, map type or number of points, or when the map has changed since: maps
    /// with `revision()` (both built-in ones) are checked; for others it is the caller's
    /// promise, and a changed KD-tree-like map would leave its caches pointing into freed
    /// memory.
    kKeepSameMap,
  };

  /// Align source (sensor frame) to map, starting from initial (T_world_sensor). `spread`,
  /// when given (one per source point), makes each source point the mean of the points its
  /// PointSpread describes, registered as all of them would be against the plane matched at
  /// the mean.
  template <class Map, class Kernel>
  RegistrationResult align(const Cloud& source, const Map& map, Kernel& kernel,
                           const SE3d& initial, Caches caches_use = Caches::kFresh,
                           const std::vector<PointSpread>* spread = nullptr) {
    correspondence::require_map<Map>();
    kernel::require_kernel<Kernel>();
    RegistrationResult res;
    res.pose = initial;
    res.source_points = source.size();
    if (source.empty()) {
      res.status = RegistrationStatus::kEmptySource;
      return res;
    }
    if (map.empty()) {
      res.status = RegistrationStatus::kEmptyMap;
      return res;
    }
    if (spread && spread->size() != source.size())
      throw std::invalid_argument(
          "fastlo::PointToPlaneIcp::align: spread must hold one PointSpread per source point");
    const std::size_t n = source.size();
    const std::size_t chunk = std::max<std::size_t>(1, cfg_.chunk_size);
    const std::size_t nchunks = chunks_for(n);
    partial_.resize(nchunks);
    residual_.resize(n);
    planar_.resize(n);
    if constexpr (kernel::has_update_v<Kernel>) {
      qual_.resize(n);
      jac_.resize(n);
      if (spread) spread_rows_.resize(n);
    }
    spread_ = spread;
    // One match cache per source point, for maps that offer it (correspondence/concept.hpp):
    // iteration k + 1's search starts from what iteration k found for the same point.
    using Cache = detail::MatchCacheOf<Map>;
    Cache* caches = nullptr;
    if constexpr (correspondence::has_match_cache_v<Map>) {
      cache_bytes_.resize(cache_bytes_for<Map>(n));
      void* raw = cache_bytes_.data();
      std::size_t space = cache_bytes_.size();
      caches = static_cast<Cache*>(std::align(alignof(Cache), n * sizeof(Cache), raw, space));
      std::uint64_t revision = 0;
      if constexpr (correspondence::has_revision_v<Map>) revision = map.revision();
      const bool keep = caches_use == Caches::kKeepSameMap && cache_map_ == &map &&
                        cache_type_ == &cache_tag<Cache> && cache_points_ == n &&
                        cache_revision_ == revision;
      if (!keep)
        for (std::size_t i = 0; i < n; ++i) new (caches + i) Cache();
      cache_map_ = &map;
      cache_type_ = &cache_tag<Cache>;
      cache_points_ = n;
      cache_revision_ = revision;
    }
    detail::IcpBuffers<Map> buf;
    buf.source = source.data();
    buf.caches = caches;
    buf.residual = residual_.data();
    buf.planar = planar_.data();
    buf.quality = qual_.data();
    buf.jacobian = jac_.data();
    buf.spread = spread ? spread->data() : nullptr;
    buf.spread_rows = spread_rows_.data();

    Mat3d R = initial.linear();
    Vec3d t = initial.translation();
    res.status = RegistrationStatus::kMaxIterations;
    detail::NormalEquations ne;
    detail::Subspace sub;
    double gate = cfg_.max_correspondence_distance;
    Vec3d t_prev2 = t;
    Mat3d R_prev2 = R;
    // A kernel without an update hook weights a residual the same before and after it sees
    // the iteration's residuals, so pass 2 (the weighted normal equations) runs inside pass 1,
    // point by point in the same order, with no Jacobian stored and read back.
    constexpr bool kFused = !kernel::has_update_v<Kernel>;
    for (int it = 0; it < cfg_.max_iterations; ++it) {
      // Graduated non-convexity: while the gate is wider than its floor, the kernel's scale is
      // widened by the same factor (it sees r / widen), so a redescending kernel far from the
      // solution does not lock onto the few points that happen to be close. Once converged the
      // gate is at its floor and the kernel is exactly the user's. Adaptive kernels (with an
      // update hook) choose their own scale and see raw residuals.
      double widen = 1.0;
      if constexpr (kFused) {
        if (cfg_.graduated && cfg_.min_correspondence_distance > 0.0)
          widen = std::max(1.0, gate / cfg_.min_correspondence_distance);
      }
      // Pass 1: correspondences, residuals and Jacobians at the current pose.
      red_.for_each_chunk(nchunks, [&](std::size_t c) {
        detail::linearize_chunk<kFused>(buf, c * chunk, std::min(n, (c + 1) * chunk), map,
                                        kernel, R, t, gate, widen, cfg_.weight_by_quality,
                                        partial_[c]);
      });
      // The residual distribution (kernel update, next gate) is that of the planar matches:
      // weak planes are thick by definition and would inflate both.
      if constexpr (!kFused) {
        collect_planar_residuals(n);
        kernel::maybe_update(kernel, abs_.data(), abs_.size(), it);
        // Pass 2: weighted normal equations, per chunk.
        red_.for_each_chunk(nchunks, [&](std::size_t c) {
          detail::accumulate_chunk(buf, c * chunk, std::min(n, (c + 1) * chunk), kernel, widen,
                                   cfg_.weight_by_quality, partial_[c]);
        });
      }
      // Robust spread of this iteration's residuals (1.4826 MAD), for the next gate; 0 where
      // it cannot change that gate (gate_spread).
      const double spread = cfg_.gate_sigmas > 0.0 ? gate_spread(n, !kFused) : 0.0;
      ne = detail::NormalEquations{};
      for (std::size_t c = 0; c < nchunks; ++c) ne += partial_[c];

      res.iterations = it + 1;
      if (ne.count < cfg_.min_matches || !(ne.wsum > 0.0)) {
        res.status = RegistrationStatus::kTooFewMatches;
        res.pose = initial;
        res.inliers = ne.count;
        return res;
      }
      Vec6d delta;
      if (!solve(ne, res, delta, sub)) {
        res.status = RegistrationStatus::kNumericalFailure;
        res.pose = initial;
        return res;
      }
      // Adaptive kernels: iterate the weights on this linearisation before stepping.
      if constexpr (!kFused) reweight(n, kernel, sub, delta);
      // The next iteration's gate: gate_sigmas robust deviations of the residuals, but never
      // less than twice how far the last update moved a typical point, so the gate does not
      // close while the pose is still travelling (a turn the prediction missed); within
      // [min, max].
      if (cfg_.gate_sigmas > 0.0) {
        const double lever = std::sqrt(ne.range2 / std::max<std::size_t>(1, ne.count));
        const double moved = delta.head<3>().norm() + lever * delta.tail<3>().norm();
        gate = std::clamp(std::max(cfg_.gate_sigmas * spread, 2.0 * moved),
                          cfg_.min_correspondence_distance, cfg_.max_correspondence_distance);
      }
      const Vec3d t_prev = t;
      const Mat3d R_prev = R;
      t += delta.head<3>();
      R = so3::exp(delta.tail<3>()) * R;
      if (delta.head<3>().norm() < cfg_.translation_tolerance &&
          delta.tail<3>().norm() < cfg_.rotation_tolerance) {
        res.status = RegistrationStatus::kConverged;
        break;
      }
      // A correspondence set that flips between two states makes the iterate alternate between
      // two poses; once it is back where it was two steps ago, stop half-way between them.
      if (it >= 2 && (t - t_prev2).norm() < 0.1 * cfg_.translation_tolerance &&
          so3::log(R * R_prev2.transpose()).norm() < 0.1 * cfg_.rotation_tolerance) {
        t = 0.5 * (t + t_prev);
        R = so3::exp(0.5 * so3::log(R * R_prev.transpose())) * R_prev;
        res.status = RegistrationStatus::kConverged;
        break;
      }
      t_prev2 = t_prev;
      R_prev2 = R_prev;
    }
    // Solution remapping over the whole solve, not only the last step: an early iteration
    // (wide gate, different correspondences) may have seen a direction as constrained that the
    // converged geometry leaves free. The total update is projected onto the final constrained
    // subspace, so the free directions stay exactly at the initial guess.
    if (res.degenerate) {
      Vec6d total;
      total.head<3>() = t - initial.translation();
      total.tail<3>() = so3::log(R * initial.linear().transpose());
      const Vec6d scaled = sub.scale.cwiseInverse().asDiagonal() * total;
      const Vec6d kept = sub.scale.asDiagonal() * (sub.projector * scaled);
      t = initial.translation() + kept.head<3>();
      R = so3::exp(kept.tail<3>()) * initial.linear();
    }
    res.pose.linear() = so3::normalize(R);
    res.pose.translation() = t;
    if (res.iterations > 0) res.covariance = covariance(ne, sub);
    res.inliers = ne.count;
    res.cost = ne.cost;
    res.rms = ne.wsum > 0.0 ? std::sqrt(2.0 * ne.cost / ne.wsum) : 0.0;
    return res;
  }

 private:
  // Reduction chunks of n source points (align's partial sums), and the bytes of their match
  // caches with alignment slack: align() and reserve() must agree on both.
  std::size_t chunks_for(std::size_t n) const {
    const std::size_t chunk = std::max<std::size_t>(1, cfg_.chunk_size);
    return (n + chunk - 1) / chunk;
  }
  template <class Map>
  static std::size_t cache_bytes_for(std::size_t n) {
    using Cache = detail::MatchCacheOf<Map>;
    return n * sizeof(Cache) + alignof(Cache);
  }

  /// Whether point i's residual is a planar match's: the residuals the gate and an adaptive
  /// kernel see.
  bool planar_match(std::size_t i) const {
    // Both tested, as integers: && made gate_spread's count loop branch on every point.
    const unsigned finite = std::isnan(residual_[i]) ? 0u : 1u;
    return (finite & static_cast<unsigned>(planar_[i] != 0)) != 0u;
  }

  /// abs_ = |r| of the planar matches among residual_[0, n), in point order.
  void collect_planar_residuals(std::size_t n) {
    abs_.clear();
    for (std::size_t i = 0; i < n; ++i)
      if (planar_match(i)) abs_.push_back(std::abs(residual_[i]));
  }

  /// 1.4826 x the median |r| of the planar matches (abs_ already holds them when `collected`),
  /// for the next gate, gate_sigmas x spread clamped to [min, max]_correspondence_distance;
  /// 0 when there are none, or when the median is too small to lift the gate off its floor
  /// (gate_sigmas x spread <= min_correspondence_distance): the gate is then the same
  /// whatever the median is. Counting the residuals under that bound decides it exactly
  /// (they are a prefix of the sorted residuals) at ~2 cycles a point, where the median's
  /// selection took 4-8 us an iteration of ~700 matches, mostly mispredicted branches; after
  /// the first iterations the gate is at its floor, and the selection runs only before.
  double gate_spread(std::size_t n, bool collected) {
    const double gate_floor = cfg_.min_correspondence_distance, sigmas = cfg_.gate_sigmas;
    std::size_t total = 0, below = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const bool use = planar_match(i);
      total += static_cast<std::size_t>(use);
      below += static_cast<std::size_t>(use &
                                        (sigmas * (1.4826 * std::abs(residual_[i])) <= gate_floor));
    }
    if (total == 0 || below > total / 2) return 0.0;  // no matches, or the median is low
    if (!collected) collect_planar_residuals(n);
    return 1.4826 * detail::kth_smallest(abs_, abs_.size() / 2, select_);
  }

  /// Solve the (possibly damped) normal equations with degeneracy-aware remapping; fills the
  /// result's eigenvalues and degeneracy flags, and the subspace the covariance needs.
  bool solve(const detail::NormalEquations& ne, RegistrationResult& res, Vec6d& delta,
             detail::Subspace& sub) const {
    if (!ne.hessian().allFinite() || !ne.gradient().allFinite()) return false;
    if (!constrained_subspace(ne, res, sub)) return false;
    return step(ne, sub, delta);
  }

  /// The constrained subspace of the normal equations' geometry, and the result's eigenvalues
  /// and degeneracy flags.
  bool constrained_subspace(const detail::NormalEquations& ne, RegistrationResult& res,
                            detail::Subspace& sub) const {
    // Rotation measured as arc length at the RMS lever arm.
    const double L = std::max(1.0, std::sqrt(ne.range2 / std::max<std::size_t>(1, ne.count)));
    Vec6d s;
    s << 1, 1, 1, 1 / L, 1 / L, 1 / L;
    const auto S = s.asDiagonal();
    // Degeneracy is a property of the geometry, not of the current weights: a redescending
    // kernel far from the solution weights only a few points, which must not freeze the others'
    // directions. So directions come from the unweighted information matrix.
    const Mat6d Gs = S * ne.geometry() * S;
    Eigen::SelfAdjointEigenSolver<Mat6d> eg(Gs);
    if (eg.info() != Eigen::Success) return false;
    const Vec6d lam = eg.eigenvalues();
    const Mat6d V = eg.eigenvectors();
    res.eigenvalues = lam;
    const double floor = cfg_.degeneracy_threshold * static_cast<double>(ne.planar);
    Vec6d keep = Vec6d::Zero();
    unsigned mask = 0;
    for (int i = 0; i < 6; ++i) {
      if (lam[i] > floor) {
        keep[i] = 1.0;
      } else {
        mask |= 1u << i;
      }
    }
    res.degenerate = mask != 0;
    res.degenerate_mask = mask;
    sub.projector = V * keep.asDiagonal() * V.transpose();  // onto the constrained subspace
    sub.scale = s;
    return true;
  }

  /// The Gauss-Newton (or damped) step of the weighted normal equations, restricted to the
  /// constrained subspace sub: (P Hs P + Q) ds = -P gs, Q = the projector onto the degenerate
  /// directions, which pins their component to zero.
  bool step(const detail::NormalEquations& ne, const detail::Subspace& sub, Vec6d& delta) const {
    const Mat6d H = ne.hessian();
    const Vec6d g = ne.gradient();
    const auto S = sub.scale.asDiagonal();
    const Mat6d& P = sub.projector;
    Mat6d Hs = S * H * S;
    if (cfg_.lm_lambda > 0.0) Hs.diagonal() *= 1.0 + cfg_.lm_lambda;
    const Mat6d Q = Mat6d::Identity() - P;
    const double tiny = std::max(1e-12, 1e-9 * Hs.trace());
    const Mat6d A = P * Hs * P + Q * tiny;
    const Eigen::LDLT<Mat6d> ldlt(A);
    const Vec6d ds = P * ldlt.solve(-(P * (S * g)));
    delta = S * ds;
    return delta.allFinite();
  }

  /// IRLS on the current linearisation r_i(delta) = r_i + J_i delta (the Jacobians and
  /// residuals of pass 1): re-weight at the residuals the step would give, solve again in the
  /// same subspace, until the step settles. An adaptive kernel's threshold sits near the
  /// residuals' spread, so most residuals lie on the kernel's linear part, and one weighting
  /// per linearisation converges linearly: PKO on real6 halved its error each iteration and
  /// ran to the iteration cap. Re-weighting costs one pass over the matches, with no map
  /// lookup. The fixed point is the one of plain IRLS: sum of w(r) r J = 0.
  template <class Kernel>
  void reweight(std::size_t n, const Kernel& kernel, const detail::Subspace& sub, Vec6d& delta) {
    if (cfg_.reweight_iterations <= 0) return;
    // The matches, packed: Jacobian, residual and the weight's quality factor, 8 doubles each,
    // then their spread's rows (align's spread), 12 more.
    const bool with_spread = spread_ != nullptr;
    const std::size_t stride = with_spread ? 20 : 8;
    lin_.clear();
    for (std::size_t i = 0; i < n; ++i) {
      if (std::isnan(residual_[i])) continue;
      const double* J = jac_[i].data();
      const double q = detail::quality_factor(qual_[i], planar_[i] != 0, cfg_.weight_by_quality);
      lin_.insert(lin_.end(), {J[0], J[1], J[2], J[3], J[4], J[5], residual_[i], q});
      if (with_spread) lin_.insert(lin_.end(), spread_rows_[i].begin(), spread_rows_[i].end());
    }
    const std::size_t m = lin_.size() / stride;
    for (int k = 0; k < cfg_.reweight_iterations; ++k) {
      detail::NormalEquations ne;
      const double* e = lin_.data();
      for (std::size_t i = 0; i < m; ++i, e += stride) {
        double r = e[6];
        for (int a = 0; a < 6; ++a) r += e[a] * delta[a];
        const double w = kernel.weight(std::abs(r)) * e[7];
        ne.add(e, r, w, false);  // h and g; no geometry
        if (with_spread) {
          for (int j = 0; j < 3; ++j) {
            const double* row = e + 8 + 4 * j;
            const double rj = row[3] + row[0] * delta[3] + row[1] * delta[4] + row[2] * delta[5];
            ne.add_spread(row, rj, w);
          }
        }
      }
      Vec6d eps;
      if (!(ne.wsum > 0.0) || !step(ne, sub, eps)) return;
      delta += eps;
      // Settled: the last re-weighting moved the step by under a tenth of it (far from the
      // solution, the next linearisation corrects the rest) or of the tolerances.
      const double dt = std::max(cfg_.translation_tolerance, delta.head<3>().norm());
      const double dr = std::max(cfg_.rotation_tolerance, delta.tail<3>().norm());
      if (eps.head<3>().norm() < 0.1 * dt && eps.tail<3>().norm() < 0.1 * dr) return;
    }
  }

  /// Covariance of the weighted problem on the constrained subspace (pseudo-inverse), for the
  /// last solve's normal equations and subspace: computed once, after the last iteration.
  static Mat6d covariance(const detail::NormalEquations& ne, const detail::Subspace& sub) {
    const auto S = sub.scale.asDiagonal();
    const Mat6d& P = sub.projector;
    const Mat6d Hp = P * (S * ne.hessian() * S) * P;
    Eigen::SelfAdjointEigenSolver<Mat6d> eh(Hp);
    Vec6d inv = Vec6d::Zero();
    const double hmax = std::max(1e-300, eh.eigenvalues().maxCoeff());
    for (int i = 0; i < 6; ++i)
      if (eh.eigenvalues()[i] > 1e-12 * hmax) inv[i] = 1.0 / eh.eigenvalues()[i];
    const double dof = std::max(1.0, ne.wsum - 6.0);
    const double sigma2 = 2.0 * ne.cost / dof;
    return sigma2 * (S * (eh.eigenvectors() * inv.asDiagonal() *
                          eh.eigenvectors().transpose()) * S);
  }

  RegistrationConfig cfg_;
  Reduction red_;
  std::vector<detail::NormalEquations> partial_;
  std::vector<double> residual_, qual_, abs_;
  std::vector<double> select_;  // gate_spread's scratch (detail::kth_smallest)
  std::vector<double> lin_;  // reweight(): the packed matches, 8 doubles each
  std::vector<std::uint8_t> planar_;
  std::vector<std::array<double, 6>> jac_;
  std::vector<std::array<double, 12>> spread_rows_;  // two-pass with spread: the rows a point
  const std::vector<PointSpread>* spread_ = nullptr;  // align's spread, for reweight()
  std::vector<unsigned char> cache_bytes_;  // Map::MatchCache per source point (align)
  // What the caches in cache_bytes_ were filled for (Caches::kKeepSameMap): the map, the cache
  // type (one address per type), the number of points and the map's revision (0 without one).
  template <class C>
  static constexpr char cache_tag = 0;
  const void* cache_map_ = nullptr;
  const void* cache_type_ = nullptr;
  std::size_t cache_points_ = 0;
  std::uint64_t cache_revision_ = 0;
};

/// One-shot convenience wrapper.
template <class Map, class Kernel>
RegistrationResult register_point_to_plane(const Cloud& source, const Map& map, Kernel& kernel,
                                           const SE3d& initial,
                                           const RegistrationConfig& cfg = {}) {
  PointToPlaneIcp<> icp(cfg);
  return icp.align(source, map, kernel, initial);
}

}  // namespace fastlo
