// SPDX-License-Identifier: MIT
#pragma once
/// fastlo::Slam<Point, Map, Kernel, Descriptor>: the odometry plus loop closure.
///
/// Per odometry keyframe (FrameResult::keyframe): the keyframe's deskewed points (sensor frame)
/// are stored, a place descriptor goes into a LoopDetector, and a pose-graph node joins the
/// previous one by an odometry edge whose information comes from per-metre sigmas (the raw ICP
/// Hessian is orders of magnitude over-confident; docs/loop_closure.md#integration). Candidates
/// are verified by point-to-plane ICP of the query keyframe against a temporary SurfelMap of the
/// candidate and its +-N neighbouring keyframes, in the candidate's sensor frame, seeded by the
/// descriptor's yaw with zero translation (never by the drifted odometry). A verified loop is a
/// robust edge; the graph is optimised at once, in the calling thread (deterministic), and:
///  - every keyframe gets its correction C_k = T_graph_k T_odom_k^-1, and every frame's pose is
///    C_(its latest keyframe) T_odom (optimized_trajectory());
///  - the odometry keeps running in its own (drifted) world frame W_odom, related to the
///    corrected world by W = C_last: reported poses are W T_odom. Its local map is rebuilt in
///    W_odom from the corrected keyframes near the current position, W^-1 T_graph_k p, so that
///    revisited places (now aligned) and recent ones agree, and the odometry's pose, velocity and
///    keyframe bookkeeping stay valid without any change to Odometry's state.
/// Everything runs synchronously in process(): same input, same output.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/loop/loop_detector.hpp>
#include <fastlo/loop/pose_graph.hpp>
#include <fastlo/loop/scan_context.hpp>
#include <fastlo/loop/types.hpp>
#include <fastlo/odometry/odometry.hpp>
#include <fastlo/preprocess/voxel_downsample.hpp>
#include <fastlo/registration/point_to_plane.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace fastlo {

namespace detail {
/// The verifier's map: planar surfels only, each answering only near its own cell. Its
/// acceptance test (inlier ratio, RMS) is a hypothesis test calibrated on such matches; weak
/// planes (vegetation, rough ground) match about anything and let false loops through
/// (measured on the simulated loop drive: 18 loops accepted, 60-80 m apart, with weak planes
/// on), and so do the neighbours' planes that points in non-planar cells reach with
/// nonplanar_weight (at weight 1: 17 loops, two of them 60-65 m apart, on test_slam_loop's
/// drive). For the same reason its planes are the fuller ones of the odometry's former
/// planarity test, (l1 - l0) / l2 >= 0.25: the strips that pass the odometry's 0.1 (kerbs, ledges,
/// a rail's beam) let a false loop 64 m away through on that drive.
inline correspondence::SurfelMapConfig loop_map_defaults() {
  correspondence::SurfelMapConfig c;
  c.weak_weight = 0.0;
  c.nonplanar_weight = 0.0;
  c.min_planarity = 0.25;
  return c;
}
/// ICP settings for loop verification: a wider first gate and more iterations than the
/// odometry's, because the seed (descriptor yaw, zero translation) is up to ~1 m and a few
/// degrees off, while the odometry's prediction is centimetres off.
inline RegistrationConfig loop_registration_defaults() {
  RegistrationConfig c;
  c.max_iterations = 30;
  c.max_correspondence_distance = 1.0;
  c.min_correspondence_distance = 0.1;
  return c;
}
/// The coarse stage: a wide gate against a coarse map, for the basin.
inline RegistrationConfig loop_coarse_registration_defaults() {
  RegistrationConfig c;
  c.max_iterations = 30;
  c.max_correspondence_distance = 3.0;
  c.min_correspondence_distance = 0.3;
  c.translation_tolerance = 1e-3;
  c.rotation_tolerance = 1e-3;
  return c;
}
}  // namespace detail

/// How a loop candidate is verified (docs/loop_closure.md#integration, "What the verifier
/// should accept").
struct LoopVerificationConfig {
  /// The local target map: the candidate keyframe and this many keyframes on each side.
  int neighbor_keyframes = 5;
  /// The query keyframe's points are downsampled to this voxel (m) before ICP.
  double source_voxel_size = 1.0;
  RegistrationConfig registration = detail::loop_registration_defaults();
  /// The temporary target map (a SurfelMap in the candidate's sensor frame).
  correspondence::SurfelMapConfig map = detail::loop_map_defaults();
  /// Coarse-to-fine: first an ICP against a SurfelMap of this voxel size (m; 0 = no coarse
  /// stage) with coarse_registration's wide gate. The seed has zero translation while the true
  /// revisit offset is up to a keyframe spacing or a lane away; along a street the fine map's
  /// 1.5 m cells alone let ICP stop near the seed, metres off, with a small RMS.
  double coarse_voxel_size = 1.0;
  RegistrationConfig coarse_registration = detail::loop_coarse_registration_defaults();
  /// Acceptance: ICP converged, inlier ratio, RMS point-to-plane residual of the inliers (m),
  /// a plausible revisit offset (m), and no jump of more than max_rotation_from_seed_deg away
  /// from the descriptor's yaw (ICP fell into another basin).
  double min_inlier_ratio = 0.5;
  double max_rms = 0.10;
  double max_translation = 10.0;
  double max_rotation_from_seed_deg = 20.0;
  /// A registration with an unconstrained direction (corridor, open field) kept the seed along
  /// it, which is not a measurement: reject it.
  bool reject_degenerate = true;
  /// Information of an accepted loop edge: information_from_sigmas(sigma_t, sigma_r).
  double sigma_translation = 0.05;
  double sigma_rotation_deg = 0.3;
};

/// Slam's configuration (namespace scope so that `= {}` works as a default argument).
template <class Map = correspondence::SurfelMap, class Descriptor = loop::ScanContext>
struct SlamConfig {
  OdometryConfig<Map> odometry{};
  typename loop::LoopDetector<Descriptor>::Config detector{};
  typename Descriptor::Config descriptor{};
  LoopVerificationConfig verification{};
  loop::PoseGraph::Options graph{};
  /// Odometry-edge standard deviations per sqrt(metre) of keyframe spacing (variance grows
  /// linearly with distance; steps shorter than 0.1 m count as 0.1 m).
  double odometry_sigma_translation = 0.03;
  double odometry_sigma_rotation_deg = 0.2;
  /// Stored keyframe points are downsampled to this voxel (m) when it exceeds the odometry's
  /// frame voxel: memory (~12 bytes a point a keyframe) against the quality of the verification
  /// and rebuilt maps.
  double keyframe_voxel_size = 0.5;
  /// After an accepted loop, this many keyframes are not searched (a revisit matches every
  /// keyframe along it; one loop per stretch keeps the optimisations and map rebuilds rare).
  int min_keyframes_between_loops = 10;
  /// At most this many candidates (best descriptor distance first) are verified per keyframe;
  /// each costs a local-map build and an ICP.
  int max_verifications = 3;
  /// The odometry's map is rebuilt from corrected keyframes within this radius (m) of the
  /// current position when the correction moved any of them by more than these amounts
  /// relative to the current keyframe.
  double map_rebuild_radius = 80.0;
  double map_rebuild_translation = 0.05;
  double map_rebuild_rotation_deg = 0.2;
  /// false: a plain odometry (no descriptors, no keyframe storage, no graph).
  bool enabled = true;
};

/// Time spent on one keyframe's loop-closure work (milliseconds).
struct SlamKeyframeTiming {
  double descriptor_ms = 0.0;    ///< descriptor computation and insertion
  double retrieval_ms = 0.0;     ///< KD-tree search and descriptor comparisons
  double verification_ms = 0.0;  ///< local-map builds and ICP of the candidates tried
  double optimization_ms = 0.0;  ///< pose graph (accepted loops only)
  double map_rebuild_ms = 0.0;   ///< odometry map rebuild (accepted loops only)
  int candidates_verified = 0;
};

/// A stored keyframe.
struct SlamKeyframe {
  std::size_t frame = 0;                  ///< frame index (Odometry's FrameResult::index)
  SE3d odometry_pose = SE3d::Identity();  ///< T_world_sensor in the odometry's world frame
  SE3d pose = SE3d::Identity();           ///< corrected T_world_sensor (pose-graph node)
  Cloud points;                           ///< deskewed points, sensor frame
  SlamKeyframeTiming timing;
};

/// An accepted loop closure.
struct SlamLoop {
  loop::LoopEdge edge;  ///< keyframe indices and T_match_query
  std::size_t query_frame = 0, match_frame = 0;
  double descriptor_distance = 1.0;
  double inlier_ratio = 0.0;
  double rms = 0.0;
  /// This edge's IRLS weight after the optimisation it triggered (< 0.1: rejected by the graph).
  double graph_weight = 1.0;
  loop::PoseGraph::Status graph_status = loop::PoseGraph::Status::kNothingToDo;
};

template <class Point, class Map = correspondence::SurfelMap, class Kernel = kernel::Huber,
          class Descriptor = loop::ScanContext>
class Slam {
 public:
  using Config = SlamConfig<Map, Descriptor>;
  using OdometryType = Odometry<Point, Map, Kernel>;
  using Detector = loop::LoopDetector<Descriptor>;
  static constexpr std::size_t kNoKeyframe = std::numeric_limits<std::size_t>::max();

  explicit Slam(const Config& cfg = Config(), Kernel kernel = Kernel())
      : cfg_(cfg),
        odo_(cfg.odometry, std::move(kernel)),
        detector_(Descriptor(cfg.descriptor), cfg.detector),
        icp_(cfg.verification.registration),
        local_map_(cfg.verification.map) {
    const LoopVerificationConfig& v = cfg_.verification;
    if (v.coarse_voxel_size > 0.0) {
      correspondence::SurfelMapConfig cc = v.map;
      cc.voxel_size = v.coarse_voxel_size;
      cc.max_thickness = std::max(cc.max_thickness, 0.1 * v.coarse_voxel_size);
      coarse_map_.emplace(cc);
    }
    auto positive = [](double x) { return std::isfinite(x) && x > 0.0; };
    if (!(positive(cfg_.odometry_sigma_translation) && positive(cfg_.odometry_sigma_rotation_deg) &&
          positive(v.sigma_translation) && positive(v.sigma_rotation_deg) &&
          positive(v.source_voxel_size) && positive(cfg_.keyframe_voxel_size) &&
          v.neighbor_keyframes >= 0 && cfg_.min_keyframes_between_loops >= 0 &&
          cfg_.max_verifications >= 1 &&
          cfg_.map_rebuild_radius >= 0.0))
      throw std::invalid_argument(
          "fastlo::Slam (loop/slam.hpp): invalid SlamConfig: sigmas and voxel sizes must be "
          "positive, neighbor_keyframes, min_keyframes_between_loops and map_rebuild_radius "
          "non-negative, max_verifications >= 1");
  }

  /// Process one sweep; the result is the odometry's, with its pose in the corrected world.
  FrameResult process(const std::vector<Point>& scan,
                      double stamp = std::numeric_limits<double>::quiet_NaN()) {
    FrameResult r = odo_.process(scan, stamp);
    if (cfg_.enabled && r.keyframe) on_keyframe(r);
    frame_keyframe_.push_back(keyframes_.empty() ? kNoKeyframe : keyframes_.size() - 1);
    r.pose = world_correction_ * r.pose;
    return r;
  }

  /// Every frame's pose in the corrected world: C_k T_odom with k the frame's latest keyframe.
  std::vector<SE3d> optimized_trajectory() const {
    const std::vector<SE3d>& odo = odo_.poses();
    std::vector<SE3d> out;
    out.reserve(odo.size());
    for (std::size_t i = 0; i < odo.size(); ++i) {
      const std::size_t k = frame_keyframe_[i];
      out.push_back(k == kNoKeyframe ? odo[i] : correction(k) * odo[i]);
    }
    return out;
  }

  /// The odometry's own poses (its world frame). Before the first loop they are the plain
  /// odometry; after one, the odometry tracks against the rebuilt map, so run with
  /// enabled = false for an odometry-only baseline.
  const std::vector<SE3d>& odometry_trajectory() const { return odo_.poses(); }

  /// Accepted loop closures, in the order found.
  std::size_t loops() const { return loops_.size(); }
  const std::vector<SlamLoop>& loop_edges() const { return loops_; }
  const std::vector<SlamKeyframe>& keyframes() const { return keyframes_; }
  /// T_corrected_world_odometry_world: reported pose = world_correction() * odometry pose.
  const SE3d& world_correction() const { return world_correction_; }
  const loop::PoseGraph& graph() const { return graph_; }
  const Detector& detector() const { return detector_; }
  const OdometryType& odometry() const { return odo_; }
  const Config& config() const { return cfg_; }

 private:
  SE3d correction(std::size_t k) const {
    return keyframes_[k].pose * se3::inverse(keyframes_[k].odometry_pose);
  }

  static double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
        .count();
  }

  void on_keyframe(const FrameResult& r) {
    using clock = std::chrono::steady_clock;
    const Cloud& frame = odo_.frame_points();
    SlamKeyframe kf;
    kf.frame = r.index;
    kf.odometry_pose = r.pose;
    kf.pose = world_correction_ * r.pose;
    if (cfg_.keyframe_voxel_size > cfg_.odometry.pipeline.voxel_size) {
      downsampler_.apply(frame, cfg_.keyframe_voxel_size, kf.points);
    } else {
      kf.points = frame;
    }
    const std::size_t k = graph_.add_node(kf.pose);
    if (k > 0) {
      const SlamKeyframe& prev = keyframes_.back();
      const SE3d Z = se3::inverse(prev.odometry_pose) * kf.odometry_pose;
      const double step = std::sqrt(std::max(0.1, Z.translation().norm()));
      graph_.add_edge(k - 1, k, Z,
                      loop::information_from_sigmas(
                          cfg_.odometry_sigma_translation * step,
                          cfg_.odometry_sigma_rotation_deg * M_PI / 180.0 * step));
    }
    keyframes_.push_back(std::move(kf));

    auto t0 = clock::now();
    detector_.add(frame, keyframes_.back().pose);
    SlamKeyframeTiming& timing = keyframes_.back().timing;
    timing.descriptor_ms = ms_since(t0);

    if (last_loop_keyframe_ != kNoKeyframe &&
        k < last_loop_keyframe_ + static_cast<std::size_t>(cfg_.min_keyframes_between_loops))
      return;
    t0 = clock::now();
    double verify_ms = 0.0;
    double best_distance = 1.0;
    RegistrationResult accepted;
    const std::optional<loop::LoopEdge> edge =
        detector_.close_last([&](const loop::LoopCandidate& c, const SE3d& guess) {
          if (timing.candidates_verified >= cfg_.max_verifications)
            return std::optional<loop::LoopEdge>();
          const auto tv = clock::now();
          ++timing.candidates_verified;
          RegistrationResult reg;
          std::optional<loop::LoopEdge> e = verify(c, guess, reg);
          if (e) {
            best_distance = c.distance;
            accepted = reg;
          }
          verify_ms += ms_since(tv);
          return e;
        });
    timing.verification_ms = verify_ms;
    timing.retrieval_ms = std::max(0.0, ms_since(t0) - verify_ms);
    if (!edge) return;

    SlamLoop lp;
    lp.edge = *edge;
    lp.query_frame = keyframes_[edge->query].frame;
    lp.match_frame = keyframes_[edge->match].frame;
    lp.descriptor_distance = best_distance;
    lp.inlier_ratio = accepted.inlier_ratio();
    lp.rms = accepted.rms;
    const std::size_t edge_index = graph_.num_edges();
    graph_.add_edge(edge->match, edge->query, edge->T_match_query, edge->information, true);
    last_loop_keyframe_ = k;

    // Keyframe poses as the odometry's map holds them, before the correction.
    const std::vector<SE3d> before = map_frame_poses();
    t0 = clock::now();
    const loop::PoseGraph::Result res = graph_.optimize(cfg_.graph);
    timing.optimization_ms = ms_since(t0);
    lp.graph_status = res.status;
    lp.graph_weight = edge_index < res.edge_weights.size() ? res.edge_weights[edge_index] : 1.0;
    loops_.push_back(lp);
    if (res.status == loop::PoseGraph::Status::kFailed) {
      // Keep the previous estimate: restore the nodes the failed solve may have moved.
      for (std::size_t i = 0; i < keyframes_.size(); ++i) graph_.set_pose(i, keyframes_[i].pose);
      return;
    }
    for (std::size_t i = 0; i < keyframes_.size(); ++i) keyframes_[i].pose = graph_.pose(i);
    world_correction_ = correction(keyframes_.size() - 1);
    detector_.update_poses(graph_.poses());

    t0 = clock::now();
    maybe_rebuild_map(before);
    timing.map_rebuild_ms = ms_since(t0);
  }

  /// Every keyframe's pose in the odometry's world frame under the current correction.
  std::vector<SE3d> map_frame_poses() const {
    const SE3d Winv = se3::inverse(world_correction_);
    std::vector<SE3d> out;
    out.reserve(keyframes_.size());
    for (const SlamKeyframe& kf : keyframes_) out.push_back(Winv * kf.pose);
    return out;
  }

  /// Rebuild the odometry's map from the corrected keyframes near the current one when the
  /// correction moved any of them (relative to the current keyframe, i.e. in the odometry's
  /// frame) by more than the thresholds.
  void maybe_rebuild_map(const std::vector<SE3d>& before) {
    const std::vector<SE3d> after = map_frame_poses();
    const Vec3d here = after.back().translation();
    const double r2 = cfg_.map_rebuild_radius * cfg_.map_rebuild_radius;
    bool stale = false;
    for (std::size_t i = 0; i < after.size() && !stale; ++i) {
      if ((after[i].translation() - here).squaredNorm() > r2) continue;
      const SE3d d = after[i] * se3::inverse(before[i]);
      stale = d.translation().norm() > cfg_.map_rebuild_translation ||
              se3::angle(d) > cfg_.map_rebuild_rotation_deg * M_PI / 180.0;
    }
    if (!stale) return;
    Map& map = odo_.map();
    map.clear();
    Cloud world;
    for (std::size_t i = 0; i < after.size(); ++i) {
      if ((after[i].translation() - here).squaredNorm() > r2) continue;
      transform(keyframes_[i].points, after[i], world);
      map.insert(world, here);
    }
  }

  static void transform(const Cloud& in, const SE3d& T, Cloud& out) {
    out.clear();
    append_transformed(in, T, out);
  }
  static void append_transformed(const Cloud& in, const SE3d& T, Cloud& out) {
    const Eigen::Matrix3f R = T.linear().cast<float>();
    const Eigen::Vector3f t = T.translation().cast<float>();
    const std::size_t base = out.size();
    out.resize(base + in.size());
    for (std::size_t i = 0; i < in.size(); ++i) out[base + i] = R * in[i] + t;
  }

  /// ICP of keyframe c.query against the candidate's neighbourhood (candidate sensor frame).
  std::optional<loop::LoopEdge> verify(const loop::LoopCandidate& c, const SE3d& guess,
                                       RegistrationResult& reg) {
    const LoopVerificationConfig& v = cfg_.verification;
    const std::size_t n = static_cast<std::size_t>(v.neighbor_keyframes);
    const std::size_t lo = c.match >= n ? c.match - n : 0;
    const std::size_t hi = std::min(c.match + n, c.query > 0 ? c.query - 1 : 0);
    const SE3d inv_match = se3::inverse(keyframes_[c.match].pose);
    // All the neighbour keyframes go in with one insert, so each surfel is fitted once instead of
    // once per keyframe that touched it, into maps kept between verifications: clear() keeps
    // their tables' capacity, so a verification does not grow and rehash fresh tables either.
    // (Simulated loop drive of test_slam_loop: 15.5 -> 4.5 ms of verification per keyframe.)
    // Pruning is about the candidate's own sensor origin (the maps' frame).
    target_.clear();
    for (std::size_t i = lo; i <= hi; ++i)
      append_transformed(keyframes_[i].points, inv_match * keyframes_[i].pose, target_);
    local_map_.clear();
    local_map_.insert(target_, Vec3d::Zero());
    downsampler_.apply(keyframes_[c.query].points, v.source_voxel_size, source_);
    SE3d seed = guess;
    if (coarse_map_) {
      coarse_map_->clear();
      coarse_map_->insert(target_, Vec3d::Zero());
      Kernel kernel{};
      coarse_icp_.config() = v.coarse_registration;
      const RegistrationResult rc = coarse_icp_.align(source_, *coarse_map_, kernel, guess);
      if (!rc.ok()) return std::nullopt;
      seed = rc.pose;
    }
    Kernel kernel{};
    reg = icp_.align(source_, local_map_, kernel, seed);
    if (reg.status != RegistrationStatus::kConverged) return std::nullopt;
    if (v.reject_degenerate && reg.degenerate) return std::nullopt;
    if (reg.inlier_ratio() < v.min_inlier_ratio || reg.rms > v.max_rms) return std::nullopt;
    if (reg.pose.translation().norm() > v.max_translation) return std::nullopt;
    if (se3::angle(se3::inverse(guess) * reg.pose) > v.max_rotation_from_seed_deg * M_PI / 180.0)
      return std::nullopt;
    loop::LoopEdge e;
    e.query = c.query;
    e.match = c.match;
    e.T_match_query = reg.pose;
    e.information =
        loop::information_from_sigmas(v.sigma_translation, v.sigma_rotation_deg * M_PI / 180.0);
    return e;
  }

  Config cfg_;
  OdometryType odo_;
  Detector detector_;
  loop::PoseGraph graph_;
  PointToPlaneIcp<> icp_, coarse_icp_;
  preprocess::VoxelDownsampler downsampler_;
  std::vector<SlamKeyframe> keyframes_;
  std::vector<std::size_t> frame_keyframe_;
  std::vector<SlamLoop> loops_;
  SE3d world_correction_ = SE3d::Identity();
  std::size_t last_loop_keyframe_ = kNoKeyframe;
  Cloud source_, target_;
  // The verifier's target maps (fine, and coarse when coarse_voxel_size > 0), reused.
  correspondence::SurfelMap local_map_;
  std::optional<correspondence::SurfelMap> coarse_map_;
};

}  // namespace fastlo
