// SPDX-License-Identifier: MIT
// The example programs' YAML loader (examples/common/config_yaml.hpp): every key lands in its
// struct member, the shipped files document every key and equal the built-in defaults, and bad
// input is an error that names the file and the key.
#include <catch2/catch.hpp>

#ifdef FASTLO_NO_YAML_CPP
TEST_CASE("config_yaml needs yaml-cpp", "[config]") {
  WARN("SKIPPED: yaml-cpp was not found at configure time");
}
#else

#include "config_yaml.hpp"
#include "test_data.hpp"

#include <fstream>
#include <set>
#include <sstream>
#include <string>

using namespace fastlo;
using app::ConfigError;
using app::ProgramConfig;

namespace {

/// Every key, each set to a value that differs from its default (and from its neighbours').
const char* const kAllKeys = R"(
correspondence: kdtree
kernel:
  type: geman-mcclure
  huber: {delta: 0.11}
  cauchy: {c: 0.12}
  geman_mcclure: {c: 0.13}
  tukey: {c: 0.14}
  welsch: {c: 0.15}
  pko:
    alpha_min: 0.2
    alpha_max: 9
    num_alpha: 50
    truncation: 8
    max_samples: 4000
    histogram_bins: 64
    histogram_cap: 32
    em_cold_iterations: 150
    em_warm_iterations: 4
    em_tolerance: 0.002
    warm_start: false
    search_radius: 5
    refit_spread_change: -1
    min_residuals: 12
    initial_threshold: 0.3
reader:
  vertical_correction_deg: -0.5
  max_points: 123456
pipeline:
  min_range: 1.25
  max_range: 80
  voxel_size: 0.4
  source_voxel_size: 1.2
  spread_sources: on
  max_points_per_voxel: 11
  deskew: false
  deskew_iterations: 7
  deskew_tolerance: 0.0125
  deskew_refine_iterations: 5
  time_source: azimuth
  spinning: false
  frame_period: 0.05
  reserve_map_voxels: 4096
  reserve_scan_points: 2048
  keyframe_distance: 0.7
  keyframe_angle_deg: 3.5
  min_points: 77
  max_prediction_deviation: 2.5
  max_prediction_deviation_rot: 0.25
  registration:
    max_iterations: 9
    reweight_iterations: 4
    translation_tolerance: 0.0002
    rotation_tolerance: 0.0003
    max_correspondence_distance: 0.9
    min_correspondence_distance: 0.08
    gate_sigmas: 2.5
    min_matches: 40
    lm_lambda: 0.01
    degeneracy_threshold: 0.004
    weight_by_quality: false
    chunk_size: 256
surfel_map:
  voxel_size: 0.45
  cell_factor: 2
  max_points_per_voxel: 15
  min_points: 7
  min_voxels: 4
  min_planarity: 0.3
  max_thickness: 0.07
  max_flatness: 0.12
  max_range: 90
  neighbor_margin: 0.2
  nonplanar_weight: 0.4
  accept_residual: 0.04
  neighborhood_fallback: false
  tile_size: 20
  weak_weight: 0.5
  weak_min_planarity: 0.2
kdtree_map:
  voxel_size: 0.35
  max_range: 70
  k: 7
  max_neighbor_distance: 1.5
  max_plane_thickness: 0.15
  max_flatness: 0.25
  min_planarity: 0.05
  chunk_size: 12
  leaf_size: 10
  rebuild_pending: 40
  cache_planes: false
  weak_weight: 0
  weak_min_planarity: 0.3
loop_closure:
  method: iris
  min_keyframe_gap: 40
  num_candidates: 6
  max_verifications: 2
  min_keyframes_between_loops: 7
  keyframe_voxel_size: 0.6
  odometry_sigma_translation: 0.04
  odometry_sigma_rotation_deg: 0.25
  scancontext:
    accept_distance: 0.31
    max_range: 60
    sensor_height: 1.5
  iris:
    accept_distance: 0.27
    max_range: 50
    min_z: -1.2
  verification:
    neighbor_keyframes: 4
    min_inlier_ratio: 0.55
    max_rms: 0.08
    max_translation: 7
)";

/// The error a parse of text (on the KITTI defaults) throws; fails the test when none.
ConfigError error_of(const std::string& text) {
  try {
    app::parse_config(text, "test.yaml", app::kitti_defaults());
  } catch (const ConfigError& e) {
    return e;
  }
  FAIL("no ConfigError for:\n" << text);
  return ConfigError("", "", "");
}

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Dotted leaf keys of a YAML tree.
void leaf_keys(const YAML::Node& n, const std::string& prefix, std::vector<std::string>& out) {
  for (const auto& kv : n) {
    const std::string k = prefix.empty() ? kv.first.Scalar() : prefix + "." + kv.first.Scalar();
    if (kv.second.IsMap()) leaf_keys(kv.second, k, out);
    else out.push_back(k);
  }
}

}  // namespace

TEST_CASE("config: every key round-trips into its struct member", "[config]") {
  const ProgramConfig c = app::parse_config(kAllKeys, "all.yaml", ProgramConfig{});
  CHECK(c.correspondence == app::MapKind::kKdTree);
  CHECK(c.kernel == app::KernelKind::kGemanMcClure);
  const app::KernelParams& k = c.kernels;
  CHECK(k.huber.delta == 0.11);
  CHECK(k.cauchy.c == 0.12);
  CHECK(k.geman_mcclure.c == 0.13);
  CHECK(k.tukey.c == 0.14);
  CHECK(k.welsch.c == 0.15);
  CHECK(k.pko.alpha_min == 0.2);
  CHECK(k.pko.alpha_max == 9.0);
  CHECK(k.pko.num_alpha == 50);
  CHECK(k.pko.truncation == 8.0);
  CHECK(k.pko.max_samples == 4000u);
  CHECK(k.pko.histogram_bins == 64);
  CHECK(k.pko.histogram_cap == 32.0);
  CHECK(k.pko.em_cold_iterations == 150);
  CHECK(k.pko.em_warm_iterations == 4);
  CHECK(k.pko.em_tolerance == 0.002);
  CHECK(k.pko.warm_start == false);
  CHECK(k.pko.search_radius == 5);
  CHECK(k.pko.refit_spread_change == -1.0);
  CHECK(k.pko.min_residuals == 12u);
  CHECK(k.pko.initial_threshold == 0.3);
  CHECK(c.reader.vertical_correction_deg == -0.5);
  CHECK(c.reader.max_points == 123456u);
  for (const PipelineConfig* p : {&c.surfel.pipeline, &c.kdtree.pipeline}) {
    CHECK(p->min_range == 1.25);
    CHECK(p->max_range == 80.0);
    CHECK(p->voxel_size == 0.4);
    CHECK(p->source_voxel_size == 1.2);
    CHECK(p->spread_sources == SpreadSources::kOn);
    CHECK(p->max_points_per_voxel == 11);
    CHECK(p->deskew == false);
    CHECK(p->deskew_iterations == 7);
    CHECK(p->deskew_tolerance == 0.0125);
    CHECK(p->deskew_refine_iterations == 5);
    CHECK(p->time_source == TimeSource::kAzimuth);
    CHECK(p->spinning == false);
    CHECK(p->frame_period == 0.05);
    CHECK(p->reserve_map_voxels == 4096u);
    CHECK(p->reserve_scan_points == 2048u);
    CHECK(p->keyframe_distance == 0.7);
    CHECK(p->keyframe_angle_deg == 3.5);
    CHECK(p->min_points == 77u);
    CHECK(p->max_prediction_deviation == 2.5);
    CHECK(p->max_prediction_deviation_rot == 0.25);
    const RegistrationConfig& r = p->registration;
    CHECK(r.max_iterations == 9);
    CHECK(r.reweight_iterations == 4);
    CHECK(r.translation_tolerance == 0.0002);
    CHECK(r.rotation_tolerance == 0.0003);
    CHECK(r.max_correspondence_distance == 0.9);
    CHECK(r.min_correspondence_distance == 0.08);
    CHECK(r.gate_sigmas == 2.5);
    CHECK(r.min_matches == 40u);
    CHECK(r.lm_lambda == 0.01);
    CHECK(r.degeneracy_threshold == 0.004);
    CHECK(r.weight_by_quality == false);
    CHECK(r.chunk_size == 256u);
  }
  const auto& s = c.surfel.map;
  CHECK(s.voxel_size == 0.45);
  CHECK(s.cell_factor == 2);
  CHECK(s.max_points_per_voxel == 15);
  CHECK(s.min_points == 7);
  CHECK(s.min_voxels == 4);
  CHECK(s.min_planarity == 0.3);
  CHECK(s.max_thickness == 0.07);
  CHECK(s.max_flatness == 0.12);
  CHECK(s.max_range == 90.0);
  CHECK(s.neighbor_margin == 0.2);
  CHECK(s.nonplanar_weight == 0.4);
  CHECK(s.accept_residual == 0.04);
  CHECK(s.neighborhood_fallback == false);
  CHECK(s.tile_size == 20.0);
  CHECK(s.weak_weight == 0.5);
  CHECK(s.weak_min_planarity == 0.2);
  const auto& d = c.kdtree.map;
  CHECK(d.voxel_size == 0.35);
  CHECK(d.max_range == 70.0);
  CHECK(d.k == 7);
  CHECK(d.max_neighbor_distance == 1.5);
  CHECK(d.max_plane_thickness == 0.15);
  CHECK(d.max_flatness == 0.25);
  CHECK(d.min_planarity == 0.05);
  CHECK(d.chunk_size == 12.0);
  CHECK(d.leaf_size == 10);
  CHECK(d.weak_weight == 0.0);
  CHECK(d.weak_min_planarity == 0.3);
  CHECK(d.rebuild_pending == 40);
  CHECK(d.cache_planes == false);
  const app::LoopClosureParams& l = c.loop;
  CHECK(l.method == app::LoopMethod::kIris);
  CHECK(l.slam.detector.min_keyframe_gap == 40);
  CHECK(l.slam.detector.num_candidates == 6);
  CHECK(l.slam.max_verifications == 2);
  CHECK(l.slam.min_keyframes_between_loops == 7);
  CHECK(l.slam.keyframe_voxel_size == 0.6);
  CHECK(l.slam.odometry_sigma_translation == 0.04);
  CHECK(l.slam.odometry_sigma_rotation_deg == 0.25);
  CHECK(l.slam.descriptor.scan_context.accept_distance == 0.31);
  CHECK(l.slam.descriptor.scan_context.max_range == 60.0);
  CHECK(l.slam.descriptor.scan_context.sensor_height == 1.5);
  CHECK(l.slam.descriptor.iris.accept_distance == 0.27);
  CHECK(l.slam.descriptor.iris.max_range == 50.0);
  CHECK(l.slam.descriptor.iris.min_z == -1.2);
  CHECK(l.slam.verification.neighbor_keyframes == 4);
  CHECK(l.slam.verification.min_inlier_ratio == 0.55);
  CHECK(l.slam.verification.max_rms == 0.08);
  CHECK(l.slam.verification.max_translation == 7.0);
  // slam_config() carries them into the SlamConfig a run uses, with the chosen descriptor.
  const SlamConfig<correspondence::KdTreePlaneMap, app::LoopDescriptor> sc =
      app::slam_config(l, c.kdtree);
  CHECK(sc.enabled);
  CHECK(sc.odometry.map.k == 7);
  CHECK(sc.descriptor.kind == app::LoopDescriptor::Kind::kIris);
  CHECK(app::LoopDescriptor(sc.descriptor).config().accept_distance == 0.27);
  CHECK(sc.detector.min_keyframe_gap == 40);
  CHECK(sc.detector.num_candidates == 6);
  CHECK(sc.max_verifications == 2);
  CHECK(sc.min_keyframes_between_loops == 7);
  CHECK(sc.keyframe_voxel_size == 0.6);
  CHECK(sc.odometry_sigma_translation == 0.04);
  CHECK(sc.odometry_sigma_rotation_deg == 0.25);
  CHECK(sc.verification.max_rms == 0.08);
  app::LoopClosureParams sc_params = l;
  sc_params.method = app::LoopMethod::kScanContext;
  const auto sc2 = app::slam_config(sc_params, c.surfel);
  CHECK(sc2.descriptor.kind == app::LoopDescriptor::Kind::kScanContext);
  CHECK(app::LoopDescriptor(sc2.descriptor).config().accept_distance == 0.31);
  sc_params.method = app::LoopMethod::kOff;
  CHECK_FALSE(app::slam_config(sc_params, c.surfel).enabled);

  // The text above sets every key the schema has, so this checks the test too.
  std::vector<std::string> keys;
  leaf_keys(YAML::Load(kAllKeys), "", keys);
  CHECK(keys == app::config_keys());
  CHECK(app::config_keys().size() == 103u);
}

TEST_CASE("config: dump_config and parse_config are inverse", "[config]") {
  const ProgramConfig c = app::parse_config(kAllKeys, "all.yaml", ProgramConfig{});
  const std::string text = app::dump_config(c);
  const ProgramConfig back = app::parse_config(text, "dump.yaml", app::mid360_defaults());
  CHECK(app::dump_config(back) == text);
  CHECK(back.kernels.pko.em_tolerance == 0.002);
  CHECK(back.pipeline().registration.translation_tolerance == 0.0002);
  // Shortest exact number text: 0.1 is written "0.1", not 0.10000000000000001.
  CHECK(text.find("frame_period: 0.05\n") != std::string::npos);
  // Keys left out keep the base's values.
  const ProgramConfig partial =
      app::parse_config("pipeline:\n  voxel_size: 0.3\n", "p.yaml", app::mid360_defaults());
  ProgramConfig expect = app::mid360_defaults();
  PipelineConfig p = expect.pipeline();
  p.voxel_size = 0.3;
  expect.set_pipeline(p);
  CHECK(app::dump_config(partial) == app::dump_config(expect));
  CHECK(app::dump_config(app::parse_config("", "empty.yaml", app::kitti_defaults())) ==
        app::dump_config(app::kitti_defaults()));
}

TEST_CASE("config: the shipped YAML files document every key and equal the defaults",
          "[config]") {
  const std::filesystem::path dir = std::filesystem::path(FASTLO_SOURCE_DIR) / "examples/config";
  struct Case {
    const char* file;
    ProgramConfig defaults;
  };
  for (const Case& c : {Case{"kitti.yaml", app::kitti_defaults()},
                        Case{"mid360.yaml", app::mid360_defaults()}}) {
    INFO(c.file);
    const std::filesystem::path path = dir / c.file;
    REQUIRE(std::filesystem::exists(path));
    // Loaded over the plain library defaults, the file gives the program's built-in defaults.
    const ProgramConfig loaded = app::load_config(path, ProgramConfig{});
    CHECK(app::dump_config(loaded) == app::dump_config(c.defaults));
    std::vector<std::string> keys;
    leaf_keys(YAML::LoadFile(path.string()), "", keys);
    CHECK(keys == app::config_keys());
    // Every key carries a comment: on its line, or on the line before it.
    std::istringstream lines(slurp(path));
    std::string line, prev;
    int documented = 0, total = 0;
    while (std::getline(lines, line)) {
      const auto colon = line.find(':');
      const auto first = line.find_first_not_of(' ');
      const bool key_line = colon != std::string::npos && first != std::string::npos &&
                            line[first] != '#' && colon + 1 < line.size() &&
                            line.find_first_not_of(' ', colon + 1) != std::string::npos &&
                            line[line.find_first_not_of(' ', colon + 1)] != '#';
      if (key_line) {
        ++total;
        const auto pf = prev.find_first_not_of(' ');
        if (line.find('#') != std::string::npos || (pf != std::string::npos && prev[pf] == '#'))
          ++documented;
        else
          WARN("undocumented: " << line);
      }
      prev = line;
    }
    CHECK(total == static_cast<int>(app::config_keys().size()));
    CHECK(documented == total);
  }
}

TEST_CASE("config: unknown keys are errors that name the key and the file", "[config]") {
  ConfigError e = error_of("pipeline:\n  voxel_sise: 0.5\n");
  CHECK(e.file() == "test.yaml");
  CHECK(e.key() == "pipeline.voxel_sise");
  CHECK_THAT(e.what(), Catch::StartsWith("test.yaml: pipeline.voxel_sise: unknown key"));
  CHECK_THAT(e.what(), Catch::Contains("line 2"));
  CHECK_THAT(e.what(), Catch::Contains("voxel_size"));  // lists the known keys
  CHECK(error_of("frobnicate: 1\n").key() == "frobnicate");
  CHECK(error_of("pipeline:\n  registration:\n    max_iter: 3\n").key() ==
        "pipeline.registration.max_iter");
  CHECK(error_of("kernel:\n  pko:\n    alpha: 3\n").key() == "kernel.pko.alpha");
  CHECK(error_of("loop_closure:\n  mehtod: iris\n").key() == "loop_closure.mehtod");
  CHECK(error_of("loop_closure:\n  iris:\n    accept: 0.2\n").key() ==
        "loop_closure.iris.accept");
  e = error_of("pipeline:\n  voxel_size: 0.5\n  voxel_size: 0.6\n");
  CHECK(e.key() == "pipeline.voxel_size");
  CHECK_THAT(e.what(), Catch::Contains("duplicate key"));
}

TEST_CASE("config: wrong types are errors that name the key", "[config]") {
  struct Case {
    const char* text;
    const char* key;
    const char* problem;
  };
  for (const Case& c : {
           Case{"pipeline:\n  voxel_size: abc\n", "pipeline.voxel_size", "expected a number"},
           Case{"pipeline:\n  voxel_size: [1, 2]\n", "pipeline.voxel_size", "expected a number"},
           Case{"pipeline:\n  deskew: maybe\n", "pipeline.deskew", "expected true or false"},
           Case{"pipeline:\n  deskew_iterations: -1\n", "pipeline.deskew_iterations",
                "must be an integer in [0, 100]"},
           Case{"pipeline:\n  deskew_tolerance: 0\n", "pipeline.deskew_tolerance", "must be > 0"},
           Case{"pipeline:\n  max_points_per_voxel: 1.5\n", "pipeline.max_points_per_voxel",
                "expected an integer"},
           Case{"pipeline:\n  min_points: -3\n", "pipeline.min_points", "must be an integer >= 1"},
           Case{"pipeline:\n  time_source: gps\n", "pipeline.time_source", "unknown value 'gps'"},
           Case{"correspondence: octree\n", "correspondence", "expected one of: surfel, kdtree"},
           Case{"kernel:\n  type: bisquare\n", "kernel.type", "unknown value"},
           Case{"kernel: huber\n", "kernel", "expected a mapping"},
           Case{"pipeline:\n  registration: 5\n", "pipeline.registration", "expected a mapping"},
           Case{"pipeline:\n  frame_period: .nan\n", "pipeline.frame_period", "finite"},
           Case{"reader:\n  max_points: 1e9\n", "reader.max_points", "expected an integer"},
           Case{"loop_closure:\n  method: on\n", "loop_closure.method",
                "expected one of: off, scancontext, iris"},
           Case{"loop_closure: iris\n", "loop_closure", "expected a mapping"},
           Case{"loop_closure:\n  num_candidates: 2.5\n", "loop_closure.num_candidates",
                "expected an integer"},
       }) {
    INFO(c.text);
    const ConfigError e = error_of(c.text);
    CHECK(e.key() == c.key);
    CHECK_THAT(e.what(), Catch::StartsWith(std::string("test.yaml: ") + c.key + ": "));
    CHECK_THAT(e.what(), Catch::Contains(c.problem));
  }
}

TEST_CASE("config: bad values are errors that name the key", "[config]") {
  struct Case {
    const char* text;
    const char* key;
    const char* problem;
  };
  for (const Case& c : {
           Case{"pipeline:\n  voxel_size: -0.5\n", "pipeline.voxel_size", "must be > 0, got -0.5"},
           Case{"pipeline:\n  voxel_size: 0\n", "pipeline.voxel_size", "must be > 0"},
           Case{"pipeline:\n  min_range: -1\n", "pipeline.min_range", "must be >= 0"},
           Case{"pipeline:\n  min_range: 50\n  max_range: 40\n", "pipeline.max_range",
                "greater than pipeline.min_range"},
           Case{"pipeline:\n  min_range: 40\n  max_range: 40\n", "pipeline.max_range",
                "greater than pipeline.min_range"},
           Case{"surfel_map:\n  min_planarity: 1.5\n", "surfel_map.min_planarity",
                "must be in [0, 1]"},
           Case{"kdtree_map:\n  k: 2\n", "kdtree_map.k", "in [3, 32]"},
           Case{"kdtree_map:\n  chunk_size: 0.5\n", "kdtree_map.chunk_size",
                "max_neighbor_distance"},
           Case{"kernel:\n  pko:\n    alpha_min: 5\n    alpha_max: 2\n", "kernel.pko.alpha_max",
                "greater than kernel.pko.alpha_min"},
           Case{"kernel:\n  huber:\n    delta: 0\n", "kernel.huber.delta", "must be > 0"},
           Case{"pipeline:\n  registration:\n    min_correspondence_distance: 2\n",
                "pipeline.registration.min_correspondence_distance", "must not exceed"},
           Case{"reader:\n  vertical_correction_deg: 45\n", "reader.vertical_correction_deg",
                "in [-10, 10]"},
           Case{"loop_closure:\n  min_keyframe_gap: 0\n", "loop_closure.min_keyframe_gap",
                "must be an integer in [1, "},
           Case{"loop_closure:\n  scancontext:\n    accept_distance: 1.5\n",
                "loop_closure.scancontext.accept_distance", "must be in [0, 1]"},
           Case{"loop_closure:\n  verification:\n    max_rms: 0\n",
                "loop_closure.verification.max_rms", "must be > 0"},
           Case{"loop_closure:\n  iris:\n    max_range: 0.5\n", "loop_closure.iris.max_range",
                "greater than the descriptor's min_range (1 m)"},
       }) {
    INFO(c.text);
    const ConfigError e = error_of(c.text);
    CHECK(e.key() == c.key);
    CHECK_THAT(e.what(), Catch::StartsWith(std::string("test.yaml: ") + c.key + ": "));
    CHECK_THAT(e.what(), Catch::Contains(c.problem));
  }
}

TEST_CASE("config: syntax errors and unreadable files name the file", "[config]") {
  ConfigError e = error_of("pipeline:\n  voxel_size: [0.5\n");
  CHECK(e.key().empty());
  CHECK_THAT(e.what(), Catch::StartsWith("test.yaml: YAML syntax error at line"));
  e = error_of("- 1\n- 2\n");
  CHECK_THAT(e.what(), Catch::StartsWith("test.yaml: the top level must be a mapping"));
  const auto dir = fastlo_test::tmp_dir("config_yaml");
  const auto missing = dir / "nope.yaml";
  try {
    app::load_config(missing, app::kitti_defaults());
    FAIL("no error for a missing file");
  } catch (const ConfigError& err) {
    CHECK(err.file() == missing.string());
    CHECK_THAT(err.what(), Catch::StartsWith(missing.string() + ": cannot open"));
  }
  // load_config names the file in errors inside it.
  const auto bad = dir / "bad.yaml";
  std::ofstream(bad) << "pipeline:\n  voxel_size: -1\n";
  try {
    app::load_config(bad, app::kitti_defaults());
    FAIL("no error for a bad value");
  } catch (const ConfigError& err) {
    CHECK_THAT(err.what(), Catch::StartsWith(bad.string() + ": pipeline.voxel_size: must be > 0"));
  }
}

#endif
