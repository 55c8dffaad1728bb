// SPDX-License-Identifier: MIT
// fastlo_kitti end to end: real KITTI scans through the built program with both correspondence
// policies (parsing the pose files it writes), the camera-frame conversion, loop closure on a
// simulated drive that revisits its start (fastlo_simulate), and its errors.
#include <fastlo/core/lie.hpp>
#include <fastlo/eval/ate.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/io/trajectory.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include "programs_common.hpp"
#include "test_data.hpp"

namespace fs = std::filesystem;
using namespace fastlo;
using fastlo_test::quote;
using fastlo_test::run_program;

namespace {

struct Steps {
  std::vector<SE3d> poses;
  std::vector<SE3d> steps;  // poses[i-1]^-1 poses[i]
};

Steps read_steps(const fs::path& file) {
  Steps s;
  s.poses = io::read_kitti_poses(file);
  for (std::size_t i = 1; i < s.poses.size(); ++i)
    s.steps.push_back(se3::inverse(s.poses[i - 1]) * s.poses[i]);
  return s;
}

double yaw_deg(const SE3d& T) { return std::abs(so3::log(T.linear()).z()) * 180.0 / M_PI; }

/// The summary lines the program must print on stdout.
void check_summary(const std::string& out, int frames) {
  const std::regex l1("(^|\\n)frames=" + std::to_string(frames) +
                      " median_ms=[0-9.]+ p99_ms=[0-9.]+ fps=[0-9.]+\\n");
  const std::regex l2("\\nwith_io: median_ms=[0-9.]+ p99_ms=[0-9.]+ fps=[0-9.]+\\n");
  const std::regex l3("\\nstatus: first_frame=[01] tracked=[0-9]+ degenerate=[0-9]+ "
                      "prediction_only=[0-9]+ too_few_points=[0-9]+ recovered=[0-9]+ "
                      "unreliable=[0-9]+\\n");
  CHECK(std::regex_search(out, l1));
  CHECK(std::regex_search(out, l2));
  CHECK(std::regex_search(out, l3));
}

/// The loop-closure summary line "loops: accepted=N keyframes=K verified=V verify_median_ms=X".
struct LoopsLine {
  bool found = false;
  int accepted = -1, keyframes = -1, verified = -1;
  double verify_median_ms = -1.0;
};
LoopsLine loops_line(const std::string& out) {
  const std::regex re("\\nloops: accepted=([0-9]+) keyframes=([0-9]+) verified=([0-9]+) "
                      "verify_median_ms=([0-9.]+)\\n");
  std::smatch m;
  LoopsLine l;
  if (!std::regex_search(out, m, re)) return l;
  l.found = true;
  l.accepted = std::stoi(m[1]);
  l.keyframes = std::stoi(m[2]);
  l.verified = std::stoi(m[3]);
  l.verify_median_ms = std::stod(m[4]);
  return l;
}

/// The per-loop notes on stderr: "fastlo_kitti: loop: frame Q -> frame M (...)".
std::vector<std::pair<std::size_t, std::size_t>> loop_notes(const std::string& err) {
  const std::regex re("fastlo_kitti: loop: frame ([0-9]+) -> frame ([0-9]+) \\(");
  std::vector<std::pair<std::size_t, std::size_t>> out;
  for (auto it = std::sregex_iterator(err.begin(), err.end(), re); it != std::sregex_iterator();
       ++it)
    out.emplace_back(std::stoul((*it)[1]), std::stoul((*it)[2]));
  return out;
}

/// real6 through fastlo_kitti with both policies and the given config; checks the motion the
/// data README gives (~0.70-0.74 m forward a scan, < 0.3 deg yaw) and that the policies agree.
void check_real6_both_policies(const fs::path& bin, const fs::path& seq, const fs::path& config,
                               const std::string& tag) {
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_real6_" + tag);
  Steps result[2];
  const char* policy[2] = {"surfel", "kdtree"};
  for (int m = 0; m < 2; ++m) {
    const std::string out = std::string(policy[m]) + ".txt";
    const auto r = run_program(bin,
                               quote(seq) + " --config " + quote(config) + " --correspondence " +
                                   policy[m] + " -o " + out + " --quiet",
                               dir);
    INFO(policy[m] << "\nstdout:\n" << r.out << "stderr:\n" << r.err);
    REQUIRE(r.exit_code == 0);
    check_summary(r.out, 6);
    WARN("real6 " << tag << " " << policy[m] << ": " << r.out.substr(0, r.out.find("\nstatus")));
    result[m] = read_steps(dir / out);
    REQUIRE(result[m].poses.size() == 6);
    CHECK(result[m].poses[0].isApprox(SE3d::Identity(), 1e-12));
    for (std::size_t i = 0; i < result[m].steps.size(); ++i) {
      const SE3d& s = result[m].steps[i];
      INFO(policy[m] << " step " << i + 1 << ": " << s.translation().transpose() << " yaw "
                     << yaw_deg(s));
      CHECK(s.translation().x() > 0.6);  // forward (LiDAR x)
      CHECK(s.translation().norm() >= 0.65);
      CHECK(s.translation().norm() <= 0.78);
      CHECK(yaw_deg(s) < 0.5);
    }
  }
  for (std::size_t i = 0; i < 5; ++i) {
    const double d =
        (result[0].steps[i].translation() - result[1].steps[i].translation()).norm();
    INFO("step " << i + 1 << ": surfel " << result[0].steps[i].translation().transpose()
                 << " kdtree " << result[1].steps[i].translation().transpose() << " differ by "
                 << d << " m");
    CHECK(d < 0.03);
  }
}

}  // namespace

TEST_CASE("fastlo_kitti on real6: both policies track ~0.7 m a scan and agree within 3 cm",
          "[programs][kitti][real]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  FASTLO_REQUIRE_DATA(seq, "kitti/real6");
  // The shipped kitti.yaml, except for the reader's vertical correction (see the next test).
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_cfg");
  const fs::path cfg = dir / "real6.yaml";
  std::ofstream(cfg) << "reader:\n  vertical_correction_deg: 0\n";
  check_real6_both_policies(bin, seq, cfg, "no_vc");
}

// With KITTI's 0.205 deg vertical correction the surfel policy's steps differed from the KD-tree
// policy's by up to 3.7 cm (its fifth step 0.780 m) until points in cells without a planar
// surfel took their neighbours' planes (SurfelMapConfig::nonplanar_weight): now 2.7 cm.
TEST_CASE("fastlo_kitti on real6 with the shipped kitti.yaml (vertical correction 0.205 deg)",
          "[programs][kitti][real]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  FASTLO_REQUIRE_DATA(seq, "kitti/real6");
  check_real6_both_policies(bin, seq, fs::path(FASTLO_SOURCE_DIR) / "examples/config/kitti.yaml",
                            "shipped");
}

TEST_CASE("fastlo_kitti --camera-frame: T_cam = Tr T_lidar Tr^-1, stamps and --max-frames",
          "[programs][kitti][real]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  FASTLO_REQUIRE_DATA(velo, "kitti/real6/velodyne");
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_camera");
  const fs::path seq = dir / "seq";
  fs::create_directories(seq);
  fs::create_directory_symlink(velo, seq / "velodyne");
  // KITTI 00's Tr (velodyne -> cam0).
  std::ofstream(seq / "calib.txt")
      << "P0: 7.188560000000e+02 0 6.071928e+02 0 0 7.188560e+02 1.852157e+02 0 0 0 1 0\n"
         "Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 "
         "-7.210626507497e-03 8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 "
         "9.999738645903e-01 4.859485810390e-04 -7.206933692422e-03 -2.921968648686e-01\n";
  std::ofstream(seq / "times.txt") << "0.0\n0.103\n0.207\n0.31\n0.414\n0.518\n";
  const std::string common = quote(seq) + " --max-frames 3 --quiet";
  auto r = run_program(bin, common + " -o lidar.txt", dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  check_summary(r.out, 3);
  r = run_program(bin, common + " --camera-frame -o cam.txt --plot-trajectory t.svg "
                                "--plot-timing timing.svg --map-out map.ply", dir);
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const auto lidar = io::read_kitti_poses(dir / "lidar.txt");
  const auto cam = io::read_kitti_poses(dir / "cam.txt");
  REQUIRE(lidar.size() == 3);
  REQUIRE(cam.size() == 3);
  const SE3d tr = io::read_kitti_calib(seq / "calib.txt");
  for (std::size_t i = 0; i < 3; ++i) {
    const SE3d expect = tr * lidar[i] * se3::inverse(tr);
    CHECK((expect.matrix() - cam[i].matrix()).cwiseAbs().maxCoeff() < 1e-6);
  }
  // In the camera frame the car drives along +z.
  CHECK(cam[2].translation().z() > 1.2);
  for (const char* svg : {"t.svg", "timing.svg"}) {
    CHECK_THAT(fastlo_test::slurp(dir / svg), Catch::Contains("<svg"));
    CHECK_THAT(fastlo_test::slurp(dir / svg), Catch::EndsWith("</svg>\n"));
  }
  CHECK(fastlo_test::slurp(dir / "map.ply").rfind("ply\n", 0) == 0);
  CHECK(fs::file_size(dir / "map.ply") > 10000);

  // --camera-frame without calib.txt, and a times.txt that does not match the scans.
  fs::remove(seq / "calib.txt");
  r = run_program(bin, common + " --camera-frame -o x.txt", dir);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::StartsWith("fastlo_kitti: " + (seq / "calib.txt").string() + ": "));
  std::ofstream(seq / "times.txt") << "0.0\n0.1\n";
  r = run_program(bin, common + " -o x.txt", dir);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains((seq / "times.txt").string() + ": has 2 stamps"));
}

TEST_CASE("fastlo_kitti --loop-closure on a simulated drive that revisits its start",
          "[programs][kitti][loop][sim]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  FASTLO_REQUIRE_PROGRAM(simulator, "fastlo_simulate");
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_loop");
  // 330 scans at 1 m a scan: 1.16 laps of the simulator's 283 m block loop, back at the start
  // from scan ~281. 75 % dropout leaves ~32k points a scan (sparse and quick).
  constexpr int kFrames = 330;
  auto r = run_program(simulator,
                       "--out seq --sensor hdl64 --frames " + std::to_string(kFrames) +
                           " --speed 10 --dropout 0.75 --trajectory loop --distortion off "
                           "--seed 1 --threads 2",
                       dir);
  INFO("fastlo_simulate: " << r.out << r.err);
  REQUIRE(r.exit_code == 0);
  // No vertical correction (the simulator has no KITTI bias); the odometry map cropped at 40 m
  // and without the extrapolated neighbour planes so that the odometry drifts a little (~6 mm
  // ATE, ~2.6 cm at the end; with them 4.0 mm, which the loops cannot better by 40 %); strict
  // descriptor thresholds so that few candidates cost an ICP (run time).
  std::ofstream(dir / "loop.yaml") << "reader:\n  vertical_correction_deg: 0\n"
                                      "surfel_map:\n  max_range: 40\n  nonplanar_weight: 0\n"
                                      "loop_closure:\n"
                                      "  scancontext:\n    accept_distance: 0.2\n"
                                      "  iris:\n    accept_distance: 0.2\n";
  const std::vector<SE3d> gt_lidar = io::read_kitti_poses(dir / "seq/poses_lidar.txt");
  const std::vector<SE3d> gt_cam = io::read_kitti_poses(dir / "seq/poses.txt");
  REQUIRE(gt_cam.size() == static_cast<std::size_t>(kFrames));
  const SE3d tr = io::read_kitti_calib(dir / "seq/calib.txt");
  const SE3d tr_inv = se3::inverse(tr);

  // Loop closure off (the default): the odometry-only baseline, and no loop output at all.
  r = run_program(bin, "seq --config loop.yaml -o off.txt -q", dir);
  INFO("off:\n" << r.out << r.err);
  REQUIRE(r.exit_code == 0);
  check_summary(r.out, kFrames);
  CHECK_FALSE(loops_line(r.out).found);
  CHECK(r.out.find("loops:") == std::string::npos);
  CHECK_FALSE(fs::exists(dir / "off_optimized.txt"));
  const std::vector<SE3d> off = io::read_kitti_poses(dir / "off.txt");
  REQUIRE(off.size() == gt_lidar.size());
  const double ate_off = eval::ate(gt_lidar, off).rmse;

  for (const char* method : {"scancontext", "iris"}) {
    const std::string out = std::string(method) + ".txt";
    r = run_program(bin,
                    "seq --config loop.yaml --loop-closure " + std::string(method) +
                        " --camera-frame -o " + out,
                    dir);
    INFO(method << ":\n" << r.out << r.err);
    REQUIRE(r.exit_code == 0);
    check_summary(r.out, kFrames);
    const LoopsLine l = loops_line(r.out);
    REQUIRE(l.found);
    CHECK(l.accepted >= 1);
    CHECK(l.keyframes > kFrames / 2);  // ~1 m a scan: nearly every scan is a keyframe
    CHECK(l.keyframes <= kFrames);
    CHECK(l.verified >= l.accepted);
    CHECK(l.verify_median_ms > 0.0);

    // Both files, one pose per scan, in the camera frame; the optimised one named after -o.
    const std::vector<SE3d> odo = io::read_kitti_poses(dir / out);
    const std::vector<SE3d> opt =
        io::read_kitti_poses(dir / (std::string(method) + "_optimized.txt"));
    REQUIRE(odo.size() == gt_cam.size());
    REQUIRE(opt.size() == gt_cam.size());
    CHECK((opt[0].matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() < 1e-6);

    // Every accepted loop is a true revisit (ground truth within 5 m: ICP verifies offsets up to
    // loop_closure.verification.max_translation, 10 m), one note per loop.
    const auto notes = loop_notes(r.err);
    CHECK(static_cast<int>(notes.size()) == l.accepted);
    for (const auto& [q, m] : notes) {
      REQUIRE(q < gt_cam.size());
      REQUIRE(m < q);
      const double gap = (gt_cam[q].translation() - gt_cam[m].translation()).norm();
      INFO("loop " << q << " -> " << m << ": ground-truth gap " << gap << " m");
      CHECK(gap < 5.0);
    }
    // The -o file is the odometry's own trajectory: up to the first loop exactly the plain
    // odometry's (converted with Tr).
    const std::size_t first_loop = notes.empty() ? odo.size() : notes.front().first;
    CHECK(first_loop > 200);
    double max_diff = 0.0;
    for (std::size_t i = 0; i < first_loop; ++i) {
      const Eigen::Matrix4d d = SE3d(tr * off[i] * tr_inv).matrix() - odo[i].matrix();
      max_diff = std::max(max_diff, d.cwiseAbs().maxCoeff());
    }
    CHECK(max_diff < 1e-6);

    // The loop-closed trajectory is closer to the truth than the odometry's.
    const double ate_odo = eval::ate(gt_cam, odo).rmse;
    const double ate_opt = eval::ate(gt_cam, opt).rmse;
    const double end_odo = (gt_cam.back().translation() - odo.back().translation()).norm();
    const double end_opt = (gt_cam.back().translation() - opt.back().translation()).norm();
    WARN(method << ": loops accepted=" << l.accepted << " keyframes=" << l.keyframes
                << " verified=" << l.verified << " verify_median_ms=" << l.verify_median_ms
                << "; ATE odometry-only (off) " << ate_off * 1e3 << " mm, -o file "
                << ate_odo * 1e3 << " mm, optimised " << ate_opt * 1e3 << " mm; end error "
                << end_odo * 1e3 << " -> " << end_opt * 1e3 << " mm");
    CHECK(ate_opt < 0.6 * ate_odo);
    CHECK(ate_opt < 0.6 * ate_off);
    CHECK(end_opt < 0.5 * end_odo);
  }
}

namespace {
/// Writes a KITTI .bin scan of the given points (reflectance 0).
void write_bin(const fs::path& file, const std::vector<Vec3f>& pts) {
  std::ofstream f(file, std::ios::binary);
  for (const Vec3f& p : pts) {
    const float v[4] = {p.x(), p.y(), p.z(), 0.0f};
    f.write(reinterpret_cast<const char*>(v), sizeof v);
  }
}
}  // namespace

TEST_CASE("fastlo_kitti: a frame not registered says why, and with none registered exit 1",
          "[programs][kitti]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_unregistered");
  fs::create_directories(dir / "velodyne");
  // Frame 0: the floor and two walls of a room; frames 1 and 2: empty files (no points).
  std::vector<Vec3f> room;
  for (int i = -40; i <= 40; ++i)
    for (int j = -40; j <= 40; ++j) {
      room.emplace_back(0.25f * i, 0.25f * j, -1.5f);
      room.emplace_back(10.0f, 0.25f * i, 0.1f * j);
      room.emplace_back(0.25f * i, 10.0f, 0.1f * j);
    }
  write_bin(dir / "velodyne" / "000000.bin", room);
  write_bin(dir / "velodyne" / "000001.bin", {});
  write_bin(dir / "velodyne" / "000002.bin", {});
  const auto r = run_program(bin, quote(dir) + " -o poses.txt", dir);
  INFO("stdout:\n" << r.out << "stderr:\n" << r.err);
  CHECK(r.exit_code == 1);
  CHECK(fs::exists(dir / "poses.txt"));  // still written: the user sees what was estimated
  CHECK_THAT(r.err, Catch::Contains("fastlo_kitti: frame 1 (000001.bin): too_few_points: 0 "
                                    "points to register (0 of 0 valid), fewer than "
                                    "pipeline.min_points = 100; pose = prediction\n"));
  CHECK_THAT(r.err, Catch::Contains("fastlo_kitti: frame 2 (000002.bin): too_few_points: "));
  CHECK_THAT(r.err, Catch::EndsWith("fastlo_kitti: no frame after the first was registered to "
                                    "the map: the 3 poses written are predictions, not "
                                    "measurements\n"));
  // Quiet: no notes, but the failure still says what happened.
  const auto q = run_program(bin, quote(dir) + " -o poses.txt -q", dir);
  CHECK(q.exit_code == 1);
  CHECK(q.err == "fastlo_kitti: no frame after the first was registered to the map: the 3 "
                 "poses written are predictions, not measurements\n");
}

TEST_CASE("fastlo_kitti: a first scan of noise, then real scans: the map starts again and "
          "tracks",
          "[programs][kitti][real]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  FASTLO_REQUIRE_DATA(seq, "kitti/real6");
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_noise_first");
  fs::create_directories(dir / "velodyne");
  // Scan 0: 124k points of uniform noise in a 120 m cube (so many inside the range crop), of
  // the right file size; scans 1-5: real6's.
  std::vector<Vec3f> noise;
  std::uint64_t state = 12345;
  auto uniform = [&state] {  // splitmix64, in [-60, 60)
    state += 0x9E3779B97F4A7C15ull;
    std::uint64_t z = state;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<float>(static_cast<double>(z >> 11) * 0x1.0p-53 * 120.0 - 60.0);
  };
  for (int i = 0; i < 124000; ++i) noise.emplace_back(uniform(), uniform(), uniform());
  write_bin(dir / "velodyne" / "000000.bin", noise);
  for (int k = 1; k <= 5; ++k) {
    const std::string name = "00000" + std::to_string(k) + ".bin";
    fs::copy_file(seq / "velodyne" / name, dir / "velodyne" / name,
                  fs::copy_options::overwrite_existing);
  }
  const auto r = run_program(bin, quote(dir) + " -o poses.txt", dir);
  INFO("stdout:\n" << r.out << "stderr:\n" << r.err);
  CHECK(r.exit_code == 0);
  // Three frames the noise map cannot answer, the third restarting the map; then the real
  // motion (~0.7 m a scan) is found again.
  CHECK_THAT(r.out, Catch::Contains("prediction_only=3 "));
  CHECK_THAT(r.err, Catch::Contains("fastlo_kitti: frame 3 (000003.bin): prediction_only: "));
  CHECK_THAT(r.err, Catch::Contains("the map answered none of the last 3 frames and starts "
                                    "again here\n"));
  CHECK_THAT(r.err, !Catch::Contains("frame 4 ("));
  CHECK_THAT(r.err, !Catch::Contains("frame 5 ("));
  const Steps s = read_steps(dir / "poses.txt");
  REQUIRE(s.steps.size() == 5);
  for (std::size_t i = 3; i < 5; ++i) {
    INFO("step " << i + 1 << ": " << s.steps[i].translation().transpose());
    CHECK(s.steps[i].translation().x() > 0.6);
    CHECK(s.steps[i].translation().norm() >= 0.65);
    CHECK(s.steps[i].translation().norm() <= 0.78);
  }
}

TEST_CASE("fastlo_kitti errors: one line naming the path, non-zero exit", "[programs][kitti]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_errors");
  auto one_line = [](const std::string& s) {
    return !s.empty() && s.find('\n') == s.size() - 1;
  };

  SECTION("missing sequence directory") {
    const auto r = run_program(bin, quote(dir / "nope") + " -q", dir);
    CHECK(r.exit_code == 1);
    CHECK(r.err == "fastlo_kitti: " + (dir / "nope").string() + ": no such directory\n");
  }
  SECTION("no velodyne/ inside") {
    const auto r = run_program(bin, quote(dir) + " -q", dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::StartsWith("fastlo_kitti: " + (dir / "velodyne").string() + ": "));
    CHECK(one_line(r.err));
  }
  SECTION("config with an unknown key") {
    const fs::path cfg = dir / "typo.yaml";
    std::ofstream(cfg) << "pipeline:\n  voxel_sise: 0.5\n";
    fs::create_directories(dir / "velodyne");
    const auto r = run_program(bin, quote(dir) + " --config " + quote(cfg), dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::StartsWith("fastlo_kitti: " + cfg.string() +
                                        ": pipeline.voxel_sise: unknown key"));
    CHECK(one_line(r.err));
  }
  SECTION("config with a bad value") {
    const fs::path cfg = dir / "bad.yaml";
    std::ofstream(cfg) << "pipeline:\n  min_range: 50\n  max_range: 20\n";
    const auto r = run_program(bin, quote(dir) + " --config " + quote(cfg), dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::StartsWith("fastlo_kitti: " + cfg.string() + ": pipeline.max_range: "));
  }
  SECTION("a .bin of odd size stops the run after writing the poses before it") {
    const fs::path seq = dir / "seq", velo = seq / "velodyne";
    fs::create_directories(velo);
    const fs::path real = fastlo_test::data_path("kitti/real6/velodyne");
    int good = 0;
    if (!real.empty()) {
      fs::create_symlink(real / "000000.bin", velo / "000000.bin");
      fs::create_symlink(real / "000001.bin", velo / "000001.bin");
      good = 2;
    }
    std::ofstream(velo / "000002.bin", std::ios::binary) << std::string(17, '\0');
    const auto r = run_program(bin, quote(seq) + " -q -o poses.txt", dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::Contains("fastlo_kitti: " + (velo / "000002.bin").string() + ": "));
    CHECK(one_line(r.err));
    CHECK(io::read_kitti_poses(dir / "poses.txt").size() == static_cast<std::size_t>(good));
    check_summary(r.out, good);
  }
  SECTION("a usage error exits 2") {
    const auto r = run_program(bin, quote(dir) + " --kernel bisquare", dir);
    CHECK(r.exit_code == 2);
  }
  SECTION("a bad --loop-closure value exits 2 with a usage message") {
    const auto r = run_program(bin, quote(dir) + " --loop-closure on", dir);
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Catch::Contains("--loop-closure"));
    CHECK_THAT(r.err, Catch::Contains("on"));
    CHECK_THAT(r.err, Catch::Contains("--help"));
  }
  SECTION("a bad loop_closure key in the config names the key") {
    const fs::path cfg = dir / "lc_typo.yaml";
    std::ofstream(cfg) << "loop_closure:\n  method: scancontext\n  scancontext:\n"
                          "    accept_distanse: 0.3\n";
    const auto r = run_program(bin, quote(dir) + " --config " + quote(cfg), dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::StartsWith("fastlo_kitti: " + cfg.string() +
                                        ": loop_closure.scancontext.accept_distanse: unknown key"));
    CHECK(one_line(r.err));
  }
  SECTION("a bad loop_closure value in the config names the key") {
    const fs::path cfg = dir / "lc_bad.yaml";
    std::ofstream(cfg) << "loop_closure:\n  method: sift\n";
    const auto r = run_program(bin, quote(dir) + " --config " + quote(cfg), dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::StartsWith("fastlo_kitti: " + cfg.string() +
                                        ": loop_closure.method: unknown value 'sift'"));
    CHECK(one_line(r.err));
  }
  SECTION("--print-config shows the loop_closure section; the command line wins") {
    const fs::path cfg = dir / "lc_iris.yaml";
    std::ofstream(cfg) << "loop_closure:\n  method: iris\n  num_candidates: 7\n";
    auto r = run_program(bin, quote(dir) + " --print-config", dir);
    CHECK(r.exit_code == 0);
    CHECK_THAT(r.out, Catch::Contains("\nloop_closure:\n  method: off\n  min_keyframe_gap: 50\n"));
    CHECK_THAT(r.out, Catch::Contains("\n  scancontext:\n    accept_distance: 0.35\n"));
    r = run_program(bin, quote(dir) + " --config " + quote(cfg) + " --print-config", dir);
    CHECK_THAT(r.out, Catch::Contains("\nloop_closure:\n  method: iris\n"));
    CHECK_THAT(r.out, Catch::Contains("\n  num_candidates: 7\n"));
    r = run_program(bin,
                    quote(dir) + " --config " + quote(cfg) +
                        " --loop-closure scancontext --print-config",
                    dir);
    CHECK_THAT(r.out, Catch::Contains("\nloop_closure:\n  method: scancontext\n"));
    r = run_program(
        bin, quote(dir) + " --config " + quote(cfg) + " --loop-closure off --print-config", dir);
    CHECK_THAT(r.out, Catch::Contains("\nloop_closure:\n  method: off\n"));
  }
}

TEST_CASE("fastlo_kitti: Ctrl-C stops after the current frame and writes the poses so far",
          "[programs][kitti][real]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_kitti");
  FASTLO_REQUIRE_DATA(real, "kitti/real6/velodyne");
  if (std::system("timeout --version >/dev/null 2>&1") != 0) {
    WARN("SKIPPED: coreutils timeout not available");
    return;
  }
  // 3000 frames (the six real scans over and over): far more than 0.3 s of work.
  const fs::path dir = fastlo_test::tmp_dir("programs_kitti_sigint");
  const fs::path velo = dir / "seq" / "velodyne";
  fs::create_directories(velo);
  for (int i = 0; i < 3000; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.bin", i);
    char src[32];
    std::snprintf(src, sizeof src, "%06d.bin", i % 6);
    fs::create_symlink(real / src, velo / name);
  }
  // A SIGINT that lands before the program has installed its handler (a sanitizer build takes
  // longer than 0.3 s to start) ends it by the default action, with no message and no file, as
  // it should. So the delay grows until the signal meets the running frame loop; 3000 frames
  // take far longer than the last delay even in the release build (~20 s).
  fastlo_test::ProgramRun r;
  for (const char* delay : {"0.3", "1", "3", "8"}) {
    fs::remove(dir / "poses.txt");
    r = run_program("timeout",
                    "--preserve-status -s INT " + std::string(delay) + " " + quote(bin) + " " +
                        quote(dir / "seq") + " -q -o poses.txt",
                    dir);
    if (r.err.find("fastlo_kitti: interrupted after ") != std::string::npos) break;
  }
  INFO("stdout:\n" << r.out << "stderr:\n" << r.err);
  REQUIRE(r.exit_code == 130);
  CHECK_THAT(r.err, Catch::Contains("fastlo_kitti: interrupted after "));
  const auto poses = io::read_kitti_poses(dir / "poses.txt");
  CHECK(poses.size() < 3000);
  CHECK_THAT(r.out, Catch::StartsWith("frames=" + std::to_string(poses.size()) + " "));
}
