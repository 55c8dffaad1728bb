// SPDX-License-Identifier: MIT
// The fastlo_simulate program: files it writes, their conventions, and thread-independence.
// Skips when the program has not been built.
#include <simulator.hpp>
#include <test_data.hpp>

#include <fastlo/core/lie.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/io/ply.hpp>
#include <fastlo/io/trajectory.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <unordered_set>

namespace fs = std::filesystem;
using namespace fastlo;

namespace {

fs::path program() { return fs::path(FASTLO_EXAMPLES_BIN_DIR) / "fastlo_simulate"; }

int run(const std::string& args, const fs::path& log) {
  const std::string cmd =
      "\"" + program().string() + "\" " + args + " > \"" + log.string() + "\" 2>&1";
  return std::system(cmd.c_str());
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

std::uint64_t voxel(const Vec3d& p, double size) {
  const auto c = [&](double v) {
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(v / size)) + (1 << 20));
  };
  return (c(p.x()) << 42) | (c(p.y()) << 21) | c(p.z());
}

}  // namespace

#define SIM_REQUIRE_PROGRAM()                                                                    \
  if (!fs::exists(program())) {                                                                  \
    WARN("SKIPPED: " << program() << " not built (cmake --build ... --target fastlo_simulate)"); \
    return;                                                                                      \
  }

TEST_CASE("sim: fastlo_simulate writes a consistent KITTI sequence", "[sim][program]") {
  SIM_REQUIRE_PROGRAM();
  const fs::path root = fastlo_test::tmp_dir("sim_cli_kitti");
  const fs::path a = root / "a", b = root / "b";
  REQUIRE(run("--out \"" + a.string() +
                  "\" --frames 6 --seed 3 --noise 0 --dropout 0 "
                  "--distortion off --threads 2",
              root / "a.log") == 0);
  REQUIRE(run("--out \"" + b.string() +
                  "\" --frames 6 --seed 3 --noise 0 --dropout 0 "
                  "--distortion off --threads 1",
              root / "b.log") == 0);
  CHECK(slurp(root / "a.log").find("6 frames") != std::string::npos);
  // Identical output for any thread count.
  for (const char* f : {"poses.txt", "poses_lidar.txt", "times.txt", "calib.txt",
                        "velodyne/000000.bin", "velodyne/000005.bin"}) {
    INFO(f);
    CHECK(slurp(a / f) == slurp(b / f));
  }
  const auto lidar = io::read_kitti_poses(a / "poses_lidar.txt");
  const auto cam = io::read_kitti_poses(a / "poses.txt");
  const auto times = io::read_times(a / "times.txt");
  const SE3d tr = io::read_kitti_calib(a / "calib.txt");
  REQUIRE(lidar.size() == 6);
  REQUIRE(cam.size() == 6);
  REQUIRE(times.size() == 6);
  CHECK(tr.matrix()(0, 1) == Approx(-9.999672484946e-01).epsilon(1e-12));
  CHECK(tr.matrix()(2, 3) == Approx(-2.921968648686e-01).epsilon(1e-12));
  CHECK(lidar[0].isApprox(SE3d::Identity(), 1e-15));
  for (std::size_t k = 0; k < 6; ++k) {
    CHECK(times[k] == Approx(0.1 * k).margin(1e-9));
    const Eigen::Matrix4d expect = tr.matrix() * lidar[k].matrix() * tr.matrix().inverse();
    CHECK((cam[k].matrix() - expect).norm() < 1e-9);
  }
  // ~8 m/s forward along x of the first sensor frame.
  CHECK(lidar[5].translation().x() == Approx(4.0).margin(0.05));
  CHECK(std::abs(lidar[5].translation().y()) < 0.05);

  // Ground truth and points agree: scan 5 mapped by its pose lands on scan 0 mapped by its pose.
  const auto s0 = io::read_kitti_bin<PointXYZI>(a / "velodyne/000000.bin");
  const auto s5 = io::read_kitti_bin<PointXYZI>(a / "velodyne/000005.bin");
  REQUIRE(s0.size() > 118000);
  REQUIRE(s5.size() > 118000);
  // Off-ground points only (the ground matches itself under any shift along it); 0.2 m voxels
  // with their 26 neighbours.
  std::unordered_set<std::uint64_t> occ;
  for (const auto& p : s0)
    if (p.z > -1.2f) occ.insert(voxel(lidar[0] * Vec3d(p.x, p.y, p.z), 0.2));
  const auto overlap = [&](const SE3d& T5) {
    std::size_t near = 0, n = 0;
    for (const auto& p : s5) {
      const Vec3d q = T5 * Vec3d(p.x, p.y, p.z);
      if (p.z <= -1.2f || q.norm() > 30.0) continue;
      ++n;
      bool hit = false;
      for (int dx = -1; dx <= 1 && !hit; ++dx)
        for (int dy = -1; dy <= 1 && !hit; ++dy)
          for (int dz = -1; dz <= 1 && !hit; ++dz)
            hit = occ.count(voxel(q + Vec3d(dx, dy, dz) * 0.2, 0.2)) > 0;
      near += hit;
    }
    return double(near) / double(n);
  };
  SE3d sideways = lidar[5];
  sideways.translation().y() += 0.5;
  SE3d back = lidar[5];
  back.translation().x() -= 1.0;
  const double good = overlap(lidar[5]);
  INFO("overlap: truth " << good << ", 0.5 m sideways " << overlap(sideways) << ", 1 m back "
                         << overlap(back) << ", identity " << overlap(SE3d::Identity()));
  CHECK(good > 0.9);
  CHECK(overlap(sideways) < good - 0.2);
  CHECK(overlap(back) < good - 0.1);
  CHECK(overlap(SE3d::Identity()) < good - 0.1);
  for (const auto& p : s0) {
    REQUIRE(p.intensity >= 0.0f);
    REQUIRE(p.intensity <= 1.0f);
  }
}

TEST_CASE("sim: fastlo_simulate writes MID360-like PLY scans with absolute times",
          "[sim][program]") {
  SIM_REQUIRE_PROGRAM();
  const fs::path root = fastlo_test::tmp_dir("sim_cli_mid360");
  REQUIRE(run("--out \"" + (root / "m").string() +
                  "\" --sensor mid360 --frames 3 --trajectory zigzag --speed 5",
              root / "m.log") == 0);
  const auto tum = io::read_tum(root / "m" / "groundtruth.tum");
  const auto lidar = io::read_kitti_poses(root / "m" / "poses_lidar.txt");
  REQUIRE(tum.size() == 3);
  REQUIRE(lidar.size() == 3);
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(tum[k].stamp == Approx(0.1 * k).margin(1e-12));
    CHECK((tum[k].pose.translation() - lidar[k].translation()).norm() < 1e-9);
    std::ostringstream name;
    name << "00000" << k << ".ply";
    const auto pts = io::read_ply<PointXYZIT>(root / "m" / "scans" / name.str());
    CHECK(pts.size() > 5000);
    CHECK(pts.size() <= 20000);
    double tmin = 1e9, tmax = -1e9;
    for (const auto& p : pts) {
      tmin = std::min(tmin, p.time);
      tmax = std::max(tmax, p.time);
    }
    CHECK(tmin >= 0.1 * k - 1e-12);
    CHECK(tmin < 0.1 * k + 1e-3);
    CHECK(tmax < 0.1 * (k + 1));
    CHECK(tmax > 0.1 * (k + 1) - 1e-3);
  }
  CHECK(lidar[2].translation().x() == Approx(1.0).margin(0.02));
}

TEST_CASE("sim: a distorted drive's ground truth is at the middle of each sweep",
          "[sim][program]") {
  SIM_REQUIRE_PROGRAM();
  // The odometry deskews to the middle of the sweep and reports that pose; an undistorted
  // sweep is cast from its start. So with --distortion on, pose k is the pose 0.05 s after the
  // undistorted drive's pose k (both relative to their own first pose): nearly the geodesic
  // midpoint of the undistorted poses k and k + 1 (not exactly: pitch and roll follow the
  // ground). Had it stayed at the start, the two files would be equal.
  const fs::path root = fastlo_test::tmp_dir("sim_cli_pose_time");
  const std::string common =
      " --frames 121 --seed 3 --trajectory zigzag --speed 10 --noise 0 --dropout 0 --threads 2";
  REQUIRE(run("--out \"" + (root / "on").string() + "\" --distortion on" + common,
              root / "on.log") == 0);
  REQUIRE(run("--out \"" + (root / "off").string() + "\" --distortion off" + common,
              root / "off.log") == 0);
  const auto on = io::read_kitti_poses(root / "on" / "poses_lidar.txt");
  const auto off = io::read_kitti_poses(root / "off" / "poses_lidar.txt");
  REQUIRE(on.size() == 121);
  REQUIRE(off.size() == 121);
  const auto mid = [&](std::size_t k) {
    return SE3d(off[k] * se3::exp(0.5 * se3::log(se3::inverse(off[k]) * off[k + 1])));
  };
  const SE3d inv0 = se3::inverse(mid(0));
  std::size_t turning = 0;
  double worst_start = 0.0, sum_mid = 0.0, sum_start = 0.0;  // over the turning frames
  for (std::size_t k = 0; k + 1 < off.size(); ++k) {
    const SE3d e = se3::inverse(inv0 * mid(k)) * on[k];
    CHECK(e.translation().norm() < 0.02);
    // A corner's frames (19 of these 120), where the start convention is a half step's turn
    // off. Where the yaw rate steps within a frame, the midpoint is up to ~0.4 deg off too.
    if (se3::angle(se3::inverse(off[k]) * off[k + 1]) > 1.0 * M_PI / 180.0) {
      const double at_start = se3::angle(se3::inverse(off[k]) * on[k]);
      ++turning;
      sum_mid += se3::angle(e);
      sum_start += at_start;
      worst_start = std::max(worst_start, at_start);
    }
  }
  INFO("turning frames " << turning << ": rotation against the middle " << sum_mid * 180.0 / M_PI
                         << " deg in all, against the start " << sum_start * 180.0 / M_PI
                         << " (up to " << worst_start * 180.0 / M_PI << " deg)");
  CHECK(turning >= 10);
  CHECK(worst_start > 1.0 * M_PI / 180.0);
  CHECK(sum_mid < 0.05 * sum_start);  // measured 0.52 against 45.3 deg
  // Stamps still give each scan's start.
  const auto times = io::read_times(root / "on" / "times.txt");
  REQUIRE(times.size() == 121);
  CHECK(times[7] == Approx(0.7).margin(1e-9));
}

TEST_CASE("sim: fastlo_simulate rejects bad arguments", "[sim][program]") {
  SIM_REQUIRE_PROGRAM();
  const fs::path root = fastlo_test::tmp_dir("sim_cli_bad");
  CHECK(run("--out \"" + (root / "x").string() + "\" --sensor vlp16", root / "x.log") != 0);
  CHECK(run("--frames 3", root / "y.log") != 0);  // --out is required
  // A trajectory the world has no path for, or a walk at a run's speed: a clear message.
  const std::string out = "--out \"" + (root / "z").string() + "\" --frames 2 ";
  CHECK(run(out + "--world highway --trajectory zigzag", root / "z1.log") != 0);
  CHECK(slurp(root / "z1.log").find("--trajectory highway") != std::string::npos);
  CHECK(run(out + "--world campus --trajectory loop", root / "z2.log") != 0);
  CHECK(slurp(root / "z2.log").find("--trajectory walk") != std::string::npos);
  CHECK(run(out + "--trajectory walk", root / "z3.log") != 0);
  CHECK(run(out + "--world campus --speed 4", root / "z4.log") != 0);
  CHECK(slurp(root / "z4.log").find("0.5-2.5 m/s") != std::string::npos);
  CHECK(run(out + "--world moon", root / "z5.log") != 0);
}

TEST_CASE("sim: fastlo_simulate drives the highway and walks the campus", "[sim][program]") {
  SIM_REQUIRE_PROGRAM();
  const fs::path root = fastlo_test::tmp_dir("sim_cli_worlds");
  REQUIRE(run("--out \"" + (root / "h").string() +
                  "\" --world highway --speed 30 --frames 3 --seed 2 --threads 2",
              root / "h.log") == 0);
  CHECK(slurp(root / "h.log").find("highway") != std::string::npos);
  const auto hp = io::read_kitti_poses(root / "h" / "poses_lidar.txt");
  REQUIRE(hp.size() == 3);
  CHECK(hp[2].translation().x() == Approx(6.0).margin(1e-6));  // 30 m/s down the straight
  CHECK(std::abs(hp[2].translation().y()) < 1e-6);
  const auto scan = io::read_kitti_bin<PointXYZI>(root / "h" / "velodyne" / "000002.bin");
  CHECK(scan.size() > 60000);
  REQUIRE(run("--out \"" + (root / "c").string() +
                  "\" --world campus --sensor mid360 --frames 3 --seed 2",
              root / "c.log") == 0);
  CHECK(slurp(root / "c.log").find("walk") != std::string::npos);
  const auto tum = io::read_tum(root / "c" / "groundtruth.tum");
  REQUIRE(tum.size() == 3);
  CHECK(tum[2].pose.translation().norm() > 0.1);  // walking
  CHECK(tum[2].pose.translation().norm() < 0.4);
  const auto pts = io::read_ply<PointXYZIT>(root / "c" / "scans" / "000001.ply");
  CHECK(pts.size() > 2000);
  for (const auto& p : pts) {
    REQUIRE(p.time >= 0.1 - 1e-12);
    REQUIRE(p.time < 0.2);
  }
}
