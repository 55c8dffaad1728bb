// SPDX-License-Identifier: MIT
#pragma once
/// fastlo::Odometry<Point, Map, Kernel>: scans in, poses out.
///
/// Per frame: (1) one pass over every raw point: finite check, range crop, voxel hash at
/// `voxel_size` keeping the first point per voxel with its time; (2) deskew of those points with
/// the constant-velocity motion; (3) a second, coarser voxel pass (`source_voxel_size`) gives the
/// points to register (with spread sources, PipelineConfig::spread_sources, a planar source
/// voxel is its points' mean with their spread); (4) constant-velocity prediction; (5) point-to-plane ICP against the map
/// (Map policy) with IRLS weights (Kernel policy); (6) on keyframes, the deskewed frame points go
/// into the map in the world frame, and the map prunes what is out of range. With deskew on,
/// (5) is followed by the deskew refinement (PipelineConfig::deskew_iterations): the sweep is
/// deskewed again, halfway towards its own registered motion, and registered again, while that
/// still moves its points by more than a tolerance.
///
/// Poses are T_world_sensor in double, world = the first scan's sensor frame. When registration
/// fails the pose falls back to the prediction and the result says so; a pose is never NaN.
/// Only this front end is templated on the point type: everything after step (1) works on
/// fastlo::Cloud.
#include <fastlo/core/lie.hpp>
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/core/voxel_key.hpp>
#include <fastlo/correspondence/concept.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/detail/moment_sum.hpp>
#include <fastlo/detail/prefetch.hpp>
#include <fastlo/detail/reserve.hpp>
#include <fastlo/detail/voxel_index_table.hpp>
#include <fastlo/detail/voxel_keys.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/odometry/config.hpp>
#include <fastlo/odometry/free_space.hpp>
#include <fastlo/point/traits.hpp>
#include <fastlo/preprocess/deskew.hpp>
#include <fastlo/preprocess/voxel_downsample.hpp>
#include <fastlo/registration/point_to_plane.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace fastlo {

enum class FrameStatus {
  kFirstFrame,      ///< the first frame: pose is identity, the map starts here
  kTracked,         ///< registered to the map
  kDegenerate,      ///< registered, but some direction was unconstrained and kept at prediction
  kPredictionOnly,  ///< registration failed or was rejected; pose = constant-velocity prediction
  kTooFewPoints,    ///< too few valid points to register; pose = prediction, map untouched
  /// Registered, but not where the prediction said: a retry or bootstrap guess won (the
  /// prediction was further off than the correspondences reach), or the registration lies
  /// more than PipelineConfig::surprise_distance / surprise_angle_deg from the prediction.
  kRecovered,
  /// Registered, but the result fails the plausibility checks even after the retries (its
  /// inlier share collapsed, or its residuals jumped, against the recent frames') and lies
  /// away from the prediction: the pose is the registration's, not trusted. The frame does not
  /// update the map; the next frame is scouted as a start is, and also from where the motion
  /// model alone would have put it (docs/robustness.md, "Plausibility").
  kUnreliable
};

/// Number of FrameStatus values (for tables of counts).
inline constexpr int kFrameStatusCount = 7;

/// Whether a frame's pose is a registration the odometry trusts: tracked, recovered or
/// degenerate (its constrained directions are).
inline bool trusted(FrameStatus s) {
  return s == FrameStatus::kTracked || s == FrameStatus::kRecovered ||
         s == FrameStatus::kDegenerate;
}

inline const char* to_string(FrameStatus s) {
  switch (s) {
    case FrameStatus::kFirstFrame: return "first_frame";
    case FrameStatus::kTracked: return "tracked";
    case FrameStatus::kDegenerate: return "degenerate";
    case FrameStatus::kPredictionOnly: return "prediction_only";
    case FrameStatus::kTooFewPoints: return "too_few_points";
    case FrameStatus::kRecovered: return "recovered";
    case FrameStatus::kUnreliable: return "unreliable";
  }
  return "unknown";
}

struct FrameTiming {
  double preprocess_ms = 0.0;  ///< crop, voxel passes, deskew
  double register_ms = 0.0;    ///< prediction + ICP
  double map_ms = 0.0;         ///< keyframe insertion and pruning
  double total_ms = 0.0;
};

struct FrameResult {
  std::size_t index = 0;
  /// T_world_sensor at the sweep's reference time: the middle of its time span.
  SE3d pose = SE3d::Identity();
  /// Body-frame velocity (rho, phi) per second, from the last two poses.
  Vec6d velocity = Vec6d::Zero();
  FrameStatus status = FrameStatus::kFirstFrame;
  RegistrationResult registration;
  bool keyframe = false;
  bool degenerate = false;
  /// True when the registered pose was rejected (too far from the prediction).
  bool rejected = false;
  /// True when retry (or bootstrap) guesses were scouted; `recovered` when one of them won or
  /// the pose is far from the prediction (FrameStatus::kRecovered).
  bool retried = false;
  bool recovered = false;
  /// True when the map was dropped and started again from this frame (at its predicted pose):
  /// it had answered none of the last PipelineConfig::restart_after frames.
  bool map_restarted = false;
  /// What the plausibility checks compared this frame's registration with: the recent frames'
  /// inlier share and RMS residual (metres; 0 before the first accepted registration).
  double recent_inlier_ratio = 0.0;
  double recent_rms = 0.0;
  /// Times the sweep was deskewed again towards its own registered motion and re-registered,
  /// an undone attempt included (PipelineConfig::deskew_iterations).
  int deskew_refinements = 0;
  std::size_t raw_points = 0;     ///< points handed in
  std::size_t invalid_points = 0; ///< non-finite or outside the range crop
  std::size_t frame_points = 0;   ///< after the frame voxel pass
  std::size_t source_points = 0;  ///< registered points
  FrameTiming timing;
};

/// Why a frame's pose is not a trusted registration, in one sentence for a log line; empty
/// for the first frame and for trusted frames (fastlo::trusted). pc is the configuration the
/// frame was processed with (the limits the sentence names).
inline std::string explain(const FrameResult& r, const PipelineConfig& pc) {
  char buf[256];
  const RegistrationResult& g = r.registration;
  std::string why;
  switch (r.status) {
    case FrameStatus::kFirstFrame:
    case FrameStatus::kTracked:
    case FrameStatus::kDegenerate:
    case FrameStatus::kRecovered:
      return {};
    case FrameStatus::kTooFewPoints:
      std::snprintf(buf, sizeof buf,
                    "%zu points to register (%zu of %zu valid), fewer than pipeline.min_points "
                    "= %zu; pose = prediction",
                    r.source_points, r.raw_points - r.invalid_points, r.raw_points, pc.min_points);
      return buf;
    case FrameStatus::kUnreliable:
      std::snprintf(buf, sizeof buf,
                    "the registration fails the plausibility checks (inlier share %.2f against "
                    "%.2f recently, RMS %.3f m against %.3f m); pose not trusted, map not updated",
                    g.inlier_ratio(), r.recent_inlier_ratio, g.rms, r.recent_rms);
      return buf;
    case FrameStatus::kPredictionOnly:
      if (r.rejected) {
        const SE3d dev = se3::inverse(r.pose) * g.pose;
        std::snprintf(buf, sizeof buf,
                      "the registration lies %.2f m / %.1f deg from the prediction, beyond "
                      "pipeline.max_prediction_deviation (%.2f m / %.1f deg): rejected",
                      dev.translation().norm(), se3::angle(dev) * 180.0 / M_PI,
                      pc.max_prediction_deviation, pc.max_prediction_deviation_rot * 180.0 / M_PI);
      } else if (g.status == RegistrationStatus::kEmptyMap) {
        std::snprintf(buf, sizeof buf, "the map is empty (no earlier frame had points)");
      } else if (g.status == RegistrationStatus::kTooFewMatches) {
        std::snprintf(buf, sizeof buf,
                      "%zu of %zu registered points matched the map, fewer than "
                      "registration.min_matches = %zu",
                      g.inliers, g.source_points, pc.registration.min_matches);
      } else {
        std::snprintf(buf, sizeof buf, "registration failed (%s)", to_string(g.status));
      }
      why = buf;
      why += "; pose = prediction";
      if (r.map_restarted) {
        std::snprintf(buf, sizeof buf,
                      "; the map answered none of the last %d frames and starts again here",
                      pc.restart_after);
        why += buf;
      }
      return why;
  }
  return {};
}

/// Odometry configuration: the pipeline's and the map policy's.
template <class Map>
struct OdometryConfig {
  PipelineConfig pipeline{};
  typename Map::Config map{};
};

template <class Point, class Map = correspondence::SurfelMap, class Kernel = kernel::Huber>
class Odometry {
  static_assert(point::is_point_v<Point>,
                "fastlo::Odometry: Point is not a point type: specialise fastlo::PointTraits "
                "(see docs/customization.md#point-types)");
  static_assert(correspondence::is_map_v<Map>,
                "fastlo::Odometry: Map is not a correspondence policy: it needs Config, "
                "insert(const Cloud&, const Vec3d&) and bool match(const Vec3f&, PlaneMatch&) "
                "const (see docs/customization.md#correspondence-policies)");
  static_assert(kernel::is_kernel_v<Kernel>,
                "fastlo::Odometry: Kernel is not a robust kernel: it needs double "
                "weight(double) const (see docs/customization.md#robust-kernels)");

  template <class M, class = void>
  struct takes_moments : std::false_type {};
  template <class M>
  struct takes_moments<M, std::void_t<decltype(std::declval<M&>().insert_moments(
                              std::declval<const std::vector<VoxelMoments>&>(),
                              std::declval<const Vec3d&>()))>> : std::true_type {};
  static constexpr bool kMapTakesMoments = takes_moments<Map>::value;
  template <class M, class = void>
  struct has_reserve : std::false_type {};
  template <class M>
  struct has_reserve<M, std::void_t<decltype(std::declval<M&>().reserve(std::size_t{}))>>
      : std::true_type {};

 public:
  using Config = OdometryConfig<Map>;
  using PointType = Point;
  using MapType = Map;
  using KernelType = Kernel;

  explicit Odometry(const Config& cfg = Config(), Kernel kernel = Kernel())
      : cfg_(cfg), map_(cfg.map), kernel_(std::move(kernel)), icp_(cfg.pipeline.registration) {
    const PipelineConfig& p = cfg_.pipeline;
    if (!(p.voxel_size > 0.0) || !(p.source_voxel_size > 0.0) || !(p.max_range > p.min_range) ||
        !(p.frame_period > 0.0) || p.retry_iterations < 1 || p.scout_stride < 1 ||
        p.deskew_iterations < 0 || p.deskew_refine_iterations < 1 ||
        !(p.deskew_tolerance > 0.0) || !(p.bootstrap_reach >= 0.0) ||
        (p.bootstrap_reach > 0.0 && !(p.bootstrap_step > 0.0)) ||
        !(p.free_space_cell_deg >= 0.0 && p.free_space_cell_deg <= 10.0))
      throw std::invalid_argument(
          "fastlo::Odometry: invalid PipelineConfig (voxel sizes, frame_period and "
          "deskew_tolerance must be positive, max_range > min_range, retry_iterations >= 1, "
          "scout_stride >= 1, deskew_iterations >= 0, deskew_refine_iterations >= 1, "
          "bootstrap_reach >= 0 with bootstrap_step > 0, free_space_cell_deg in [0, 10])");
    if (p.time_source == TimeSource::kPoint && !point::has_time_v<Point>)
      throw std::invalid_argument(
          "fastlo::Odometry: time_source = point, but the point type has no time field");
    if constexpr (has_reserve<Map>::value) {
      if (p.reserve_map_voxels > 0) map_.reserve(p.reserve_map_voxels);
    }
    reserve_scan(p.reserve_scan_points);
  }

  /// Process one sweep. stamp (seconds) is optional: without it frames are frame_period apart.
  FrameResult process(const std::vector<Point>& scan,
                      double stamp = std::numeric_limits<double>::quiet_NaN()) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const PipelineConfig& pc = cfg_.pipeline;
    FrameResult out;
    out.index = poses_.size();
    out.raw_points = scan.size();

    // Frame period from stamps when they are sane, else the configured one.
    double dt = pc.frame_period;
    if (std::isfinite(stamp) && std::isfinite(last_stamp_) && stamp > last_stamp_)
      dt = stamp - last_stamp_;
    if (std::isfinite(stamp)) last_stamp_ = stamp;

    // Constant-velocity prediction, scaled to this frame's period.
    const SE3d motion =
        poses_.size() >= 2 ? scaled_motion(velocity_motion_, last_dt_, dt) : SE3d::Identity();
    const SE3d prediction = poses_.empty() ? SE3d::Identity() : poses_.back() * motion;

    preprocess(scan, motion, dt, out);
    const auto t1 = clock::now();

    SE3d pose = prediction;
    bool from_dead_reckoned = false;  // a kDeadReckoned retry won (velocity measured from it)
    if (poses_.size() >= 2) start_.clear();  // the start it was kept for is decided
    if (poses_.empty()) {
      out.status = FrameStatus::kFirstFrame;
      if (pc.free_space_cell_deg > 0.0 && pc.bootstrap_reach > 0.0) {
        see_free_space(scan, start_.first);
        start_.first_points = source_;
        start_.first_pose = prediction;
      }
    } else if (source_.size() < pc.min_points) {
      out.status = FrameStatus::kTooFewPoints;
    } else {
      // Until a registration has been accepted there is no velocity: the prediction is the
      // last pose, however fast the sensor already moves. An adaptive kernel (one with an
      // update hook: PKO) sizes itself on the residuals of that guess, and half a metre off,
      // their mixture is bimodal (ground and side walls near 0, facades near the offset): it
      // picks the tight mode and stays near the guess, reporting a tiny RMS (docs/kernels.md,
      // "A narrow basin"). So that registration starts from where a fixed Huber kernel
      // converges (inlier_ratio_ is 0 until the first accepted registration).
      SE3d start = prediction;
      if constexpr (kernel::has_update_v<Kernel>) {
        if (!(inlier_ratio_ > 0.0)) {
          const kernel::Huber fixed;
          const RegistrationResult first =
              icp_.align(source_, map_, fixed, prediction, kFresh, spread());
          if (first.ok() && first.pose.matrix().allFinite()) start = first.pose;
        }
      }
      out.registration = icp_.align(source_, map_, kernel_, start, kFresh, spread());
      // The prediction can miss a sudden turn or jump by more than the correspondences' reach.
      // When the inlier ratio collapses against the last frames' (or the RMS residual jumps: a
      // turn that ends abruptly leaves ICP in a wrong basin with most points still matched),
      // retry from yaw-perturbed
      // guesses; when it collapses or the result turns degenerate where the last frame was not
      // (the surfaces that would fix a jump lie out of reach), retry with a wide first gate and
      // from shifted guesses. The registration that explains the most points wins; a shifted or
      // wide retry only when it is not degenerate itself (in a corridor every shift along the
      // free axis explains the same points, and none of them is a measurement).
      const bool inliers_dropped = inliers_collapsed(out.registration);
      const bool collapsed = inliers_dropped || residuals_jumped(out.registration);
      const bool newly_degenerate = out.registration.degenerate && !last_degenerate_;
      // Candidates are scored cheaply: each runs at most retry_iterations Gauss-Newton
      // iterations, and only the one that explains the most points then runs to convergence
      // (from where it got to) and competes with the first registration. Run each to
      // convergence and a candidate in a wrong basin runs to the iteration cap: nine of them
      // made a retried frame cost 14-22 ms, the whole p99 of the simulated drive.
      retry_.clear();
      from_dead_reckoned = false;
      if (pc.retry_yaw_deg > 0.0 && collapsed) {
        for (int sgn : {1, -1, 2, -2, 4, -4}) {
          SE3d guess = prediction;
          guess.linear() = prediction.linear() *
                           Eigen::AngleAxisd(sgn * pc.retry_yaw_deg * M_PI / 180.0, Vec3d::UnitZ())
                               .toRotationMatrix();
          retry_.push_back({guess, RetryKind::kYaw});
        }
      }
      if (pc.retry_gate > pc.registration.max_correspondence_distance &&
          (collapsed || newly_degenerate))
        retry_.push_back({prediction, RetryKind::kWideGate});
      // A map whose lookup reaches only the neighbouring cells (SurfelMap) cannot see a surface
      // farther off than a cell, whatever the gate: also start from guesses shifted sideways
      // and along the heading.
      if (pc.retry_offset > 0.0 && (collapsed || newly_degenerate)) {
        const double d = pc.retry_offset;
        for (const Vec3d& off : {Vec3d(d, 0, 0), Vec3d(-d, 0, 0), Vec3d(0, d, 0), Vec3d(0, -d, 0)})
          retry_.push_back({prediction * Eigen::Translation3d(off), RetryKind::kOffset});
      }
      // The second frame has no velocity (nor has the one after an untrusted frame a velocity
      // to trust): a sensor already moving when the odometry starts has travelled farther than
      // the correspondences reach, so it is also registered from guesses along its x axis
      // (docs/robustness.md, "A moving start").
      const bool uncertain = last_status_ == FrameStatus::kUnreliable ||
                             last_status_ == FrameStatus::kPredictionOnly;
      const bool starting = (poses_.size() == 1 || uncertain) && pc.bootstrap_reach > 0.0;
      if (starting) {
        const double step = pc.bootstrap_step;
        for (double d = step; d <= pc.bootstrap_reach + 1e-9; d += step)
          for (const double sgn : {1.0, -1.0})
            retry_.push_back(
                {prediction * Eigen::Translation3d(sgn * d, 0.0, 0.0), RetryKind::kOffset});
      }
      // After an unreliable frame, also from where the motion model alone would be: the
      // unreliable pose may be the wrong one (a scan of another place), or the right one (a
      // hard turn); the frame's scouts decide.
      if (last_status_ == FrameStatus::kUnreliable)
        retry_.push_back(
            {dead_reckoned_ * scaled_motion(dead_reckoned_motion_, dead_reckoned_dt_, dt),
             RetryKind::kDeadReckoned});
      if (!retry_.empty()) {
        out.retried = true;
        RegistrationConfig quick = pc.registration;
        quick.max_iterations = std::min(quick.max_iterations, pc.retry_iterations);
        RegistrationConfig quick_wide = quick;
        quick_wide.max_correspondence_distance = pc.retry_gate;
        std::size_t best = retry_.size();
        RegistrationResult scout;
        // The second frame's guesses are ranked first by how many of their points lie in the
        // first scan's free space (FreeSpace): along a road lined by rails every registration
        // matches as many points, and the one at zero motion matches the first scan's own
        // sampling pattern best.
        const bool by_free_space = starting && poses_.size() == 1 && !start_.first.empty();
        if (by_free_space) see_free_space(scan, start_.second);
        std::size_t best_violations = 0;
        // A start is scouted on every point: there the few surfaces across the heading (a
        // gantry over a highway) decide which guess is constrained, and a subsample loses them.
        const Cloud& scouted =
            pc.scout_stride > 1 && !starting ? scout_points(pc.scout_stride) : source_;
        for (std::size_t i = 0; i < retry_.size(); ++i) {
          const Retry& c = retry_[i];
          // The yaw guesses come first. When the inlier ratio had dropped and the best of them
          // explains points at the last frames' rate again (the prediction missed a turn: every
          // retry of the simulated drive), the shifted and wide guesses are not scouted: three
          // iterations each, ~3 ms of such a frame.
          if (inliers_dropped && c.kind != RetryKind::kYaw && best < retry_.size() &&
              retry_[best].kind == RetryKind::kYaw &&
              scout.inlier_ratio() >= pc.retry_inlier_drop * inlier_ratio_)
            break;
          // Scouted by the frame's own solver, with the scouting configuration: every
          // registration of a frame shares its map and points, so each starts from the match
          // caches the last one left (the same answers, found sooner).
          icp_.config() = c.kind == RetryKind::kWideGate ? quick_wide : quick;
          RegistrationResult r = icp_.align(scouted, map_, kernel_, c.guess, kKeepCaches);
          if (!r.ok()) continue;
          const std::size_t v = by_free_space ? free_space_violations(r.pose) : 0;
          const bool better = by_free_space && v != best_violations ? v < best_violations
                                                                     : better_scout(r, scout);
          if (best == retry_.size() || better) {
            best = i;
            scout = r;
            best_violations = v;
          }
        }
        icp_.config() = pc.registration;
        if (best < retry_.size()) {
          RegistrationResult alt =
              icp_.align(source_, map_, kernel_, scout.pose, kKeepCaches, spread());
          // A yaw retry wins by explaining more points; a shifted or wide one only when it is
          // not degenerate itself. At the start the first scan's free space decides first.
          std::optional<bool> clear;
          if (by_free_space && alt.ok() && out.registration.ok())
            clear = better_start(free_space_violations(alt.pose),
                                 free_space_violations(out.registration.pose));
          const bool take = clear.value_or(
              retry_[best].kind == RetryKind::kYaw
                  ? alt.ok() && alt.inliers > out.registration.inliers
                  : better_constrained(alt, out.registration));
          if (take) {
            out.registration = alt;
            out.recovered = true;
            from_dead_reckoned = retry_[best].kind == RetryKind::kDeadReckoned;
          }
        }
      }
      refine_deskew(dt, out);
      out.recent_inlier_ratio = inlier_ratio_;
      out.recent_rms = rms_;
      const RegistrationResult& r = out.registration;
      const SE3d dev = se3::inverse(prediction) * r.pose;
      const bool finite = r.pose.matrix().allFinite();
      out.rejected = r.ok() && (!finite || dev.translation().norm() > pc.max_prediction_deviation ||
                                se3::angle(dev) > pc.max_prediction_deviation_rot);
      if (r.ok() && finite && !out.rejected) {
        // A collapse that agrees with the motion model is a change of scene (or of sensor),
        // not a failure.
        const bool agrees = dev.translation().norm() <= pc.agree_distance &&
                            se3::angle(dev) <= pc.agree_angle_deg * M_PI / 180.0;
        const bool implausible = (inliers_collapsed(r) || residuals_jumped(r)) && !agrees;
        pose = r.pose;
        if (implausible) {
          dead_reckoned_ = prediction;
          dead_reckoned_motion_ = velocity_motion_;
          dead_reckoned_dt_ = last_dt_;
        }
        // Far from a prediction made with a velocity: the motion was not what it predicted.
        const bool surprise = poses_.size() >= 2 &&
                              (dev.translation().norm() > pc.surprise_distance ||
                               se3::angle(dev) > pc.surprise_angle_deg * M_PI / 180.0);
        out.recovered = out.recovered || surprise;
        inlier_ratio_ = 0.5 * (inlier_ratio_ > 0.0 ? inlier_ratio_ : r.inlier_ratio()) +
                        0.5 * r.inlier_ratio();
        rms_ = 0.5 * (rms_ > 0.0 ? rms_ : r.rms) + 0.5 * r.rms;
        out.degenerate = r.degenerate;
        last_degenerate_ = r.degenerate;
        out.status = implausible      ? FrameStatus::kUnreliable
                     : r.degenerate   ? FrameStatus::kDegenerate
                     : out.recovered ? FrameStatus::kRecovered
                                      : FrameStatus::kTracked;
      } else {
        out.status = FrameStatus::kPredictionOnly;
      }
      // A map that answers no scan (PipelineConfig::restart_after) starts again from this one.
      if (out.registration.status == RegistrationStatus::kTooFewMatches &&
          out.status == FrameStatus::kPredictionOnly) {
        ++unanswered_;
      } else if (trusted(out.status)) {
        unanswered_ = 0;
      }
      if (pc.restart_after > 0 && unanswered_ >= pc.restart_after) {
        map_.clear();
        unanswered_ = 0;
        out.map_restarted = true;
      }
    }
    const auto t2 = clock::now();

    // Keyframe: first frame, or enough motion since the last keyframe.
    if (out.status != FrameStatus::kTooFewPoints && out.status != FrameStatus::kUnreliable &&
        !frame_.empty()) {
      const SE3d since = se3::inverse(last_keyframe_) * pose;
      const bool first = poses_.empty() || map_.empty();
      if (first || since.translation().norm() >= pc.keyframe_distance ||
          se3::angle(since) >= pc.keyframe_angle_deg * M_PI / 180.0) {
        const Eigen::Matrix3f R = pose.linear().cast<float>();
        const Eigen::Vector3f t = pose.translation().cast<float>();
        if constexpr (kMapTakesMoments) {
          detail::transform_moments(moments_.data(), moments_.size(), R, t);
          map_.insert_moments(moments_, pose.translation());
        } else {
          world_.resize(frame_.size());
          for (std::size_t i = 0; i < frame_.size(); ++i) world_[i] = R * frame_[i] + t;
          map_.insert(world_, pose.translation());
        }
        last_keyframe_ = pose;
        out.keyframe = true;
      }
    }
    const auto t3 = clock::now();

    // Velocity bookkeeping: a frame registered from the dead-reckoned start measures its
    // motion from there.
    if (!poses_.empty()) {
      const SE3d& from = from_dead_reckoned ? dead_reckoned_ : poses_.back();
      velocity_motion_ = se3::inverse(from) * pose;
      last_dt_ = dt;
      out.velocity = se3::log(velocity_motion_) / dt;
    }
    last_status_ = out.status;
    poses_.push_back(pose);
    out.pose = pose;
    auto ms = [](clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); };
    out.timing.preprocess_ms = ms(t1 - t0);
    out.timing.register_ms = ms(t2 - t1);
    out.timing.map_ms = ms(t3 - t2);
    out.timing.total_ms = ms(t3 - t0);
    return out;
  }

  /// All poses so far (T_world_sensor).
  const std::vector<SE3d>& poses() const { return poses_; }
  const Map& map() const { return map_; }
  Map& map() { return map_; }
  Kernel& kernel() { return kernel_; }
  const Config& config() const { return cfg_; }
  /// The last frame's deskewed points (sensor frame, frame voxel) and registered points.
  const Cloud& frame_points() const { return frame_; }
  const Cloud& source_points() const { return source_; }
  /// With spread sources (PipelineConfig::spread_sources), the spread of each registered point
  /// (else empty, or stale).
  const std::vector<PointSpread>& source_spread() const { return spread_; }

  /// Forget everything (map, poses, velocity).
  void reset() {
    map_.clear();
    poses_.clear();
    velocity_motion_ = SE3d::Identity();
    last_keyframe_ = SE3d::Identity();
    last_dt_ = 0.0;
    inlier_ratio_ = 0.0;
    rms_ = 0.0;
    last_degenerate_ = false;
    last_status_ = FrameStatus::kFirstFrame;
    last_stamp_ = std::numeric_limits<double>::quiet_NaN();
    unanswered_ = 0;
  }

 private:
  /// The plausibility checks of a registration against the recent frames' (they also trigger
  /// the retries): its inlier share fell below retry_inlier_drop of their mean, or its RMS
  /// residual rose above retry_rms_factor times theirs (or retry_rms_floor).
  bool inliers_collapsed(const RegistrationResult& r) const {
    return inlier_ratio_ > 0.0 &&
           r.inlier_ratio() < cfg_.pipeline.retry_inlier_drop * inlier_ratio_;
  }
  bool residuals_jumped(const RegistrationResult& r) const {
    const PipelineConfig& pc = cfg_.pipeline;
    return pc.retry_rms_factor > 0.0 && rms_ > 0.0 &&
           r.rms > pc.retry_rms_factor * std::max(rms_, pc.retry_rms_floor);
  }
  /// The motion m, made over m_dt seconds, scaled to dt seconds in the Lie algebra (identity
  /// without a period or when it does not scale to a finite motion).
  static SE3d scaled_motion(const SE3d& m, double m_dt, double dt) {
    if (!(m_dt > 0.0)) return SE3d::Identity();
    const Vec6d xi = se3::log(m) * (dt / m_dt);
    return xi.allFinite() ? se3::exp(xi) : SE3d::Identity();
  }
  /// Every stride-th registered point (PipelineConfig::scout_stride), for the scouts.
  const Cloud& scout_points(int stride) {
    scout_source_.clear();
    for (std::size_t i = 0; i < source_.size(); i += static_cast<std::size_t>(stride))
      scout_source_.push_back(source_[i]);
    return scout_source_;
  }
  /// The better of two scouts: a constrained one before a degenerate one, then the one that
  /// explains more points. Along a road lined by rails and barriers most points match at any
  /// offset along it, and a wrong offset can match a few more; only at the right one do the
  /// sparse surfaces across the road (signs, gantries, posts) constrain every direction.
  static bool better_scout(const RegistrationResult& r, const RegistrationResult& best) {
    if (r.degenerate != best.degenerate) return !r.degenerate;
    return r.inliers > best.inliers;
  }
  /// Whether a start placed with `a` points in the first scan's free space is clearly better
  /// (true) or clearly worse (false) than one with `b`, or neither (nullopt): a right pose
  /// leaves a few points there (noise, a pose not yet converged), a wrong one several times as
  /// many; a start at rest (no violations either way) is never overruled.
  static std::optional<bool> better_start(std::size_t a, std::size_t b) {
    constexpr std::size_t kSlack = 10;
    if (2 * a + kSlack <= b) return true;
    if (2 * b + kSlack <= a) return false;
    return std::nullopt;
  }
  /// With the second frame at `pose`: its registered points that lie in the first scan's free
  /// space, and the first frame's that lie in the second scan's. Each direction alone is
  /// blind where its scan saw nothing (a road's far end), and to a guess that one scan's
  /// repeated objects (guard-rail posts) hide.
  std::size_t free_space_violations(const SE3d& pose) const {
    const SE3d second_in_first = se3::inverse(start_.first_pose) * pose;
    return start_.first.violations(source_, second_in_first) +
           start_.second.violations(start_.first_points, se3::inverse(second_in_first));
  }
  /// The free space of `scan` (PipelineConfig::free_space_cell_deg), its points in the range
  /// crop.
  void see_free_space(const std::vector<Point>& scan, FreeSpace& into) const {
    const PipelineConfig& pc = cfg_.pipeline;
    FreeSpace::Config fc;
    fc.cell_deg = pc.free_space_cell_deg;
    into = FreeSpace(fc);
    into.begin();
    const double rmin2 = pc.min_range * pc.min_range, rmax2 = pc.max_range * pc.max_range;
    for (const Point& p : scan) {
      const float x = point::x(p), y = point::y(p), z = point::z(p);
      const double r2 = static_cast<double>(x) * x + static_cast<double>(y) * y +
                        static_cast<double>(z) * z;
      if (r2 >= rmin2 && r2 <= rmax2) into.add(x, y, z);
    }
    into.finish();
  }
  /// Whether a shifted or wide-gate scout's registration replaces the frame's own: it must be
  /// constrained, and explain more points than a constrained one, or retry_inlier_drop of a
  /// degenerate one's (which only kept its prediction along the free direction).
  bool better_constrained(const RegistrationResult& alt, const RegistrationResult& cur) const {
    if (!alt.ok() || alt.degenerate) return false;
    if (cur.degenerate)
      return static_cast<double>(alt.inliers) >=
             cfg_.pipeline.retry_inlier_drop * static_cast<double>(cur.inliers);
    return alt.inliers > cur.inliers;
  }
  bool use_point_time() const {
    const TimeSource ts = cfg_.pipeline.time_source;
    return point::has_time_v<Point> && (ts == TimeSource::kPoint || ts == TimeSource::kAuto);
  }
  bool use_azimuth_time() const {
    const TimeSource ts = cfg_.pipeline.time_source;
    return ts == TimeSource::kAzimuth ||
           (ts == TimeSource::kAuto && !point::has_time_v<Point> && cfg_.pipeline.spinning);
  }

  /// The frame table's size hint for a scan of n points: a generous bound on its voxels (the
  /// table's load stays <= 1/2 anyway; real6 fills 10.9k of 124k points).
  static std::size_t frame_voxels_for(std::size_t n) {
    return std::min<std::size_t>(n / 4 + 64, std::size_t{1} << 17);
  }

  /// Allocates, and touches, the per-frame buffers for scans of up to n points
  /// (PipelineConfig::reserve_scan_points): a first touch costs ~10 us a 4 KiB page on a VM,
  /// and without this real6's first frame touched ~900 pages (preprocessing 9 ms, not 1) and
  /// its second frame's registration ~120. The frame's voxels and registered points are
  /// guessed at n / 8 and n / 32 (real6: 10.9k and 2.4k of 124k points); a larger frame
  /// grows the buffers as before.
  void reserve_scan(std::size_t n) {
    keys_.assign(kBlock + 1, 0);
    runs_.assign(kBlock + 1, Run{});
    starts_.assign(kBlock + 3, 0);
    if (n == 0) return;
    table_.reserve(frame_voxels_for(n));
    const std::size_t voxels = n / 8 + 64, source = n / 32 + 64;
    detail::reserve_touched(frame_, voxels, Vec3f::Zero());
    if (kMapTakesMoments || spreading())
      detail::reserve_touched(moments_, voxels, VoxelMoments{});
    if (spreading()) {
      detail::reserve_touched(blocks_, source, Block{});
      detail::reserve_touched(block_keys_, voxels, std::uint64_t{0});
      detail::reserve_touched(spread_, source, PointSpread::Zero().eval());
      block_table_.reserve(voxels / 2 + 16);
    }
    detail::reserve_touched(source_, source, Vec3f::Zero());
    const auto stride = static_cast<std::size_t>(std::max(1, cfg_.pipeline.scout_stride));
    if (stride > 1) detail::reserve_touched(scout_source_, source / stride + 1, Vec3f::Zero());
    if (cfg_.pipeline.deskew) {
      detail::reserve_touched(times_, voxels, 0.0);
      detail::reserve_touched(source_index_, source, std::uint32_t{0});
      detail::reserve_touched(source_kept_, source, Vec3f::Zero());
    }
    source_ds_.reserve(voxels);
    icp_.template reserve<Map, Kernel>(source);
  }

  void preprocess(const std::vector<Point>& scan, const SE3d& motion, double dt, FrameResult& out) {
    const PipelineConfig& pc = cfg_.pipeline;
    const double inv = 1.0 / pc.voxel_size;
    const double rmin2 = pc.min_range * pc.min_range, rmax2 = pc.max_range * pc.max_range;
    const bool want_time = pc.deskew && (use_point_time() || use_azimuth_time());
    frame_.clear();
    times_.clear();
    moments_.clear();
    // The map takes the frame as moments, or the registered points are their source voxels'
    // means with their spread (PipelineConfig::spread_sources), made of these moments.
    const bool with_moments = kMapTakesMoments || spreading();
    const std::int64_t moment_cap = pc.max_points_per_voxel;
    // Sized for a KITTI scan's voxels (a quarter of the points), but capped: the table grows at
    // load 1/2 anyway, and a 5-million-point scan of an ordinary scene (31k voxels) would
    // otherwise allocate 64 MB of slots for it.
    table_.reset(frame_voxels_for(scan.size()));
    // Two passes over blocks of kBlock input points (scratch memory independent of the scan
    // size). Pass 1, streaming and free of branches: a voxel key per point (detail::voxel_keys,
    // four at a time with AVX2; kNoVoxelKey when it is non-finite, outside the range crop or
    // outside the key range), then the runs of consecutive points in one voxel. A spinning
    // sensor's consecutive points mostly share a voxel (82 % of a KITTI scan's at 0.5 m), so
    // pass 2 probes the table once a run, not once a point. Pass 2: the probe of run r + kAhead
    // is prefetched, the probe of run r + kProbe made (creating its voxel: in run order, so
    // voxels are numbered as a point-by-point pass numbers them) and its moments prefetched,
    // and run r's points added to its voxel's moments, so a voxel receives its points in input
    // order.
    const std::size_t n = scan.size();
    std::size_t invalid = 0;
    double t_min = std::numeric_limits<double>::infinity();
    double t_max = -std::numeric_limits<double>::infinity();
    auto probe = [&](Run& run, const Point* pts) {  // pts: the block's points
      const auto [slot, inserted] = table_.find_or_insert_hashed(
          run.key, run.hash, static_cast<std::uint32_t>(frame_.size()));
      run.slot = slot;
      if (!inserted) {
        if (with_moments) detail::prefetch(moments_.data() + slot);
        return;
      }
      const Point& p = pts[run.begin];
      const float x = point::x(p), y = point::y(p), z = point::z(p);
      frame_.emplace_back(x, y, z);
      if (with_moments) {
        moments_.emplace_back();
        moments_.back().anchor = frame_.back();
        moments_.back().n = 1.0f;
      }
      // The voxel's first point is its anchor: the run's other points are added to it.
      ++run.begin;
      if (want_time) {
        double t;
        if (use_point_time()) {
          t = point::time(p);
          if (!std::isfinite(t)) t = 0.0;
        } else {
          t = preprocess::azimuth_time(x, y, pc.frame_period);
        }
        times_.push_back(t);
        t_min = std::min(t_min, t);
        t_max = std::max(t_max, t);
      }
    };
    for (std::size_t b0 = 0; b0 < n; b0 += kBlock) {
      const std::size_t bn = std::min(kBlock, n - b0);
      const Point* pts = scan.data() + b0;
      invalid += detail::voxel_keys(pts, bn, inv, rmin2, rmax2, keys_.data());
      keys_[bn] = kNoVoxelKey;  // sentinel: every run ends before it
      const std::size_t nruns = detail::run_starts(keys_.data(), bn, starts_.data());
      for (std::size_t r = 0; r < nruns; ++r) {
        const std::uint64_t key = keys_[starts_[r]];
        runs_[r] = Run{key, mix64(key), starts_[r], 0};
      }
      for (std::size_t r = 0; r < kAhead && r < nruns; ++r) table_.prefetch_hashed(runs_[r].hash);
      for (std::size_t r = 0; r < kProbe && r < nruns; ++r) probe(runs_[r], pts);
      for (std::size_t r = 0; r < nruns; ++r) {
        if (r + kAhead < nruns) table_.prefetch_hashed(runs_[r + kAhead].hash);
        if (r + kProbe < nruns) probe(runs_[r + kProbe], pts);
        if (with_moments) {
          const Run& run = runs_[r];
          detail::MomentSum m(moments_[run.slot]);
          // The points the voxel still takes, counted in an integer: tested against the float
          // count, the loop's exit would wait on the sum of the point before.
          std::int64_t room = moment_cap - static_cast<std::int64_t>(m.count());
          for (std::size_t i = run.begin; room > 0 && keys_[i] == run.key; ++i, --room)
            m.add(point::x(pts[i]), point::y(pts[i]), point::z(pts[i]));
          m.store(moments_[run.slot]);
        }
      }
    }
    out.invalid_points = invalid;
    out.frame_points = frame_.size();
    // The motion the frame is deskewed with (identity: not deskewed). times_ holds one time
    // per frame voxel exactly when the frame is to be deskewed (refine_deskew tests that).
    deskew_motion_ = SE3d::Identity();
    if (!times_.empty()) {
      // Point times relative to the middle of the sweep, the reference time of the pose (as in
      // KITTI, whose Velodyne faces forward, towards the cameras, mid-sweep).
      const double t_ref = 0.5 * (t_min + t_max);
      for (double& t : times_) t -= t_ref;
      t_lo_ = t_min - t_ref;
      t_hi_ = t_max - t_ref;
      // Without two poses there is no velocity: the second frame is deskewed by refine_deskew.
      if (poses_.size() >= 2) {
        preprocess::SweepInterpolator interp;
        if (interp.init(motion, dt, t_lo_, t_hi_)) {
          apply_deskew(interp);
          deskew_motion_ = motion;
        }
      }
    }
    // With times, each registered point's frame voxel too: the refinement moves the
    // registered points by their own times (refine_deskew).
    if (spreading())
      spread_sources(pc.source_voxel_size);
    else
      source_ds_.apply(frame_, pc.source_voxel_size, source_, preprocess::VoxelMode::kFirst,
                       times_.empty() ? nullptr : &source_index_);
    out.source_points = source_.size();
  }

  /// The registered points as the means of the frame's points in each source voxel, with their
  /// spread (PipelineConfig::spread_sources): the frame voxels' moments summed per source
  /// voxel, in frame voxel order (a voxel's first frame voxel numbers it, as with kFirst).
  void spread_sources(double voxel_size) {
    const double inv = 1.0 / voxel_size;
    const std::size_t nf = frame_.size();
    source_index_.clear();
    blocks_.clear();
    block_table_.reset(nf / 2 + 16);
    // Keys first, then the probes in frame order, each slot prefetched kAhead voxels early (a
    // probe is otherwise a cache miss, as in VoxelDownsampler).
    block_keys_.resize(nf);
    for (std::size_t i = 0; i < nf; ++i) {
      const Vec3f& p = frame_[i];
      const double sx = std::floor(p.x() * inv), sy = std::floor(p.y() * inv),
                   sz = std::floor(p.z() * inv);
      const bool in = scaled_coord_in_range(sx) && scaled_coord_in_range(sy) &&
                      scaled_coord_in_range(sz);
      block_keys_[i] = in ? pack_key_unchecked(static_cast<std::int32_t>(sx),
                                               static_cast<std::int32_t>(sy),
                                               static_cast<std::int32_t>(sz))
                          : kNoVoxelKey;
    }
    for (std::size_t i = 0; i < nf; ++i) {
      if (i + kAhead < nf && block_keys_[i + kAhead] != kNoVoxelKey)
        block_table_.prefetch(block_keys_[i + kAhead]);
      const std::uint64_t key = block_keys_[i];
      if (key == kNoVoxelKey) continue;
      const auto [slot, inserted] =
          block_table_.find_or_insert(key, static_cast<std::uint32_t>(blocks_.size()));
      const VoxelMoments& m = moments_[i];
      if (inserted) {
        blocks_.emplace_back();
        for (int k = 0; k < 3; ++k) blocks_.back().anchor[k] = m.anchor[k];
        source_index_.push_back(static_cast<std::uint32_t>(i));
      }
      Block& b = blocks_[slot];
      // m's moments, about its anchor, moved to the block's: xx + sum d^T + d sum^T + n d d^T.
      const double n = m.n;
      const double d[3] = {static_cast<double>(m.anchor.x()) - b.anchor[0],
                           static_cast<double>(m.anchor.y()) - b.anchor[1],
                           static_cast<double>(m.anchor.z()) - b.anchor[2]};
      const double sum[3] = {m.sum.x(), m.sum.y(), m.sum.z()};
      constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
      for (int k = 0; k < 6; ++k) {
        const int r = kRow[k], c = kCol[k];
        b.xx[k] += m.xx[k] + sum[r] * d[c] + d[r] * sum[c] + n * d[r] * d[c];
      }
      for (int k = 0; k < 3; ++k) b.sum[k] += sum[k] + n * d[k];
      b.n += n;
    }
    // A block whose points do not lie on one plane (an edge, a corner, a bush) is registered
    // by its first point alone, as without spread: the plane matched at its mean would not be
    // the plane of most of its points, and the mean may lie on no surface at all.
    const std::size_t nb = blocks_.size();
    source_.resize(nb);
    spread_.resize(nb);
    for (std::size_t j = 0; j < nb; ++j) {
      const Block& b = blocks_[j];
      const Vec3d anchor(b.anchor[0], b.anchor[1], b.anchor[2]);
      const Vec3d mean = Vec3d(b.sum[0], b.sum[1], b.sum[2]) / b.n;
      // Covariance about the mean (upper triangle, xx's order).
      double c[6];
      constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
      for (int k = 0; k < 6; ++k) c[k] = b.xx[k] / b.n - mean[kRow[k]] * mean[kCol[k]];
      // Its eigenvalues in closed form (core/plane.hpp), without eigenvectors.
      bool planar = false;
      if (b.n >= 3.0) {
        const detail::EigenCubic e = detail::eigen3_cubic(c[0], c[1], c[2], c[3], c[4], c[5]);
        if (e.ok) {
          double cs, sn;
          detail::eigen3_angle(e.r, cs, sn);
          constexpr double kSqrt3 = 1.7320508075688772;
          const double l2 = e.m + 2.0 * e.p * cs;
          const double l0 = e.m - e.p * (cs + kSqrt3 * sn);
          const double l1 = e.m - e.p * (cs - kSqrt3 * sn);
          planar = l0 <= kMaxThick2 && l0 <= kMaxFlat2 * l1 && (l1 - l0) >= kMinPlanarity * l2;
        }
      }
      if (!planar) {
        source_[j] = anchor.cast<float>();
        spread_[j].setZero();
        continue;
      }
      const Vec3d at = anchor + mean;
      source_[j] = at.cast<float>();
      // The Cholesky factor of the covariance, a tiny ridge keeping a flat one factorisable.
      const double ridge = 1e-10;
      const double l00 = std::sqrt(c[0] + ridge);
      const double l10 = c[1] / l00, l20 = c[2] / l00;
      const double l11 = std::sqrt(std::max(ridge, c[3] + ridge - l10 * l10));
      const double l21 = (c[4] - l20 * l10) / l11;
      const double l22 = std::sqrt(std::max(ridge, c[5] + ridge - l20 * l20 - l21 * l21));
      PointSpread& L = spread_[j];
      L << static_cast<float>(l00), 0.0f, 0.0f, static_cast<float>(l10),
          static_cast<float>(l11), 0.0f, static_cast<float>(l20), static_cast<float>(l21),
          static_cast<float>(l22);
    }
    if (times_.empty()) source_index_.clear();
  }
  /// What the registrations of source_ pass as their spread (none without spread_sources).
  const std::vector<PointSpread>* spread() const { return spreading() ? &spread_ : nullptr; }
  /// Whether the registered points carry their spread (PipelineConfig::spread_sources).
  bool spreading() const {
    const SpreadSources s = cfg_.pipeline.spread_sources;
    return s == SpreadSources::kOn || (s == SpreadSources::kAuto && kMapTakesMoments);
  }

  /// Move the frame's points and moments by the interpolator's transform at each point's time.
  void apply_deskew(const preprocess::SweepInterpolator& interp) {
    for (std::size_t i = 0; i < frame_.size(); ++i) {
      const preprocess::SweepInterpolator::Affine M = interp.at(times_[i]);
      frame_[i] = M.leftCols<3>() * frame_[i] + M.col(3);
      if (!moments_.empty()) moments_[i].transform(M.leftCols<3>(), M.col(3));
    }
  }

  /// Deskew refinement (PipelineConfig::deskew_iterations): deskew the registered points again,
  /// with the motion halfway (in the Lie algebra) between the one they are deskewed with and
  /// the frame's registered motion, and register again from the registered pose, while that
  /// moves a point 10 m away by more than the tolerance. A registration that fails, or whose
  /// inlier ratio collapses against the one before it (retry_inlier_drop), ends the refinement
  /// and is dropped: the frame keeps the last good registration and the deskew it was made
  /// with. The frame's points and moments (the map's input) are moved to that deskew once, at
  /// the end.
  void refine_deskew(double dt, FrameResult& out) {
    const PipelineConfig& pc = cfg_.pipeline;
    if (times_.empty() || poses_.empty() || pc.deskew_iterations == 0) return;
    constexpr double kLever = 10.0;  // metres: the point whose displacement is bounded
    const SE3d frame_motion = deskew_motion_;  // what frame_ is deskewed with
    for (int k = 0; k < pc.deskew_iterations; ++k) {
      const RegistrationResult& cur = out.registration;
      if (!cur.ok() || !cur.pose.matrix().allFinite()) break;
      // Half a step towards the registered motion: deskewed with the registered motion
      // itself, a frame's forward step can alternate from one refinement (and one frame) to the
      // next along a weakly constrained street (0.78 / 1.22 / 0.76 m for 1.0 m), and a
      // 10 m/s zigzag drifted 0.40 % instead of 0.044 % (docs/benchmarks.md).
      const SE3d registered = se3::inverse(poses_.back()) * cur.pose;
      const SE3d motion =
          se3::exp(0.5 * (se3::log(deskew_motion_) + se3::log(registered)));
      if (preprocess::deskew_change(deskew_motion_, motion, dt, t_lo_, t_hi_, kLever) <=
          pc.deskew_tolerance)
        break;
      preprocess::SweepInterpolator interp;
      if (!interp.init_change(deskew_motion_, motion, dt, t_lo_, t_hi_)) break;
      source_kept_ = source_;
      for (std::size_t i = 0; i < source_.size(); ++i)
        source_[i] = interp.apply(times_[source_index_[i]], source_[i]);
      icp_.config().max_iterations =
          std::min(pc.registration.max_iterations, pc.deskew_refine_iterations);
      RegistrationResult next =
          icp_.align(source_, map_, kernel_, cur.pose, kKeepCaches, spread());
      icp_.config() = pc.registration;
      ++out.deskew_refinements;
      if (!next.ok() || !next.pose.matrix().allFinite() ||
          next.inlier_ratio() < pc.retry_inlier_drop * cur.inlier_ratio()) {
        source_.swap(source_kept_);
        break;
      }
      deskew_motion_ = motion;
      out.registration = next;
    }
    preprocess::SweepInterpolator interp;
    if (interp.init_change(frame_motion, deskew_motion_, dt, t_lo_, t_hi_)) apply_deskew(interp);
  }

  Config cfg_;
  Map map_;
  Kernel kernel_;
  PointToPlaneIcp<> icp_;
  // A frame's registrations after its first: the map and source_'s order have not changed.
  static constexpr auto kKeepCaches = PointToPlaneIcp<>::Caches::kKeepSameMap;
  static constexpr auto kFresh = PointToPlaneIcp<>::Caches::kFresh;
  std::vector<SE3d> poses_;
  SE3d velocity_motion_ = SE3d::Identity();
  SE3d last_keyframe_ = SE3d::Identity();
  double last_dt_ = 0.0;
  double inlier_ratio_ = 0.0;  // running mean of recent inlier ratios
  double rms_ = 0.0;              // running mean of recent inlier RMS residuals
  bool last_degenerate_ = false;  // the last accepted registration was degenerate
  // The last frame's status: after an unreliable or prediction-only one this frame's start is
  // scouted, after an unreliable one also from its prediction:
  FrameStatus last_status_ = FrameStatus::kFirstFrame;
  int unanswered_ = 0;  // frames in a row whose registration the map could not answer
  SE3d dead_reckoned_ = SE3d::Identity();  // that frame's prediction,
  SE3d dead_reckoned_motion_ = SE3d::Identity();  // made with this motion
  double dead_reckoned_dt_ = 0.0;                 // over this period
  double last_stamp_ = std::numeric_limits<double>::quiet_NaN();
  // The retry candidates of a collapsed registration (process).
  enum class RetryKind { kYaw, kWideGate, kOffset, kDeadReckoned };
  struct Retry {
    SE3d guess;
    RetryKind kind;
  };
  std::vector<Retry> retry_;
  // What ranks the second frame's start guesses (free_space_violations), kept until then.
  struct StartEvidence {
    FreeSpace first, second;  // the first and the second scan's free space
    Cloud first_points;       // the first frame's registered points, in its sensor frame
    SE3d first_pose = SE3d::Identity();
    void clear() {
      first.clear();
      second.clear();
      first_points.clear();
      first_points.shrink_to_fit();
    }
  };
  StartEvidence start_;

  // preprocess() works through blocks of kBlock points and prefetches (probes) the table
  // kAhead (kProbe) runs ahead.
  static constexpr std::size_t kBlock = 8192, kAhead = 16, kProbe = kAhead / 2;
  // A run of consecutive input points in one frame voxel (preprocess).
  struct Run {
    std::uint64_t key;
    std::uint64_t hash;  // mix64(key): the table's prefetch and probe hash once
    std::size_t begin;   // the block's first point not yet added to the voxel's moments
    std::uint32_t slot;  // the voxel's index in frame_ (moments_), once probed
  };

  detail::VoxelIndexTable table_;
  std::vector<Run> runs_;
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> starts_;
  preprocess::VoxelDownsampler source_ds_;
  Cloud frame_, source_, world_;
  Cloud scout_source_;  // every scout_stride-th source_ point (the retry scouts')
  std::vector<double> times_;
  std::vector<std::uint32_t> source_index_;  // frame_ index of each source_ point (with times)
  Cloud source_kept_;                        // source_ before a refinement (refine_deskew)
  SE3d deskew_motion_ = SE3d::Identity();  // the motion source_ (and frame_) is deskewed with
  double t_lo_ = 0.0, t_hi_ = 0.0;         // times_' range (seconds from the reference)
  std::vector<VoxelMoments> moments_;
  // The source voxels' moments (spread_sources), about each one's first anchor.
  struct Block {
    double anchor[3] = {0.0, 0.0, 0.0};
    double n = 0.0;
    double sum[3] = {0.0, 0.0, 0.0};
    double xx[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  // upper triangle, VoxelMoments' order
  };
  std::vector<Block> blocks_;
  detail::VoxelIndexTable block_table_;
  std::vector<std::uint64_t> block_keys_;  // each frame voxel's source voxel key
  std::vector<PointSpread> spread_;  // one per source_ point (spread_sources)
  // A source voxel registers with its spread when its points pass a planarity test in the
  // sensor frame: l0 <= 0.08^2 m^2, l0 <= 0.1^2 l1, (l1 - l0) / l2 >= 0.25.
  static constexpr double kMaxThick2 = 0.0064, kMaxFlat2 = 0.01, kMinPlanarity = 0.25;
};

}  // namespace fastlo
