// SPDX-License-Identifier: MIT
#pragma once
/// The odometry pipeline's configuration: plain aggregates with defaults for KITTI (HDL-64E,
/// 10 Hz, ~120k points a sweep); mid360() gives defaults for a Livox MID360.
#include <fastlo/registration/point_to_plane.hpp>

namespace fastlo {

/// Where per-point times for deskewing come from.
enum class TimeSource {
  kAuto,     ///< the point type's time when it has one, else the azimuth if `spinning`
  kPoint,    ///< the point type's time field (required)
  kAzimuth,  ///< computed from the azimuth (spinning sensors)
  kNone      ///< no per-point time: deskew is off
};

/// What a registered point stands for (PipelineConfig::spread_sources).
enum class SpreadSources {
  kAuto,  ///< kOn for maps that take moments (SurfelMap), kOff for the others
  kOn,    ///< a planar source voxel: its points' mean with their spread (PointSpread)
  kOff    ///< one point a source voxel, its first
};

struct PipelineConfig {
  /// Range crop, metres from the sensor.
  double min_range = 2.0;
  double max_range = 100.0;
  /// Frame voxel (the map's input) and the coarser voxel of the points that are registered.
  double voxel_size = 0.5;
  double source_voxel_size = 1.5;
  /// kOn: a source voxel whose raw points (up to max_points_per_voxel a frame voxel) lie on a
  /// plane is registered as their mean with their spread (PointSpread), so it registers as all
  /// of them would against the plane matched at the mean, at the cost of one match; other
  /// source voxels by their first point, as with kOff. Against a map whose planes are the
  /// least-squares fits of the same moments (SurfelMap) a planar voxel of a scan registered to
  /// itself then contributes exactly nothing at the true pose (docs/benchmarks.md, "Spread
  /// sources"). kAuto: kOn for maps that take moments. Off by default for now: on, SurfelMap
  /// tracks the hard regimes better, but some retry and plausibility decisions of the
  /// hard-input tests turn on float rounding (docs/benchmarks.md, "Spread sources").
  SpreadSources spread_sources = SpreadSources::kOff;
  /// Raw points per frame voxel whose statistics reach the map (maps that take moments).
  int max_points_per_voxel = 20;
  /// Motion compensation of each sweep with the constant-velocity model.
  bool deskew = true;
  TimeSource time_source = TimeSource::kAuto;
  /// Deskew refinement. The constant-velocity motion misses turns and speed changes, and a
  /// sweep deskewed with it carries the miss into the registration and the map. So after the
  /// registration the sweep is deskewed again, with the motion halfway between the one it was
  /// deskewed with and its own registered motion (last pose to this one), and registered again
  /// from its pose, while that moves a point 10 m from the sensor by more than deskew_tolerance
  /// metres at an end of the sweep (preprocess::deskew_change), at most deskew_iterations times
  /// (0: the constant-velocity deskew only). The second frame, which has no velocity yet, is
  /// deskewed this way too. Simulated HDL-64E drives with motion distortion, 400 frames: t_err
  /// 0.69-48 % -> 0.02-0.05 % (docs/benchmarks.md).
  int deskew_iterations = 3;
  double deskew_tolerance = 0.005;
  /// Gauss-Newton iterations of each refinement's registration (>= 1). It starts from the
  /// frame's registered pose, millimetres from where it ends; run to the full iteration cap,
  /// the refinements were most of a hand-held walk's frame time, for the same result.
  int deskew_refine_iterations = 3;
  /// The sensor spins (azimuth gives time when points carry none).
  bool spinning = true;
  /// Sweep / frame period, seconds (when the caller gives no stamps).
  double frame_period = 0.1;
  /// The map's tables are sized for this many voxels (map points) when the odometry is
  /// constructed, for maps that offer reserve(): a map growing up to it never stalls a frame
  /// with a rehash (simulated HDL-64 drive, 400 frames: five frames of 8-31 ms gone, peak RSS
  /// 28 -> 22 MB; docs/benchmarks.md). KITTI's 100 m maps hold ~0.8-1.3e5 voxels; each voxel
  /// reserved costs ~90 bytes (SurfelMap) or ~30 bytes (KdTreePlaneMap). 0 = grow on demand.
  std::size_t reserve_map_voxels = std::size_t{1} << 17;
  /// The per-frame buffers (voxel table, moments, registration scratch) are allocated, and
  /// their memory touched, for scans of this many points when the odometry is constructed, so
  /// that the first frames do not page-fault on them: ~900 first touches, 8 ms, in real6's
  /// first frame and ~120 in its second frame's registration on this project's VM
  /// (docs/benchmarks.md). Larger scans grow the buffers as before. 0 = allocate on demand.
  std::size_t reserve_scan_points = std::size_t{1} << 17;
  /// A new keyframe (map update) after this much motion since the last one.
  double keyframe_distance = 0.5;
  double keyframe_angle_deg = 5.0;
  /// Fewer points than this after preprocessing: the frame is not registered.
  std::size_t min_points = 100;
  /// Registration results that move this far from the prediction are rejected (metres, rad).
  double max_prediction_deviation = 5.0;
  double max_prediction_deviation_rot = 0.5;
  /// Retry from guesses rotated by +-1, +-2 and +-4 times this yaw (degrees) when the inlier
  /// ratio falls below retry_inlier_drop times its recent mean, or the RMS residual rises above
  /// retry_rms_factor times its own (a turn the prediction missed, or one that ended abruptly).
  /// 0 disables.
  double retry_yaw_deg = 3.0;
  double retry_inlier_drop = 0.75;
  /// The same trigger when the inlier RMS residual exceeds this times its recent mean (0: off).
  double retry_rms_factor = 2.5;
  /// ... of its recent mean or of this floor (metres), whichever is larger: a static sensor's
  /// near-zero RMS must not turn noise into retries.
  double retry_rms_floor = 0.005;
  /// On the same trigger, one more registration from the prediction with this first
  /// correspondence gate (metres; a jump the prediction missed: a bad stamp, a dropped frame, a
  /// knock). 0 disables. The retry that explains the most points wins.
  double retry_gate = 3.0;
  /// And from guesses shifted by +-this along the sensor's x and y axes (metres; 0 disables).
  double retry_offset = 1.5;
  /// Each retry candidate above is scored after at most this many Gauss-Newton iterations;
  /// only the best one then runs to convergence (>= 1). Simulated HDL-64 drive, 400 frames, six
  /// retried: a retried frame's registration 13.5 -> 6.1 ms (SurfelMap), 65 -> 27 ms (KD-tree),
  /// the same KITTI metric (docs/benchmarks.md).
  int retry_iterations = 3;
  /// ... on every scout_stride-th registered point (>= 1; 1 = all of them), except when a start
  /// is scouted (bootstrap_reach): a scout only has to rank its guess against the others, and
  /// the winner then runs on all the points (docs/benchmarks.md, "Regimes").
  int scout_stride = 4;
  /// The second frame, which has no velocity to predict with (and a frame after one that was
  /// not trusted), is also scouted from guesses shifted by +-bootstrap_step, +-2 bootstrap_step,
  /// ... up to +-bootstrap_reach metres along the sensor's x axis (a vehicle already moving
  /// when the odometry starts); 0 disables.
  double bootstrap_reach = 4.0;
  double bootstrap_step = 1.0;
  /// Those guesses are ranked first by the first scan's free space (FreeSpace), in direction
  /// cells of this edge (degrees; 0 disables: ranked by the registrations alone).
  double free_space_cell_deg = 0.25;
  /// A registration this far (metres, degrees) from a prediction made with a velocity is
  /// reported FrameStatus::kRecovered, not kTracked: the motion was not the predicted one.
  double surprise_distance = 0.5;
  double surprise_angle_deg = 5.0;
  /// A registration that fails the plausibility checks (its inlier share collapsed, or its
  /// residuals jumped, against the recent frames') is still trusted when it lies within this
  /// of the prediction (metres, degrees): data and motion model agree, the scene changed.
  double agree_distance = 0.1;
  double agree_angle_deg = 1.0;
  /// A map that answers none of this many frames in a row (each registration matched fewer
  /// than registration.min_matches points: a first scan of noise, or the sensor carried where
  /// the map does not reach) is dropped, and the map starts again from the current frame at
  /// its predicted pose (FrameResult::map_restarted). 0 = never.
  int restart_after = 3;
  RegistrationConfig registration{};
};

/// Defaults for a Livox MID360 (~20k points a scan, 0.1-40 m, non-repetitive, 10 Hz). Its
/// SurfelMap settings: correspondence::mid360_surfel_map().
inline PipelineConfig mid360_pipeline() {
  PipelineConfig c;
  c.min_range = 0.3;
  c.max_range = 40.0;
  c.voxel_size = 0.25;
  c.source_voxel_size = 0.5;
  c.spinning = false;
  c.keyframe_distance = 0.3;
  c.keyframe_angle_deg = 5.0;
  c.min_points = 50;
  c.reserve_scan_points = std::size_t{1} << 15;  // ~20k points a scan
  c.registration.max_correspondence_distance = 0.5;
  c.registration.min_correspondence_distance = 0.05;
  return c;
}

}  // namespace fastlo
