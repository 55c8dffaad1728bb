// SPDX-License-Identifier: MIT
#pragma once
/// The example programs' YAML configuration (yaml-cpp 0.7): one file sets the pipeline, both map
/// policies, the robust kernel, the reader options and loop closure. examples/config/kitti.yaml
/// and mid360.yaml document every key.
///
/// Loading is strict, because a typo in a config silently running on defaults is the worst
/// outcome of a long odometry run: an unknown or duplicated key, a value of the wrong type, a
/// non-finite number or a value out of range is a ConfigError whose message is
/// "<file>: <key>: <problem> (line N)", key being the dotted path ("pipeline.voxel_size").
/// Keys that are absent keep the defaults the caller passes in (kitti_defaults() or
/// mid360_defaults()). Paths never come from a config, only from the command line.
///
/// One schema (visit_config) drives the loader, the writer (dump_config) and the key list
/// (config_keys), so the three cannot disagree.
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>
#include <fastlo/io/options.hpp>
#include <fastlo/kernel/cauchy.hpp>
#include <fastlo/kernel/geman_mcclure.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/l2.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/kernel/tukey.hpp>
#include <fastlo/kernel/welsch.hpp>
#include <fastlo/loop/slam.hpp>
#include <fastlo/odometry/odometry.hpp>

#include "loop_descriptor.hpp"

#include <yaml-cpp/yaml.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace fastlo::app {

/// Control bytes (a NUL would cut the message short) as \xNN, so a message is one printable line.
inline std::string printable(const std::string& s) {
  std::string out;
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c != 0x7f) {
      out += ch;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

/// A bad configuration: "<file>: <key>: <problem>" (or "<file>: <problem>" without a key).
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& file, const std::string& key, const std::string& problem)
      : std::runtime_error(file + ": " + (key.empty() ? "" : printable(key) + ": ") +
                           printable(problem)),
        file_(file),
        key_(printable(key)) {}
  const std::string& file() const noexcept { return file_; }
  /// Dotted key path, empty for errors of the whole file (syntax, unreadable).
  const std::string& key() const noexcept { return key_; }

 private:
  std::string file_, key_;
};

enum class MapKind { kSurfel, kKdTree };
enum class KernelKind { kPko, kHuber, kCauchy, kGemanMcClure, kTukey, kWelsch, kL2 };
enum class LoopMethod { kOff, kScanContext, kIris };

template <class E>
struct Named {
  const char* name;
  E value;
};
inline constexpr std::array<Named<MapKind>, 2> kMapNames{
    {{"surfel", MapKind::kSurfel}, {"kdtree", MapKind::kKdTree}}};
inline constexpr std::array<Named<KernelKind>, 7> kKernelNames{{{"pko", KernelKind::kPko},
                                                                {"huber", KernelKind::kHuber},
                                                                {"cauchy", KernelKind::kCauchy},
                                                                {"geman-mcclure",
                                                                 KernelKind::kGemanMcClure},
                                                                {"tukey", KernelKind::kTukey},
                                                                {"welsch", KernelKind::kWelsch},
                                                                {"l2", KernelKind::kL2}}};
inline constexpr std::array<Named<TimeSource>, 4> kTimeSourceNames{
    {{"auto", TimeSource::kAuto},
     {"point", TimeSource::kPoint},
     {"azimuth", TimeSource::kAzimuth},
     {"none", TimeSource::kNone}}};
inline constexpr std::array<Named<SpreadSources>, 3> kSpreadSourcesNames{
    {{"auto", SpreadSources::kAuto}, {"on", SpreadSources::kOn}, {"off", SpreadSources::kOff}}};
inline constexpr std::array<Named<LoopMethod>, 3> kLoopNames{{{"off", LoopMethod::kOff},
                                                             {"scancontext",
                                                              LoopMethod::kScanContext},
                                                             {"iris", LoopMethod::kIris}}};

template <class E, std::size_t N>
const char* name_of(E v, const std::array<Named<E>, N>& table) {
  for (const auto& n : table)
    if (n.value == v) return n.name;
  return "?";
}
template <class E, std::size_t N>
bool parse_name(std::string_view s, const std::array<Named<E>, N>& table, E& out) {
  for (const auto& n : table)
    if (s == n.name) {
      out = n.value;
      return true;
    }
  return false;
}
template <class E, std::size_t N>
std::vector<std::string> names_of(const std::array<Named<E>, N>& table) {
  std::vector<std::string> v;
  for (const auto& n : table) v.emplace_back(n.name);
  return v;
}
inline const char* to_string(MapKind k) { return name_of(k, kMapNames); }
inline const char* to_string(KernelKind k) { return name_of(k, kKernelNames); }
inline const char* to_string(LoopMethod k) { return name_of(k, kLoopNames); }

/// Parameters of every built-in kernel; the one named by ProgramConfig::kernel is used.
struct KernelParams {
  kernel::PkoConfig pko{};
  kernel::HuberConfig huber{};
  kernel::CauchyConfig cauchy{};
  kernel::GemanMcClureConfig geman_mcclure{};
  kernel::TukeyConfig tukey{};
  kernel::WelschConfig welsch{};
};

/// The loop_closure: section. With a method other than off the frame loop runs fastlo::Slam
/// (docs/loop_closure.md#in-the-programs); `slam` holds everything of its SlamConfig except the
/// odometry, which comes from ProgramConfig::surfel / kdtree (slam_config() joins them).
struct LoopClosureParams {
  LoopMethod method = LoopMethod::kOff;
  SlamConfig<correspondence::SurfelMap, LoopDescriptor> slam{};
};

/// The SlamConfig a run uses: the loop-closure parameters around the odometry's config, the
/// descriptor chosen by p.method, and enabled = (p.method != off).
template <class Map>
SlamConfig<Map, LoopDescriptor> slam_config(const LoopClosureParams& p,
                                            const OdometryConfig<Map>& odometry) {
  const SlamConfig<correspondence::SurfelMap, LoopDescriptor>& s = p.slam;
  SlamConfig<Map, LoopDescriptor> c;
  c.odometry = odometry;
  // Every member but the odometry (whose type depends on Map).
  c.detector = s.detector;
  c.descriptor = s.descriptor;
  c.descriptor.kind = p.method == LoopMethod::kIris ? LoopDescriptor::Kind::kIris
                                                    : LoopDescriptor::Kind::kScanContext;
  c.verification = s.verification;
  c.graph = s.graph;
  c.odometry_sigma_translation = s.odometry_sigma_translation;
  c.odometry_sigma_rotation_deg = s.odometry_sigma_rotation_deg;
  c.keyframe_voxel_size = s.keyframe_voxel_size;
  c.min_keyframes_between_loops = s.min_keyframes_between_loops;
  c.max_verifications = s.max_verifications;
  c.map_rebuild_radius = s.map_rebuild_radius;
  c.map_rebuild_translation = s.map_rebuild_translation;
  c.map_rebuild_rotation_deg = s.map_rebuild_rotation_deg;
  c.enabled = p.method != LoopMethod::kOff;
  return c;
}

/// Everything a program run needs besides paths. surfel.pipeline and kdtree.pipeline are the
/// same section of the file (the loader keeps them equal); pipeline() reads it.
struct ProgramConfig {
  OdometryConfig<correspondence::SurfelMap> surfel{};
  OdometryConfig<correspondence::KdTreePlaneMap> kdtree{};
  MapKind correspondence = MapKind::kSurfel;
  KernelKind kernel = KernelKind::kHuber;
  KernelParams kernels{};
  io::ReadOptions reader{};
  LoopClosureParams loop{};

  const PipelineConfig& pipeline() const { return surfel.pipeline; }
  /// Set the shared pipeline section (both odometry configs).
  void set_pipeline(const PipelineConfig& p) {
    surfel.pipeline = p;
    kdtree.pipeline = p;
  }
};

/// KITTI (HDL-64E, 10 Hz, scans already motion-compensated): the values of
/// examples/config/kitti.yaml.
inline ProgramConfig kitti_defaults() {
  ProgramConfig c;
  PipelineConfig p;
  p.min_range = 2.5;  // the car's own body and roof rack
  p.max_range = 100.0;
  p.voxel_size = 0.5;
  p.source_voxel_size = 1.5;
  p.deskew = false;   // KITTI odometry scans are motion-compensated already
  c.set_pipeline(p);
  c.reader.vertical_correction_deg = 0.205;  // DESIGN.md, "KITTI's vertical bias"
  return c;
}

/// Livox MID360 (0.1-40 m, ~20k points a scan, non-repetitive): fastlo::mid360_pipeline() with
/// map voxels matched to its frame voxel; the values of examples/config/mid360.yaml.
inline ProgramConfig mid360_defaults() {
  ProgramConfig c;
  PipelineConfig p = mid360_pipeline();
  p.deskew = true;
  c.set_pipeline(p);
  c.surfel.map = correspondence::mid360_surfel_map();
  c.surfel.map.voxel_size = p.voxel_size;
  c.surfel.map.max_range = p.max_range;
  c.kdtree.map.voxel_size = p.voxel_size;
  c.kdtree.map.max_range = p.max_range;
  c.reader.vertical_correction_deg = 0.0;
  return c;
}

/// Allowed interval of a number; open ends exclude the bound.
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;
};
inline Bounds positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
inline Bounds non_negative() { return {0.0, std::numeric_limits<double>::infinity()}; }
inline Bounds closed(double lo, double hi) { return {lo, hi}; }
inline Bounds any_finite() { return {}; }

/// The schema: every key, in file order. V provides section(key, body), real(key, double&,
/// Bounds), integer(key, int&, lo, hi), count(key, size_t&, lo), flag(key, bool&) and
/// choice(key, E&, table).
template <class V>
void visit_config(V& v, ProgramConfig& c) {
  v.choice("correspondence", c.correspondence, kMapNames);
  v.section("kernel", [&] {
    v.choice("type", c.kernel, kKernelNames);
    v.section("huber", [&] { v.real("delta", c.kernels.huber.delta, positive()); });
    v.section("cauchy", [&] { v.real("c", c.kernels.cauchy.c, positive()); });
    v.section("geman_mcclure", [&] { v.real("c", c.kernels.geman_mcclure.c, positive()); });
    v.section("tukey", [&] { v.real("c", c.kernels.tukey.c, positive()); });
    v.section("welsch", [&] { v.real("c", c.kernels.welsch.c, positive()); });
    v.section("pko", [&] {
      kernel::PkoConfig& k = c.kernels.pko;
      v.real("alpha_min", k.alpha_min, positive());
      v.real("alpha_max", k.alpha_max, positive());
      v.integer("num_alpha", k.num_alpha, 2, 100000);
      v.real("truncation", k.truncation, positive());
      v.count("max_samples", k.max_samples, 1);
      v.integer("histogram_bins", k.histogram_bins, 8, 1 << 20);
      v.real("histogram_cap", k.histogram_cap, positive());
      v.integer("em_cold_iterations", k.em_cold_iterations, 1, 1000000);
      v.integer("em_warm_iterations", k.em_warm_iterations, 1, 1000000);
      v.real("em_tolerance", k.em_tolerance, positive());
      v.flag("warm_start", k.warm_start);
      v.integer("search_radius", k.search_radius, 1, 100000);
      v.real("refit_spread_change", k.refit_spread_change, any_finite());
      v.count("min_residuals", k.min_residuals, 1);
      v.real("initial_threshold", k.initial_threshold, positive());
    });
  });
  v.section("reader", [&] {
    v.real("vertical_correction_deg", c.reader.vertical_correction_deg, closed(-10.0, 10.0));
    v.count("max_points", c.reader.max_points, 1);
  });
  v.section("pipeline", [&] {
    PipelineConfig& p = c.surfel.pipeline;
    v.real("min_range", p.min_range, non_negative());
    v.real("max_range", p.max_range, positive());
    v.real("voxel_size", p.voxel_size, positive());
    v.real("source_voxel_size", p.source_voxel_size, positive());
    v.choice("spread_sources", p.spread_sources, kSpreadSourcesNames);
    v.integer("max_points_per_voxel", p.max_points_per_voxel, 1, 1000000);
    v.flag("deskew", p.deskew);
    v.integer("deskew_iterations", p.deskew_iterations, 0, 100);
    v.real("deskew_tolerance", p.deskew_tolerance, positive());
    v.integer("deskew_refine_iterations", p.deskew_refine_iterations, 1, 10000);
    v.choice("time_source", p.time_source, kTimeSourceNames);
    v.flag("spinning", p.spinning);
    v.real("frame_period", p.frame_period, positive());
    v.count("reserve_map_voxels", p.reserve_map_voxels, 0);
    v.count("reserve_scan_points", p.reserve_scan_points, 0);
    v.real("keyframe_distance", p.keyframe_distance, non_negative());
    v.real("keyframe_angle_deg", p.keyframe_angle_deg, non_negative());
    v.count("min_points", p.min_points, 1);
    v.real("max_prediction_deviation", p.max_prediction_deviation, positive());
    v.real("max_prediction_deviation_rot", p.max_prediction_deviation_rot, positive());
    v.section("registration", [&] {
      RegistrationConfig& r = p.registration;
      v.integer("max_iterations", r.max_iterations, 1, 10000);
      v.integer("reweight_iterations", r.reweight_iterations, 0, 10000);
      v.real("translation_tolerance", r.translation_tolerance, non_negative());
      v.real("rotation_tolerance", r.rotation_tolerance, non_negative());
      v.real("max_correspondence_distance", r.max_correspondence_distance, positive());
      v.real("min_correspondence_distance", r.min_correspondence_distance, positive());
      v.real("gate_sigmas", r.gate_sigmas, non_negative());
      v.count("min_matches", r.min_matches, 1);
      v.real("lm_lambda", r.lm_lambda, non_negative());
      v.real("degeneracy_threshold", r.degeneracy_threshold, non_negative());
      v.flag("weight_by_quality", r.weight_by_quality);
      v.count("chunk_size", r.chunk_size, 1);
    });
  });
  v.section("surfel_map", [&] {
    correspondence::SurfelMapConfig& m = c.surfel.map;
    v.real("voxel_size", m.voxel_size, positive());
    v.integer("cell_factor", m.cell_factor, 1, 64);
    v.integer("max_points_per_voxel", m.max_points_per_voxel, 1, 1000000);
    v.integer("min_points", m.min_points, 1, 1000000);
    v.integer("min_voxels", m.min_voxels, 1, 1000000);
    v.real("min_planarity", m.min_planarity, closed(0.0, 1.0));
    v.real("max_thickness", m.max_thickness, positive());
    v.real("max_flatness", m.max_flatness, positive());
    v.real("max_range", m.max_range, positive());
    v.real("neighbor_margin", m.neighbor_margin, non_negative());
    v.real("nonplanar_weight", m.nonplanar_weight, closed(0.0, 1.0));
    v.real("accept_residual", m.accept_residual, non_negative());
    v.flag("neighborhood_fallback", m.neighborhood_fallback);
    v.real("tile_size", m.tile_size, positive());
    v.real("weak_weight", m.weak_weight, non_negative());
    v.real("weak_min_planarity", m.weak_min_planarity, closed(0.0, 1.0));
  });
  v.section("kdtree_map", [&] {
    correspondence::KdTreePlaneMapConfig& m = c.kdtree.map;
    v.real("voxel_size", m.voxel_size, positive());
    v.real("max_range", m.max_range, positive());
    v.integer("k", m.k, 3, correspondence::KdTreePlaneMap::kMaxK);
    v.real("max_neighbor_distance", m.max_neighbor_distance, positive());
    v.real("max_plane_thickness", m.max_plane_thickness, positive());
    v.real("max_flatness", m.max_flatness, positive());
    v.real("min_planarity", m.min_planarity, closed(0.0, 1.0));
    v.real("chunk_size", m.chunk_size, positive());
    v.integer("leaf_size", m.leaf_size, 1, 1 << 20);
    v.integer("rebuild_pending", m.rebuild_pending, 0, 1 << 30);
    v.flag("cache_planes", m.cache_planes);
    v.real("weak_weight", m.weak_weight, non_negative());
    v.real("weak_min_planarity", m.weak_min_planarity, closed(0.0, 1.0));
  });
  v.section("loop_closure", [&] {
    auto& s = c.loop.slam;
    v.choice("method", c.loop.method, kLoopNames);
    v.integer("min_keyframe_gap", s.detector.min_keyframe_gap, 1, 1 << 30);
    v.integer("num_candidates", s.detector.num_candidates, 1, 10000);
    v.integer("max_verifications", s.max_verifications, 1, 10000);
    v.integer("min_keyframes_between_loops", s.min_keyframes_between_loops, 0, 1 << 30);
    v.real("keyframe_voxel_size", s.keyframe_voxel_size, positive());
    v.real("odometry_sigma_translation", s.odometry_sigma_translation, positive());
    v.real("odometry_sigma_rotation_deg", s.odometry_sigma_rotation_deg, positive());
    v.section("scancontext", [&] {
      loop::ScanContext::Config& d = s.descriptor.scan_context;
      v.real("accept_distance", d.accept_distance, closed(0.0, 1.0));
      v.real("max_range", d.max_range, positive());
      v.real("sensor_height", d.sensor_height, any_finite());
    });
    v.section("iris", [&] {
      loop::LidarIris::Config& d = s.descriptor.iris;
      v.real("accept_distance", d.accept_distance, closed(0.0, 1.0));
      v.real("max_range", d.max_range, positive());
      v.real("min_z", d.min_z, any_finite());
    });
    v.section("verification", [&] {
      LoopVerificationConfig& r = s.verification;
      v.integer("neighbor_keyframes", r.neighbor_keyframes, 0, 10000);
      v.real("min_inlier_ratio", r.min_inlier_ratio, closed(0.0, 1.0));
      v.real("max_rms", r.max_rms, positive());
      v.real("max_translation", r.max_translation, positive());
    });
  });
  c.kdtree.pipeline = c.surfel.pipeline;
}

namespace detail {

inline std::string fmt_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  // Shortest text that reads back to the same double; no exponent for ordinary magnitudes.
  const double a = std::abs(v);
  const bool plain = a == 0.0 || (a >= 1e-4 && a < 1e15);
  for (int prec = 1; prec <= 17; ++prec) {
    char s[40];
    std::snprintf(s, sizeof s, "%.*g", prec, v);
    if (plain && std::strchr(s, 'e') != nullptr) continue;
    if (std::strtod(s, nullptr) == v) return s;
  }
  return buf;
}

inline std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map: return "a mapping";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Null: return "nothing";
    case YAML::NodeType::Scalar: return "'" + n.Scalar() + "'";
    default: return "an undefined value";
  }
}

inline std::string bounds_text(const Bounds& b) {
  const bool lo_inf = std::isinf(b.lo), hi_inf = std::isinf(b.hi);
  if (lo_inf && hi_inf) return "finite";
  if (hi_inf) return std::string(b.lo_open ? "> " : ">= ") + fmt_number(b.lo);
  if (lo_inf) return std::string(b.hi_open ? "< " : "<= ") + fmt_number(b.hi);
  return std::string("in ") + (b.lo_open ? "(" : "[") + fmt_number(b.lo) + ", " +
         fmt_number(b.hi) + (b.hi_open ? ")" : "]");
}

/// Reads values from a YAML tree into the config, checking every key.
class Loader {
 public:
  Loader(std::string file, const YAML::Node& root) : file_(std::move(file)) {
    stack_.push_back({root, ""});
  }

  template <class F>
  void section(const char* key, F&& body) {
    const YAML::Node n = child(key);
    if (n.IsDefined() && !n.IsNull() && !n.IsMap())
      fail(path(key), "expected a mapping of keys, got " + describe(n), n);
    stack_.push_back({n, path(key)});
    body();
    finish();
    stack_.pop_back();
  }
  void real(const char* key, double& out, const Bounds& b) {
    const YAML::Node n = scalar(key, "a number");
    if (!n.IsDefined()) return;
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(path(key), "expected a number, got " + describe(n), n);
    }
    if (!std::isfinite(v)) fail(path(key), "must be a finite number, got " + describe(n), n);
    const bool ok = (b.lo_open ? v > b.lo : v >= b.lo) && (b.hi_open ? v < b.hi : v <= b.hi);
    if (!ok) fail(path(key), "must be " + bounds_text(b) + ", got " + n.Scalar(), n);
    out = v;
  }
  void integer(const char* key, int& out, long long lo, long long hi) {
    long long v = 0;
    if (read_integer(key, lo, hi, v)) out = static_cast<int>(v);
  }
  void count(const char* key, std::size_t& out, long long lo) {
    long long v = 0;
    if (read_integer(key, lo, std::numeric_limits<long long>::max(), v))
      out = static_cast<std::size_t>(v);
  }
  void flag(const char* key, bool& out) {
    const YAML::Node n = scalar(key, "true or false");
    if (!n.IsDefined()) return;
    try {
      out = n.as<bool>();
    } catch (const YAML::Exception&) {
      fail(path(key), "expected true or false, got " + describe(n), n);
    }
  }
  template <class E, std::size_t N>
  void choice(const char* key, E& out, const std::array<Named<E>, N>& table) {
    const YAML::Node n = scalar(key, "a name");
    if (!n.IsDefined()) return;
    if (!parse_name(n.Scalar(), table, out)) {
      std::string all;
      for (const auto& e : table) all += std::string(all.empty() ? "" : ", ") + e.name;
      fail(path(key), "unknown value '" + n.Scalar() + "' (expected one of: " + all + ")", n);
    }
  }
  /// Checks the root mapping's keys (sections check theirs as they close).
  void finish() {
    const Frame& f = stack_.back();
    if (!f.node.IsDefined() || f.node.IsNull()) return;
    std::set<std::string> seen;
    for (const auto& kv : f.node) {
      if (!kv.first.IsScalar())
        fail(f.prefix.empty() ? std::string("(top level)") : f.prefix,
             "keys must be plain names, got " + describe(kv.first), kv.first);
      const std::string k = kv.first.Scalar();
      const std::string full = f.prefix.empty() ? k : f.prefix + "." + k;
      if (!seen.insert(k).second) fail(full, "duplicate key", kv.first);
      if (!f.known.count(k)) {
        std::string all;
        for (const auto& s : f.known) all += std::string(all.empty() ? "" : ", ") + s;
        fail(full, "unknown key (known here: " + all + ")", kv.first);
      }
    }
  }

 private:
  struct Frame {
    YAML::Node node;
    std::string prefix;
    std::set<std::string> known{};
  };

  std::string path(const char* key) const {
    const std::string& p = stack_.back().prefix;
    return p.empty() ? std::string(key) : p + "." + key;
  }
  /// The child node under key (undefined when absent); registers key as known.
  YAML::Node child(const char* key) {
    Frame& f = stack_.back();
    f.known.insert(key);
    if (!f.node.IsDefined() || !f.node.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node& cn = f.node;
    for (const auto& kv : cn)
      if (kv.first.IsScalar() && kv.first.Scalar() == key) return kv.second;
    return YAML::Node(YAML::NodeType::Undefined);
  }
  YAML::Node scalar(const char* key, const char* what) {
    const YAML::Node n = child(key);
    if (n.IsDefined() && !n.IsScalar())
      fail(path(key), std::string("expected ") + what + ", got " + describe(n), n);
    return n;
  }
  bool read_integer(const char* key, long long lo, long long hi, long long& v) {
    const YAML::Node n = scalar(key, "an integer");
    if (!n.IsDefined()) return false;
    try {
      v = n.as<long long>();
    } catch (const YAML::Exception&) {
      fail(path(key), "expected an integer, got " + describe(n), n);
    }
    if (v < lo || v > hi) {
      std::string range = hi == std::numeric_limits<long long>::max()
                              ? ">= " + std::to_string(lo)
                              : "in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
      fail(path(key), "must be an integer " + range + ", got " + n.Scalar(), n);
    }
    return true;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& problem,
                         const YAML::Node& at) const {
    std::string where;
    const YAML::Mark m = at.Mark();
    if (m.line >= 0) where = " (line " + std::to_string(m.line + 1) + ")";
    throw ConfigError(file_, key, problem + where);
  }

  std::string file_;
  std::vector<Frame> stack_;
};

/// Writes the config as YAML, every key, numbers in their shortest exact form.
class Dumper {
 public:
  template <class F>
  void section(const char* key, F&& body) {
    line(key, "");
    ++depth_;
    body();
    --depth_;
  }
  void real(const char* key, double& v, const Bounds&) { line(key, fmt_number(v)); }
  void integer(const char* key, int& v, long long, long long) { line(key, std::to_string(v)); }
  void count(const char* key, std::size_t& v, long long) { line(key, std::to_string(v)); }
  void flag(const char* key, bool& v) { line(key, v ? "true" : "false"); }
  template <class E, std::size_t N>
  void choice(const char* key, E& v, const std::array<Named<E>, N>& table) {
    line(key, name_of(v, table));
  }
  std::string text;

 private:
  void line(const char* key, const std::string& value) {
    text += std::string(2 * depth_, ' ') + key + ":" + (value.empty() ? "" : " " + value) + "\n";
  }
  int depth_ = 0;
};

/// Collects the dotted key of every leaf.
class KeyLister {
 public:
  template <class F>
  void section(const char* key, F&& body) {
    prefix_.push_back(key);
    body();
    prefix_.pop_back();
  }
  void real(const char* key, double&, const Bounds&) { add(key); }
  void integer(const char* key, int&, long long, long long) { add(key); }
  void count(const char* key, std::size_t&, long long) { add(key); }
  void flag(const char* key, bool&) { add(key); }
  template <class E, std::size_t N>
  void choice(const char* key, E&, const std::array<Named<E>, N>&) {
    add(key);
  }
  std::vector<std::string> keys;

 private:
  void add(const char* key) {
    std::string k;
    for (const auto& p : prefix_) k += p + ".";
    keys.push_back(k + key);
  }
  std::vector<std::string> prefix_;
};

}  // namespace detail

/// Checks between keys, and everything the library's own constructors check, so a bad config
/// fails at load time with the key named rather than later, deep in a run.
inline void validate_config(const ProgramConfig& c, const std::string& file) {
  const PipelineConfig& p = c.pipeline();
  if (!(p.max_range > p.min_range))
    throw ConfigError(file, "pipeline.max_range",
                      "must be greater than pipeline.min_range (" +
                          detail::fmt_number(p.max_range) +
                          " <= " + detail::fmt_number(p.min_range) + ")");
  if (p.registration.min_correspondence_distance > p.registration.max_correspondence_distance)
    throw ConfigError(file, "pipeline.registration.min_correspondence_distance",
                      "must not exceed pipeline.registration.max_correspondence_distance");
  if (!(c.kernels.pko.alpha_max > c.kernels.pko.alpha_min))
    throw ConfigError(file, "kernel.pko.alpha_max", "must be greater than kernel.pko.alpha_min");
  const auto& kd = c.kdtree.map;
  const double vpc = std::max(1.0, std::round(kd.chunk_size / kd.voxel_size));
  if (vpc > 65536.0)
    throw ConfigError(file, "kdtree_map.chunk_size", "must be <= 65536 * kdtree_map.voxel_size");
  if (vpc * kd.voxel_size < kd.max_neighbor_distance)
    throw ConfigError(file, "kdtree_map.chunk_size",
                      "(rounded to whole voxels) must be >= kdtree_map.max_neighbor_distance");
  const auto& lc = c.loop.slam.descriptor;
  if (!(lc.scan_context.max_range > lc.scan_context.min_range))
    throw ConfigError(file, "loop_closure.scancontext.max_range",
                      "must be greater than the descriptor's min_range (" +
                          detail::fmt_number(lc.scan_context.min_range) + " m)");
  if (!(lc.iris.max_range > lc.iris.min_range))
    throw ConfigError(file, "loop_closure.iris.max_range",
                      "must be greater than the descriptor's min_range (" +
                          detail::fmt_number(lc.iris.min_range) + " m)");
  // Anything the constructors still reject.
  try {
    correspondence::SurfelMap s(c.surfel.map);
    correspondence::KdTreePlaneMap k(c.kdtree.map);
    (void)s;
    (void)k;
  } catch (const std::exception& e) {
    throw ConfigError(file, "", e.what());
  }
}

/// Parse YAML text (name is used in messages) on top of base.
inline ProgramConfig parse_config(std::string_view text, const std::string& name,
                                  const ProgramConfig& base) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(text));
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, "",
                      "YAML syntax error at line " + std::to_string(e.mark.line + 1) +
                          ", column " + std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
  if (root.IsDefined() && !root.IsNull() && !root.IsMap())
    throw ConfigError(name, "", "the top level must be a mapping of keys, got " +
                                    detail::describe(root));
  ProgramConfig c = base;
  try {
    detail::Loader loader(name, root);
    visit_config(loader, c);
    loader.finish();
  } catch (const ConfigError&) {
    throw;
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, "", std::string("YAML error: ") + e.what());
  }
  validate_config(c, name);
  return c;
}

/// Load a config file on top of base (kitti_defaults() or mid360_defaults()).
inline ProgramConfig load_config(const std::filesystem::path& path, const ProgramConfig& base) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path.string(), "", "cannot open the config file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw ConfigError(path.string(), "", "cannot read the config file");
  return parse_config(ss.str(), path.string(), base);
}

/// The config as YAML text with every key (parse_config(dump_config(c)) == c).
inline std::string dump_config(ProgramConfig c) {
  detail::Dumper d;
  visit_config(d, c);
  return d.text;
}

/// Every leaf key, dotted ("pipeline.registration.max_iterations"), in file order.
inline std::vector<std::string> config_keys() {
  ProgramConfig c;
  detail::KeyLister l;
  visit_config(l, c);
  return l.keys;
}

}  // namespace fastlo::app
