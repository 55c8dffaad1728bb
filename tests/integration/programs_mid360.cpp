// SPDX-License-Identifier: MIT
// fastlo_mid360 end to end: real PCD scans of a parked vehicle, synthetic PLY / PCD sequences
// with and without per-point time, the loop-closure outputs, and its errors.
#include <fastlo/core/lie.hpp>
#include <fastlo/io/pcd.hpp>
#include <fastlo/io/ply.hpp>
#include <fastlo/io/trajectory.hpp>
#include <fastlo/point/types.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "programs_common.hpp"
#include "run_synthetic.hpp"
#include "test_data.hpp"

namespace fs = std::filesystem;
using namespace fastlo;
using fastlo_test::quote;
using fastlo_test::run_program;

namespace {

/// Both outputs, checked against each other.
std::vector<io::StampedPose> read_outputs(const fs::path& prefix) {
  const auto tum = io::read_tum(prefix.string() + ".tum");
  const auto kitti = io::read_kitti_poses(prefix.string() + ".kitti");
  REQUIRE(tum.size() == kitti.size());
  for (std::size_t i = 0; i < tum.size(); ++i)
    CHECK((tum[i].pose.matrix() - kitti[i].matrix()).cwiseAbs().maxCoeff() < 1e-6);
  return tum;
}

/// Writes n synthetic room scans moving by xi each into dir, as PLY without time (distort =
/// false) or as PCD with relative per-point times (distorted scans).
void write_room(const fs::path& dir, int n, const Vec6d& xi, bool with_time) {
  fs::create_directories(dir);
  app::synthetic::ScanParams sp;
  sp.distort = with_time;
  const auto scene = app::synthetic::room_scene();
  for (int k = 0; k < n; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "scan_%03d.%s", k, with_time ? "pcd" : "ply");
    if (with_time) {
      std::vector<PointXYZIT> pts;
      app::synthetic::scan(scene, k, xi, sp, [&](float x, float y, float z, double t) {
        pts.push_back({x, y, z, 10.0f, t});
      });
      io::write_pcd(dir / name, pts);
    } else {
      std::vector<PointXYZI> pts;
      app::synthetic::scan(scene, k, xi, sp, [&](float x, float y, float z, double) {
        pts.push_back({x, y, z, 10.0f});
      });
      io::write_ply(dir / name, pts);
    }
  }
}

}  // namespace

TEST_CASE("fastlo_mid360 on pjlab_static5 (parked vehicle): every pose within 2 cm, 0.1 deg",
          "[programs][mid360][real]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_mid360");
  FASTLO_REQUIRE_DATA(scans, "pcd/pjlab_static5");
  const fs::path dir = fastlo_test::tmp_dir("programs_mid360_pjlab");
  const fs::path cfg = fs::path(FASTLO_SOURCE_DIR) / "examples/config/mid360.yaml";
  for (const char* policy : {"surfel", "kdtree"}) {
    const auto r = run_program(bin,
                               quote(scans) + " --config " + quote(cfg) +
                                   " --correspondence " + policy + " -o " + policy + " -q",
                               dir);
    INFO(policy << "\nstdout:\n" << r.out << "stderr:\n" << r.err);
    REQUIRE(r.exit_code == 0);
    CHECK_THAT(r.out, Catch::StartsWith("frames=5 median_ms="));
    CHECK_THAT(r.out, Catch::Contains("\nwith_io: median_ms="));
    CHECK_THAT(r.out, Catch::Contains("\nstatus: first_frame=1 "));
    WARN("pjlab_static5 " << policy << ": " << r.out.substr(0, r.out.find("\nstatus")));
    const auto poses = read_outputs(dir / policy);
    REQUIRE(poses.size() == 5);
    for (std::size_t i = 1; i < poses.size(); ++i) {
      const SE3d d = se3::inverse(poses[0].pose) * poses[i].pose;
      INFO("pose " << i << ": " << d.translation().transpose() << " m, "
                   << se3::angle(d) * 180 / M_PI << " deg");
      CHECK(d.translation().norm() < 0.02);
      CHECK(se3::angle(d) * 180.0 / M_PI < 0.1);
      // The scans carry absolute per-point stamps, ~0.1 s apart: they become the pose stamps.
      CHECK(poses[i].stamp > 1e9);
      CHECK(poses[i].stamp - poses[i - 1].stamp == Approx(0.1).margin(0.01));
    }
  }
}

TEST_CASE("fastlo_mid360: PLY scans without a time field run without deskew",
          "[programs][mid360]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_mid360");
  const fs::path dir = fastlo_test::tmp_dir("programs_mid360_ply");
  Vec6d xi = Vec6d::Zero();
  xi(0) = 0.1;
  xi(5) = 0.4 * M_PI / 180.0;
  write_room(dir / "scans", 8, xi, false);
  const auto r = run_program(bin, quote(dir / "scans") + " -o out", dir);
  INFO("stdout:\n" << r.out << "stderr:\n" << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, Catch::Contains("no per-point time spread (all times equal): deskew off"));
  CHECK_THAT(r.out, Catch::StartsWith("frames=8 "));
  const auto poses = read_outputs(dir / "out");
  REQUIRE(poses.size() == 8);
  const SE3d truth = se3::exp(xi * 7.0);
  const SE3d err = se3::inverse(truth) * (se3::inverse(poses[0].pose) * poses[7].pose);
  CHECK(err.translation().norm() < 0.02);
  CHECK(se3::angle(err) * 180.0 / M_PI < 0.1);
  // Relative times: stamp = index * frame_period.
  for (std::size_t i = 0; i < poses.size(); ++i) CHECK(poses[i].stamp == Approx(0.1 * i));
}

TEST_CASE("fastlo_mid360: PCD scans with relative per-point time are deskewed",
          "[programs][mid360]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_mid360");
  const fs::path dir = fastlo_test::tmp_dir("programs_mid360_pcd");
  Vec6d xi = Vec6d::Zero();
  xi(0) = 0.25;  // 2.5 m/s: 25 cm of distortion per sweep without deskew
  xi(5) = 1.0 * M_PI / 180.0;
  write_room(dir / "scans", 10, xi, true);
  const auto r = run_program(bin, quote(dir / "scans") + " -o out", dir);
  INFO("stdout:\n" << r.out << "stderr:\n" << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.err, !Catch::Contains("deskew off"));
  CHECK_THAT(r.err, Catch::Contains("deskew on"));
  const auto poses = read_outputs(dir / "out");
  REQUIRE(poses.size() == 10);
  const SE3d truth = se3::exp(xi * 9.0);
  const SE3d err = se3::inverse(truth) * (se3::inverse(poses[0].pose) * poses[9].pose);
  INFO("error " << err.translation().transpose() << " m " << se3::angle(err) * 180 / M_PI
                << " deg");
  CHECK(err.translation().norm() < 0.03);
  CHECK(se3::angle(err) * 180.0 / M_PI < 0.15);
}

TEST_CASE("fastlo_mid360 --loop-closure: <prefix>_optimized.tum/.kitti beside the odometry's",
          "[programs][mid360][loop][sim]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_mid360");
  FASTLO_REQUIRE_PROGRAM(simulator, "fastlo_simulate");
  const fs::path dir = fastlo_test::tmp_dir("programs_mid360_loop");
  // 40 MID360-like scans of a drive: too short for a revisit (loop candidates are >= 50
  // keyframes old), so the optimised trajectory is the odometry's.
  auto r = run_program(simulator,
                       "--out seq --sensor mid360 --frames 40 --speed 8 --trajectory loop --seed 3",
                       dir);
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);

  r = run_program(bin, "seq/scans -o off -q", dir);
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("loops:") == std::string::npos);
  CHECK_FALSE(fs::exists(dir / "off_optimized.tum"));
  CHECK_FALSE(fs::exists(dir / "off_optimized.kitti"));
  const auto off = read_outputs(dir / "off");

  fs::create_directories(dir / "out");
  r = run_program(bin, "seq/scans --loop-closure iris -o out/lc", dir);
  INFO(r.out << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("\nloops: accepted=0 keyframes="));
  CHECK_THAT(r.err, Catch::Contains("fastlo_mid360: 0 loops (iris), optimised poses written to " +
                                    std::string("out/lc_optimized.tum/.kitti")));
  const auto odo = read_outputs(dir / "out/lc");
  const auto opt = read_outputs(dir / "out/lc_optimized");
  REQUIRE(off.size() == 40);
  REQUIRE(odo.size() == off.size());
  REQUIRE(opt.size() == off.size());
  for (std::size_t i = 0; i < off.size(); ++i) {
    INFO("frame " << i);
    // Same stamps in all three (index * frame_period: the simulator's point times are not
    // epoch-based), and with no loop the same poses.
    CHECK(odo[i].stamp == off[i].stamp);
    CHECK(opt[i].stamp == off[i].stamp);
    CHECK(off[i].stamp == Approx(0.1 * static_cast<double>(i)).margin(1e-9));
    CHECK((odo[i].pose.matrix() - off[i].pose.matrix()).cwiseAbs().maxCoeff() == 0.0);
    CHECK((opt[i].pose.matrix() - off[i].pose.matrix()).cwiseAbs().maxCoeff() < 1e-9);
  }
  CHECK(off.back().pose.translation().norm() > 20.0);  // it did move (~31 m)
}

TEST_CASE("fastlo_mid360 errors: one line naming the path, non-zero exit", "[programs][mid360]") {
  FASTLO_REQUIRE_PROGRAM(bin, "fastlo_mid360");
  const fs::path dir = fastlo_test::tmp_dir("programs_mid360_errors");
  SECTION("missing directory") {
    const auto r = run_program(bin, quote(dir / "nope"), dir);
    CHECK(r.exit_code == 1);
    CHECK(r.err == "fastlo_mid360: " + (dir / "nope").string() + ": no such directory\n");
  }
  SECTION("no scans") {
    fs::create_directories(dir / "empty");
    std::ofstream(dir / "empty" / "notes.txt") << "hello\n";
    const auto r = run_program(bin, quote(dir / "empty"), dir);
    CHECK(r.exit_code == 1);
    CHECK(r.err == "fastlo_mid360: " + (dir / "empty").string() +
                       ": no .ply or .pcd scans in the directory\n");
  }
  SECTION("a file of the wrong format") {
    fs::create_directories(dir / "bad");
    std::ofstream(dir / "bad" / "000.pcd") << "this is not a point cloud\n";
    const auto r = run_program(bin, quote(dir / "bad") + " -o out", dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::Contains("fastlo_mid360: " + (dir / "bad" / "000.pcd").string() +
                                      ": "));
    // Nothing read: empty trajectories are still written.
    CHECK(fs::exists(dir / "out.tum"));
  }
  SECTION("config with an unknown key") {
    const fs::path cfg = dir / "typo.yaml";
    std::ofstream(cfg) << "surfel_map:\n  voxel: 0.5\n";
    const auto r = run_program(bin, quote(dir) + " --config " + quote(cfg), dir);
    CHECK(r.exit_code == 1);
    CHECK_THAT(r.err, Catch::StartsWith("fastlo_mid360: " + cfg.string() +
                                        ": surfel_map.voxel: unknown key"));
  }
}
