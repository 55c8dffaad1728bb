// SPDX-License-Identifier: MIT
#pragma once
/// Loop-candidate retrieval over keyframe place descriptors, and the verification hand-off.
///
/// Every keyframe's descriptor is stored with its odometry pose. Keyframes at least
/// min_keyframe_gap older than the query have their rotation-invariant keys in a KD-tree
/// (nanoflann), rebuilt every rebuild_every keyframes; the few eligible ones added since the last
/// rebuild are searched linearly. The num_candidates nearest keys are compared with the full
/// descriptor. Unlike the reference (which only looks within 5 m of the drifted position and so
/// misses loops after large drift), position gating is optional and its radius grows with the
/// distance travelled since the candidate. Verification (ICP) is the caller's: see
/// close_last() and docs/loop_closure.md#integration.
#include <fastlo/core/assert.hpp>
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/loop/types.hpp>

#include <nanoflann.hpp>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

namespace fastlo::loop {

/// Verification callback: given a candidate and the descriptor's initial guess of T_match_query
/// (yaw only, zero translation), run registration of the query keyframe against the matched one
/// and return the edge if it passes your acceptance test, std::nullopt otherwise.
using Verifier =
    std::function<std::optional<LoopEdge>(const LoopCandidate&, const SE3d& initial_guess)>;

template <class DescriptorPolicy>
class LoopDetector {
 public:
  using Policy = DescriptorPolicy;
  using Descriptor = typename Policy::Descriptor;
  using Key = typename Policy::Key;

  struct Config {
    /// Candidates must be at least this many keyframes older than the query.
    int min_keyframe_gap = 50;
    /// Nearest keys compared with the full descriptor per query.
    int num_candidates = 10;
    /// Rebuild the KD-tree once this many eligible keyframes are not in it.
    int rebuild_every = 50;
    /// Optional position gating: a candidate is kept only when its odometry position lies within
    /// max_position_radius_base + radius_growth_per_m * (distance travelled between the two
    /// keyframes) of the query's, so that the radius follows the odometry drift.
    bool use_position_gating = false;
    double max_position_radius_base = 10.0;
    double radius_growth_per_m = 0.05;
  };

  explicit LoopDetector(const Policy& policy = Policy{}, const Config& config = Config{})
      : policy_(policy), config_(config) {
    require_descriptor_policy<Policy>();
    FASTLO_CHECK(config_.min_keyframe_gap >= 1, "LoopDetector: min_keyframe_gap must be >= 1");
    FASTLO_CHECK(config_.num_candidates >= 1, "LoopDetector: num_candidates must be >= 1");
    FASTLO_CHECK(config_.rebuild_every >= 1, "LoopDetector: rebuild_every must be >= 1");
  }

  LoopDetector(const LoopDetector& other)
      : policy_(other.policy_),
        config_(other.config_),
        descriptors_(other.descriptors_),
        keys_(other.keys_),
        positions_(other.positions_),
        travelled_(other.travelled_) {
    rebuild_index(other.index_ ? other.index_->cloud.keys.size() : 0);
  }
  LoopDetector& operator=(const LoopDetector& other) {
    if (this != &other) *this = LoopDetector(other);
    return *this;
  }
  LoopDetector(LoopDetector&&) noexcept = default;
  LoopDetector& operator=(LoopDetector&&) noexcept = default;

  const Policy& policy() const { return policy_; }
  const Config& config() const { return config_; }
  std::size_t size() const { return descriptors_.size(); }
  const Descriptor& descriptor(std::size_t i) const { return descriptors_.at(i); }

  /// Add a keyframe (points in its own sensor frame) with its odometry pose T_world_sensor.
  /// Returns the keyframe's index (0, 1, 2, ...), which is also the pose-graph node to use.
  std::size_t add(const Cloud& keyframe_points_sensor, const SE3d& odom_pose) {
    return add_descriptor(policy_.compute(keyframe_points_sensor), odom_pose);
  }

  /// Same, with a descriptor computed elsewhere (e.g. on another thread).
  std::size_t add_descriptor(Descriptor descriptor, const SE3d& odom_pose) {
    const Vec3d p = odom_pose.translation();
    travelled_.push_back(positions_.empty() ? 0.0
                                            : travelled_.back() + (p - positions_.back()).norm());
    positions_.push_back(p);
    keys_.push_back(policy_.key(descriptor));
    descriptors_.push_back(std::move(descriptor));
    const std::size_t eligible = eligible_count(descriptors_.size() - 1);
    const std::size_t indexed = index_ ? index_->cloud.keys.size() : 0;
    if (eligible >= indexed + static_cast<std::size_t>(config_.rebuild_every)) {
      rebuild_index(eligible);
    }
    return descriptors_.size() - 1;
  }

  /// Replace the stored keyframe positions after a pose-graph optimisation, so that position
  /// gating uses corrected positions. poses.size() must equal size().
  void update_poses(const std::vector<SE3d>& poses) {
    FASTLO_CHECK(poses.size() == positions_.size(),
                 "LoopDetector::update_poses: one pose per keyframe expected");
    for (std::size_t i = 0; i < poses.size(); ++i) positions_[i] = poses[i].translation();
  }

  /// Every candidate compared for keyframe `query` (the nearest keys, after gating), sorted by
  /// descriptor distance, accepted or not. For diagnostics and tuning.
  std::vector<LoopCandidate> candidates(std::size_t query) const {
    FASTLO_CHECK(query < descriptors_.size(), "LoopDetector::candidates: no such keyframe");
    std::vector<LoopCandidate> out;
    const std::size_t eligible = eligible_count(query);
    if (eligible == 0) return out;
    const std::size_t want = static_cast<std::size_t>(config_.num_candidates) *
                             (config_.use_position_gating ? 4u : 1u);
    std::vector<std::pair<float, std::size_t>> near = nearest_keys(keys_[query], eligible, want);
    for (const auto& [key_d2, idx] : near) {
      if (out.size() >= static_cast<std::size_t>(config_.num_candidates)) break;
      if (config_.use_position_gating && !within_gate(query, idx)) continue;
      const Match m = policy_.compare(descriptors_[query], descriptors_[idx]);
      LoopCandidate c;
      c.query = query;
      c.match = idx;
      c.distance = m.distance;
      c.yaw = m.yaw;
      c.key_distance = std::sqrt(static_cast<double>(key_d2));
      out.push_back(c);
    }
    std::sort(out.begin(), out.end(), [](const LoopCandidate& a, const LoopCandidate& b) {
      return a.distance < b.distance || (a.distance == b.distance && a.match < b.match);
    });
    return out;
  }

  /// Candidates for keyframe `query` whose distance is within the policy's accept_distance,
  /// best first.
  std::vector<LoopCandidate> query(std::size_t query) const {
    std::vector<LoopCandidate> out = candidates(query);
    const double accept = policy_.config().accept_distance;
    out.erase(std::remove_if(out.begin(), out.end(),
                             [accept](const LoopCandidate& c) { return c.distance > accept; }),
              out.end());
    return out;
  }

  /// query() for the most recently added keyframe (empty when there is none).
  std::vector<LoopCandidate> query_last() const {
    if (descriptors_.empty()) return {};
    return query(descriptors_.size() - 1);
  }

  /// Try the accepted candidates of the last keyframe best first; return the first edge the
  /// verifier accepts. The verifier gets yaw_guess(candidate.yaw) as its initial T_match_query.
  /// Works with any callable of Verifier's signature (a lambda needs no std::function).
  template <class Verify>
  std::optional<LoopEdge> close_last(Verify&& verify) const {
    for (const LoopCandidate& c : query_last()) {
      std::optional<LoopEdge> edge = verify(c, yaw_guess(c.yaw));
      if (edge) {
        edge->query = c.query;
        edge->match = c.match;
        return edge;
      }
    }
    return std::nullopt;
  }

 private:
  /// nanoflann dataset adaptor over a snapshot of keys (owned, so the tree never dangles).
  struct KeyCloud {
    std::vector<Key> keys;
    std::size_t kdtree_get_point_count() const { return keys.size(); }
    float kdtree_get_pt(std::size_t i, std::size_t d) const {
      return keys[i][static_cast<Eigen::Index>(d)];
    }
    template <class BBox>
    bool kdtree_get_bbox(BBox&) const {
      return false;
    }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, KeyCloud>,
                                                   KeyCloud, Policy::kKeySize, std::uint32_t>;
  struct Index {
    KeyCloud cloud;
    std::unique_ptr<Tree> tree;
  };

  /// Keyframes 0 .. eligible_count(q) - 1 may be candidates for keyframe q.
  std::size_t eligible_count(std::size_t query) const {
    const std::size_t gap = static_cast<std::size_t>(config_.min_keyframe_gap);
    return query >= gap ? query - gap + 1 : 0;
  }

  void rebuild_index(std::size_t count) {
    if (count == 0) {
      index_.reset();
      return;
    }
    auto idx = std::make_unique<Index>();
    idx->cloud.keys.assign(keys_.begin(), keys_.begin() + static_cast<std::ptrdiff_t>(count));
    idx->tree = std::make_unique<Tree>(static_cast<int>(Policy::kKeySize), idx->cloud,
                                       nanoflann::KDTreeSingleIndexAdaptorParams(10));
    index_ = std::move(idx);
  }

  /// Up to `want` (squared key distance, index) pairs among keyframes [0, eligible), nearest first.
  std::vector<std::pair<float, std::size_t>> nearest_keys(const Key& k, std::size_t eligible,
                                                          std::size_t want) const {
    std::vector<std::pair<float, std::size_t>> out;
    std::size_t tree_n = index_ ? index_->cloud.keys.size() : 0;
    if (tree_n > eligible) tree_n = 0;  // querying an old keyframe: the tree holds newer ones
    if (tree_n > 0) {
      const std::size_t n = std::min(want, tree_n);
      std::vector<std::uint32_t> ids(n);
      std::vector<float> d2(n);
      const std::size_t found = index_->tree->knnSearch(k.data(), n, ids.data(), d2.data());
      for (std::size_t i = 0; i < found; ++i) out.emplace_back(d2[i], ids[i]);
    }
    for (std::size_t i = tree_n; i < eligible; ++i) {
      out.emplace_back((keys_[i] - k).squaredNorm(), i);
    }
    std::sort(out.begin(), out.end());
    if (out.size() > want) out.resize(want);
    return out;
  }

  bool within_gate(std::size_t query, std::size_t cand) const {
    const double travelled = travelled_[query] - travelled_[cand];
    const double radius =
        config_.max_position_radius_base + config_.radius_growth_per_m * travelled;
    return (positions_[query] - positions_[cand]).norm() <= radius;
  }

  Policy policy_;
  Config config_;
  std::vector<Descriptor> descriptors_;
  std::vector<Key> keys_;
  std::vector<Vec3d> positions_;
  std::vector<double> travelled_;
  std::unique_ptr<Index> index_;
};

}  // namespace fastlo::loop
