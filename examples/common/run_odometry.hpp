// SPDX-License-Identifier: MIT
#pragma once
/// The frame loop shared by fastlo_kitti and fastlo_mid360: read a scan, process it, record the
/// pose and timings; stop after the current frame on SIGINT or when a scan fails to read.
///
/// Policies are compile-time in fastlo (Odometry<Point, Map, Kernel>), choices are run-time in
/// the programs: run<Point, Map, Kernel> is instantiated for every map x kernel pair and
/// select_run() picks one from a table, so the loop itself is written once.
///
/// The loop always drives a fastlo::Slam<Point, Map, Kernel, LoopDescriptor>: with loop closure
/// off it runs with SlamConfig::enabled = false, which is the plain odometry (no descriptors,
/// no keyframe storage, no graph; the same arithmetic as Odometry alone, so the same poses up to
/// the compiler's FMA contraction in another inlining context: bit-identical with
/// -ffp-contract=off). One Slam type per
/// map x kernel, with the descriptor (Scan Context or LiDAR Iris) chosen at run time by
/// LoopDescriptor, keeps the programs at 14 frame-loop instantiations instead of 14 odometry +
/// 28 Slam ones (docs/loop_closure.md#in-the-programs).
#include "config_yaml.hpp"
#include "loop_descriptor.hpp"

#include <fastlo/eval/plot.hpp>
#include <fastlo/io/error.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <cctype>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

namespace fastlo::app {

/// Set by the SIGINT handler; the loop finishes the current frame and stops.
inline volatile std::sig_atomic_t g_stop_requested = 0;

extern "C" inline void fastlo_app_on_sigint(int) { g_stop_requested = 1; }

/// Ctrl-C stops after the current frame (the programs then write what they have).
inline void install_sigint_handler() {
  g_stop_requested = 0;
  std::signal(SIGINT, fastlo_app_on_sigint);
}

/// One processed frame.
struct FrameRecord {
  std::size_t index = 0;
  /// Stamp in seconds given to the odometry; NaN when the source has none.
  double stamp = std::numeric_limits<double>::quiet_NaN();
  /// The odometry's own pose (Slam::odometry_trajectory()), T_world_sensor. With loop closure
  /// on, this is not the corrected pose: RunResult::optimized has those.
  SE3d pose = SE3d::Identity();
  FrameStatus status = FrameStatus::kFirstFrame;
  FrameTiming timing{};
  /// Reading the scan file (ms) and read + process (ms; the pipeline's construction before the
  /// first frame is in neither).
  double read_ms = 0.0;
  double with_io_ms = 0.0;
  std::size_t raw_points = 0;
  /// Why the frame's pose is not trusted (fastlo::explain); empty when it is.
  std::string note;
};

/// Where scans come from. read(i, out) fills out with scan i and returns its stamp (NaN for
/// none); it throws io::IoError on a bad file. prepare(first_scan, pipeline), optional, sees
/// the first scan before the odometry is built and may adjust the pipeline.
template <class Point>
struct FrameSource {
  std::vector<std::filesystem::path> files;
  std::function<double(std::size_t, std::vector<Point>&)> read;
  std::function<void(const std::vector<Point>&, PipelineConfig&)> prepare;
};

struct RunOptions {
  /// 0 = all frames.
  std::size_t max_frames = 0;
  /// Progress line on stderr (the programs turn it on only for a terminal).
  bool progress = false;
  /// Keep the map's points at the end (for --map-out).
  bool want_map = false;
};

/// Loop-closure figures of a run.
struct LoopSummary {
  /// Loop closure was on (ProgramConfig::loop.method != off).
  bool enabled = false;
  std::size_t accepted = 0;   ///< Slam::loops()
  std::size_t keyframes = 0;  ///< Slam::keyframes().size()
  /// Keyframes that verified at least one candidate, and the median of their verification
  /// time (local-map builds and ICPs; SlamKeyframeTiming::verification_ms).
  std::size_t verified_keyframes = 0;
  double verification_median_ms = 0.0;
};

struct RunResult {
  std::vector<FrameRecord> frames;
  /// With loop closure on: Slam::optimized_trajectory(), one pose per frame; else empty.
  std::vector<SE3d> optimized;
  LoopSummary loops{};
  /// The accepted loops (Slam::loop_edges()).
  std::vector<SlamLoop> loop_edges;
  /// SIGINT arrived; frames holds what was done.
  bool interrupted = false;
  /// A scan failed to read ("<path>: <problem>"); the run stopped there.
  std::string error;
  Cloud map_points;
  /// The pipeline the odometry ran with (after prepare).
  PipelineConfig pipeline{};
};

/// The kernel policy K built from the config's parameters.
template <class K>
K make_kernel(const KernelParams& k) {
  if constexpr (std::is_same_v<K, kernel::Pko>) return K(k.pko);
  else if constexpr (std::is_same_v<K, kernel::Huber>) return K(k.huber);
  else if constexpr (std::is_same_v<K, kernel::Cauchy>) return K(k.cauchy);
  else if constexpr (std::is_same_v<K, kernel::GemanMcClure>) return K(k.geman_mcclure);
  else if constexpr (std::is_same_v<K, kernel::Tukey>) return K(k.tukey);
  else if constexpr (std::is_same_v<K, kernel::Welsch>) return K(k.welsch);
  else return K();
}

namespace detail {
inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class Progress {
 public:
  Progress(bool on, std::size_t total) : on_(on), total_(total) {}
  void update(const FrameRecord& r) {
    if (!on_) return;
    const auto now = std::chrono::steady_clock::now();
    if (r.index + 1 != total_ && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    const int width = 30;
    const int fill =
        total_ ? static_cast<int>(width * static_cast<double>(r.index + 1) / total_) : width;
    std::fprintf(stderr, "\r[%.*s%*s] %zu/%zu %6.2f ms %s   ", fill,
                 "==============================", width - fill, "", r.index + 1, total_,
                 r.timing.total_ms, to_string(r.status));
    std::fflush(stderr);
  }
  ~Progress() {
    if (on_) std::fputc('\n', stderr);
  }

 private:
  bool on_;
  std::size_t total_;
  std::chrono::steady_clock::time_point last_{};
};
}  // namespace detail

inline LoopSummary loop_summary(const std::vector<SlamKeyframe>& keyframes, std::size_t loops) {
  LoopSummary s;
  s.enabled = true;
  s.accepted = loops;
  s.keyframes = keyframes.size();
  std::vector<double> ms;
  for (const SlamKeyframe& kf : keyframes)
    if (kf.timing.candidates_verified > 0) ms.push_back(kf.timing.verification_ms);
  s.verified_keyframes = ms.size();
  if (!ms.empty()) s.verification_median_ms = eval::timing_summary(ms).median_ms;
  return s;
}

/// The frame loop for one policy combination.
template <class Point, class Map, class Kernel>
RunResult run(const ProgramConfig& cfg, const FrameSource<Point>& src, const RunOptions& opt) {
  using SlamType = Slam<Point, Map, Kernel, LoopDescriptor>;
  OdometryConfig<Map> ocfg;
  if constexpr (std::is_same_v<Map, correspondence::SurfelMap>) ocfg = cfg.surfel;
  else ocfg = cfg.kdtree;

  RunResult res;
  res.loops.enabled = cfg.loop.method != LoopMethod::kOff;
  const std::size_t n =
      opt.max_frames ? std::min(opt.max_frames, src.files.size()) : src.files.size();
  res.frames.reserve(n);
  std::vector<Point> scan;
  std::unique_ptr<SlamType> slam;
  detail::Progress progress(opt.progress, n);
  for (std::size_t i = 0; i < n; ++i) {
    if (g_stop_requested) {
      res.interrupted = true;
      break;
    }
    FrameRecord rec;
    rec.index = i;
    const auto t0 = std::chrono::steady_clock::now();
    scan.clear();
    try {
      rec.stamp = src.read(i, scan);
    } catch (const io::IoError& e) {
      res.error = e.what();
      break;
    }
    rec.read_ms = detail::ms_since(t0);
    if (!slam) {
      if (src.prepare) src.prepare(scan, ocfg.pipeline);
      res.pipeline = ocfg.pipeline;
      slam = std::make_unique<SlamType>(slam_config(cfg.loop, ocfg),
                                        make_kernel<Kernel>(cfg.kernels));
    }
    // The pipeline is built before the first frame (its buffers and map tables allocated and
    // touched: ~40 ms for kitti.yaml); that is no frame's time, so with_io restarts after it.
    const auto t1 = std::chrono::steady_clock::now();
    const FrameResult fr = slam->process(scan, rec.stamp);
    rec.with_io_ms = rec.read_ms + detail::ms_since(t1);
    rec.pose = slam->odometry_trajectory().back();
    rec.status = fr.status;
    rec.timing = fr.timing;
    rec.raw_points = fr.raw_points;
    rec.note = explain(fr, ocfg.pipeline);
    res.frames.push_back(rec);
    progress.update(rec);
  }
  if (g_stop_requested && res.frames.size() < n) res.interrupted = true;
  if (slam && opt.want_map) res.map_points = slam->odometry().map().points();
  if (slam && res.loops.enabled) {
    res.optimized = slam->optimized_trajectory();
    res.loops = loop_summary(slam->keyframes(), slam->loops());
    res.loop_edges = slam->loop_edges();
  }
  return res;
}

template <class Point>
using RunFn = RunResult (*)(const ProgramConfig&, const FrameSource<Point>&, const RunOptions&);

/// The run for a map x kernel choice (2 x 7 instantiations; each serves both loop-closure
/// descriptors and loop closure off).
template <class Point>
RunFn<Point> select_run(MapKind map, KernelKind kern) {
  using correspondence::KdTreePlaneMap;
  using correspondence::SurfelMap;
  using namespace kernel;
  static constexpr RunFn<Point> kTable[2][7] = {
      {&run<Point, SurfelMap, Pko>, &run<Point, SurfelMap, Huber>, &run<Point, SurfelMap, Cauchy>,
       &run<Point, SurfelMap, GemanMcClure>, &run<Point, SurfelMap, Tukey>,
       &run<Point, SurfelMap, Welsch>, &run<Point, SurfelMap, L2>},
      {&run<Point, KdTreePlaneMap, Pko>, &run<Point, KdTreePlaneMap, Huber>,
       &run<Point, KdTreePlaneMap, Cauchy>, &run<Point, KdTreePlaneMap, GemanMcClure>,
       &run<Point, KdTreePlaneMap, Tukey>, &run<Point, KdTreePlaneMap, Welsch>,
       &run<Point, KdTreePlaneMap, L2>}};
  static_assert(kKernelNames.size() == 7 && kMapNames.size() == 2);
  return kTable[static_cast<int>(map)][static_cast<int>(kern)];
}

/// The summary lines on out:
///   frames=N median_ms=X p99_ms=Y fps=Z        (preprocess + register + map update per frame)
///   with_io: median_ms=X p99_ms=Y fps=Z        (the same plus reading the scan file and, with
///                                               loop closure on, its work in Slam::process;
///                                               not the pipeline's construction)
///   status: first_frame=.. tracked=.. degenerate=.. prediction_only=.. too_few_points=..
///           recovered=.. unreliable=..
/// and, only with loop closure on (nothing is printed for it when off):
///   loops: accepted=N keyframes=K verified=V verify_median_ms=X
/// (V keyframes verified at least one candidate; X is the median of their verification time).
/// fps is the throughput, frames / total time.
inline void print_summary(std::FILE* out, const std::vector<FrameRecord>& frames,
                          const LoopSummary& loops = {}) {
  std::vector<double> total, io;
  for (const FrameRecord& f : frames) {
    total.push_back(f.timing.total_ms);
    io.push_back(f.with_io_ms);
  }
  auto fps = [](const std::vector<double>& v) {
    double s = 0.0;
    for (double x : v) s += x;
    return s > 0.0 ? 1000.0 * static_cast<double>(v.size()) / s : 0.0;
  };
  const eval::TimingSummary a = eval::timing_summary(total), b = eval::timing_summary(io);
  std::fprintf(out, "frames=%zu median_ms=%.3f p99_ms=%.3f fps=%.1f\n", frames.size(),
               frames.empty() ? 0.0 : a.median_ms, frames.empty() ? 0.0 : a.p99_ms, fps(total));
  std::fprintf(out, "with_io: median_ms=%.3f p99_ms=%.3f fps=%.1f\n",
               frames.empty() ? 0.0 : b.median_ms, frames.empty() ? 0.0 : b.p99_ms, fps(io));
  std::size_t count[kFrameStatusCount] = {};
  for (const FrameRecord& f : frames) ++count[static_cast<int>(f.status)];
  std::fprintf(out, "status:");
  for (int s = 0; s < kFrameStatusCount; ++s)
    std::fprintf(out, " %s=%zu", to_string(static_cast<FrameStatus>(s)), count[s]);
  std::fprintf(out, "\n");
  if (loops.enabled)
    std::fprintf(out, "loops: accepted=%zu keyframes=%zu verified=%zu verify_median_ms=%.3f\n",
                 loops.accepted, loops.keyframes, loops.verified_keyframes,
                 loops.verification_median_ms);
}

/// One line on stderr for each frame whose pose is not trusted ("<prog>: frame 12 (file):
/// <status>: <why>"), the first `max_lines` of them, then how many more there were.
inline void print_frame_notes(const char* prog, const RunResult& r,
                              const std::vector<std::filesystem::path>& files,
                              std::size_t max_lines = 5) {
  std::size_t shown = 0, more = 0;
  for (const FrameRecord& f : r.frames) {
    if (f.note.empty()) continue;
    if (shown == max_lines) {
      ++more;
      continue;
    }
    const std::string name = f.index < files.size() ? files[f.index].filename().string() : "";
    std::fprintf(stderr, "%s: frame %zu (%s): %s: %s\n", prog, f.index, name.c_str(),
                 to_string(f.status), f.note.c_str());
    ++shown;
  }
  if (more)
    std::fprintf(stderr, "%s: ... and %zu more frames not trusted (counts in the status line)\n",
                 prog, more);
}

/// Whether no frame after the first is a trusted registration (a run of two frames or more).
inline bool nothing_registered(const RunResult& r) {
  if (r.frames.size() < 2) return false;
  for (std::size_t i = 1; i < r.frames.size(); ++i)
    if (trusted(r.frames[i].status)) return false;
  return true;
}

/// The exit status a program gives after writing what the run produced: 1 with the read error
/// on stderr ("<prog>: <path>: <problem>"), 130 after Ctrl-C, 1 when no frame after the first
/// was registered (its poses are predictions, not measurements), else 0.
inline int exit_status(const char* prog, const RunResult& r) {
  if (!r.error.empty()) {
    std::fprintf(stderr, "%s: %s\n", prog, r.error.c_str());
    return 1;
  }
  if (r.interrupted) {
    std::fprintf(stderr, "%s: interrupted after %zu frames\n", prog, r.frames.size());
    return 130;
  }
  if (nothing_registered(r)) {
    std::fprintf(stderr,
                 "%s: no frame after the first was registered to the map: the %zu poses "
                 "written are predictions, not measurements\n",
                 prog, r.frames.size());
    return 1;
  }
  return 0;
}

/// Write text to path; io::IoError naming the path on failure.
inline void write_text_file(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw io::IoError(path, "cannot write the file");
}

/// Files in dir whose extension (lower-cased) is one of exts, sorted by name.
inline std::vector<std::filesystem::path> list_files(const std::filesystem::path& dir,
                                                     const std::vector<std::string>& exts) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    std::string ext = it->path().extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (std::find(exts.begin(), exts.end(), ext) != exts.end()) out.push_back(it->path());
  }
  if (ec) throw io::IoError(dir, "cannot list the directory: " + ec.message());
  std::sort(out.begin(), out.end(),
            [](const auto& a, const auto& b) { return a.filename() < b.filename(); });
  return out;
}

}  // namespace fastlo::app
