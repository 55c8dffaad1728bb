// SPDX-License-Identifier: MIT
/// fastlo_simulate: render a synthetic LiDAR drive (or walk) through a procedural world, with
/// ground truth.
///
///   fastlo_simulate --out DIR [--sensor hdl64|mid360] [--frames N] [--seed S]
///                   [--world city|highway|campus]
///                   [--trajectory loop|straight|zigzag|highway|walk] [--speed m/s] [--noise m]
///                   [--dropout p] [--distortion on|off] [--threads N]
///
/// Each world has its own paths (sim::make_scenario): the city its streets (loop, the default,
/// straight, zigzag), the highway its road (highway, in the middle or outer lane, default speed
/// 25 m/s), the campus a hand-held walk once around its route that ends where it started at the
/// last scan (walk, 1.35 m/s by default); other combinations are rejected.
///
/// hdl64 writes the KITTI layout: DIR/velodyne/NNNNNN.bin (float32 x y z reflectance),
/// DIR/calib.txt (KITTI sequence 00's P0-P3 and Tr), DIR/times.txt, DIR/poses.txt (ground
/// truth in the cam0 frame, Tr T Tr^-1, like KITTI's) and DIR/poses_lidar.txt (T_world_lidar).
/// mid360 writes DIR/scans/NNNNNN.ply (binary little-endian: float x y z intensity, double
/// timestamp = absolute point time in seconds), DIR/groundtruth.tum, DIR/times.txt and
/// DIR/poses_lidar.txt. The world frame of all poses is the first scan's sensor frame (pose 0 =
/// identity); scan k starts at t = 0.1 k s (times.txt and the TUM stamps), and its pose is the
/// sensor's at the middle of the sweep with --distortion on (the odometry's reference time, as
/// in KITTI), at its start with --distortion off. The output is identical for any --threads.
#include <simulator.hpp>

#include <fastlo/io/kitti.hpp>
#include <fastlo/io/ply.hpp>
#include <fastlo/io/trajectory.hpp>

#include <CLI/CLI.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using namespace fastlo;

namespace {

constexpr const char* kCalib =
    "P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 "
    "0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 "
    "0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00\n"
    "P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 "
    "0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 "
    "0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00\n"
    "P2: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 4.538225000000e+01 "
    "0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 -1.130887000000e-01 "
    "0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 3.779761000000e-03\n"
    "P3: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.372877000000e+02 "
    "0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 2.369057000000e+00 "
    "0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 4.915215000000e-03\n"
    "Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 "
    "-7.210626507497e-03 8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 "
    "9.999738645903e-01 4.859485810390e-04 -7.206933692422e-03 -2.921968648686e-01\n";

std::string frame_name(std::size_t k, const char* ext) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06zu%s", k, ext);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Render a synthetic LiDAR drive through a procedural world, with ground truth."};
  std::string out, sensor = "hdl64", world_kind = "city", kind, distortion = "on";
  std::size_t frames = 500;
  std::uint64_t seed = 1;
  double speed = 0.0, noise = -1.0, dropout = 0.02;
  unsigned threads = 1;
  app.add_option("--out", out, "output directory")->required();
  app.add_option("--sensor", sensor, "hdl64 (KITTI layout) or mid360 (PLY)")
      ->check(CLI::IsMember({"hdl64", "mid360"}));
  app.add_option("--frames", frames, "number of scans (10 Hz)")->check(CLI::Range(1, 1000000));
  app.add_option("--seed", seed, "world and noise seed");
  app.add_option("--world", world_kind,
                 "city (streets and blocks), highway (long straights and wide curves, rails, "
                 "gantries, overpasses) or campus (low buildings, trees, walkways; for mid360)")
      ->check(CLI::IsMember({"city", "highway", "campus"}));
  app.add_option("--trajectory", kind,
                 "city: loop (default), straight or zigzag; highway: highway (the road, "
                 "default); campus: walk (hand-held, once around, default); other "
                 "combinations are rejected")
      ->check(CLI::IsMember({"loop", "straight", "zigzag", "highway", "walk"}));
  app.add_option("--speed", speed,
                 "mean speed, m/s (default 8 city, 25 highway, 1.35 walk; a walk 0.5-2.5, "
                 "its speed fitted by a few % to end at home)")
      ->check(CLI::Range(0.1, 50.0));
  app.add_option("--noise", noise, "range noise sigma, m (default 0.01 hdl64, 0.02 mid360)");
  app.add_option("--dropout", dropout, "probability of losing a return")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--distortion", distortion, "motion distortion on|off")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--threads", threads, "worker threads (output does not depend on it)")
      ->check(CLI::Range(1, 256));
  CLI11_PARSE(app, argc, argv);

  const auto t_begin = std::chrono::steady_clock::now();
  const bool hdl = sensor == "hdl64";
  const double period = 0.1;
  try {
    sim::ScenarioOptions so;
    so.world = world_kind;
    so.trajectory = kind;
    so.speed = speed;
    so.frames = frames;
    so.period = period;
    so.seed = seed;
    const sim::Scenario scenario = sim::make_scenario(so);
    const sim::World& world = scenario.world;
    const sim::Trajectory& traj = scenario.trajectory;

    sim::SpinningConfig spin;
    sim::LivoxConfig livox;
    spin.noise_sigma = noise >= 0.0 ? noise : spin.noise_sigma;
    livox.noise_sigma = noise >= 0.0 ? noise : livox.noise_sigma;
    spin.dropout = livox.dropout = dropout;
    spin.distortion = livox.distortion = distortion == "on";
    const std::uint64_t noise_seed = sim::mix64(seed + 0x51u);

    const fs::path dir(out);
    fs::create_directories(dir / (hdl ? "velodyne" : "scans"));
    std::vector<std::size_t> counts(frames, 0);
    std::atomic<std::size_t> next{0};
    std::exception_ptr error;
    std::mutex error_mutex;
    const auto work = [&] {
      for (std::size_t k = next++; k < frames; k = next++) {
        try {
          const double t = period * static_cast<double>(k);
          if (hdl) {
            const auto pts = sim::render_spinning(world, traj, t, spin, noise_seed, k);
            io::write_kitti_bin(dir / "velodyne" / frame_name(k, ".bin"), pts);
            counts[k] = pts.size();
          } else {
            auto pts = sim::render_livox(world, traj, t, livox, noise_seed, k);
            for (auto& p : pts) p.time += t;  // absolute time stamps in the PLY
            io::write_ply(dir / "scans" / frame_name(k, ".ply"), pts, true);
            counts[k] = pts.size();
          }
        } catch (...) {
          std::lock_guard<std::mutex> lock(error_mutex);
          if (!error) error = std::current_exception();
          next = frames;
        }
      }
    };
    std::vector<std::thread> pool;
    for (unsigned i = 1; i < threads; ++i) pool.emplace_back(work);
    work();
    for (auto& th : pool) th.join();
    if (error) std::rethrow_exception(error);

    // Ground truth, world = first scan's sensor frame, at the time the odometry's poses refer
    // to: the middle of a distorted sweep (its deskew reference), the start of an undistorted
    // one (simulator.hpp).
    const double pose_offset = distortion == "on" ? 0.5 * period : 0.0;
    const auto poses = sim::relative_to_first(sim::scan_poses(traj, frames, period, pose_offset));
    io::write_kitti_poses(dir / "poses_lidar.txt", poses);
    {
      std::ofstream times(dir / "times.txt");
      for (std::size_t k = 0; k < frames; ++k) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.6e\n", period * static_cast<double>(k));
        times << buf;
      }
      if (!times) throw std::runtime_error("cannot write " + (dir / "times.txt").string());
    }
    if (hdl) {
      std::ofstream calib(dir / "calib.txt");
      calib << kCalib;
      if (!calib) throw std::runtime_error("cannot write " + (dir / "calib.txt").string());
      calib.close();
      const SE3d tr = io::read_kitti_calib(dir / "calib.txt");
      SE3d tr_inv;
      tr_inv.matrix() = tr.matrix().inverse();
      std::vector<SE3d> cam;
      cam.reserve(frames);
      cam.push_back(SE3d::Identity());  // Tr I Tr^-1, without the rounding
      for (std::size_t k = 1; k < frames; ++k)
        cam.push_back(SE3d(tr.matrix() * poses[k].matrix() * tr_inv.matrix()));
      io::write_kitti_poses(dir / "poses.txt", cam);
    } else {
      std::vector<io::StampedPose> tum;
      for (std::size_t k = 0; k < frames; ++k)
        tum.push_back(io::StampedPose{period * static_cast<double>(k), poses[k]});
      io::write_tum(dir / "groundtruth.tum", tum);
    }

    double path = 0.0, total = 0.0;
    for (std::size_t k = 1; k < frames; ++k)
      path += (poses[k].translation() - poses[k - 1].translation()).norm();
    for (std::size_t c : counts) total += static_cast<double>(c);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_begin).count();
    std::printf(
        "fastlo_simulate: %zu frames (%s, %s %.1f m%s), %.0f points/scan, path %.1f m "
        "(%.2f laps), %.1f s\n",
        frames, sensor.c_str(), scenario.kind.c_str(), traj.length(),
        traj.closed() ? ", closed" : "", total / static_cast<double>(frames), path,
        path / traj.length(), secs);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fastlo_simulate: %s\n", e.what());
    return 1;
  }
  return 0;
}
