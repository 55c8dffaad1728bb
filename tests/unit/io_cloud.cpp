// SPDX-License-Identifier: MIT
#include <fastlo/io/cloud.hpp>

#include "io_helpers.hpp"
#include "test_data.hpp"

#include <catch2/catch.hpp>

#include <string>
#include <typeinfo>
#include <vector>

using namespace fastlo;
using fastlo_test::require_io_error;

TEST_CASE("read_cloud dispatches on the extension", "[io]") {
  const auto dir = fastlo_test::tmp_dir("io_cloud");
  const std::vector<PointXYZIT> pts = {{1.f, 2.f, 3.f, 4.f, 0.5}, {-1.f, -2.f, -3.f, 0.f, 0.25}};
  io::write_kitti_bin(dir / "a.bin", pts);
  io::write_ply(dir / "a.PLY", pts);
  io::write_pcd(dir / "a.Pcd", pts, false);
  for (const char* name : {"a.bin", "a.PLY", "a.Pcd"}) {
    INFO(name);
    io::ReadStats st;
    const auto back = io::read_cloud(dir / name, {}, &st);
    REQUIRE(back.size() == 2);
    CHECK(st.points_in_file == 2);
    CHECK(back[1].z == -3.f);
    CHECK(back[0].intensity == 4.f);
    // KITTI .bin has no time field.
    CHECK(back[0].time == (std::string(name) == "a.bin" ? 0.0 : 0.5));
  }
  io::detail::write_file(dir / "a.las", "x");
  require_io_error([&] { io::read_cloud(dir / "a.las"); }, dir / "a.las",
                   {"unknown point cloud extension '.las'"});
  require_io_error([&] { io::read_cloud<PointXYZ>(dir / "noext"); }, dir / "noext",
                   {"unknown point cloud extension ''"});
}

TEST_CASE("read_cloud on the real data", "[io]") {
  FASTLO_REQUIRE_DATA(kitti, "kitti/real6/velodyne/000003.bin");
  FASTLO_REQUIRE_DATA(ply, "pairs/small_gicp/target.ply");
  FASTLO_REQUIRE_DATA(pcd, "pcd/pjlab_static5/2021-10-26-16-21-29-868.pcd");
  CHECK(io::read_cloud<PointXYZI>(kitti).size() == 124167);
  CHECK(io::read_cloud<PointXYZ>(ply).size() == 69088);
  CHECK(io::read_cloud(pcd).size() == 80748);
}

TEMPLATE_TEST_CASE("every reader and writer works with every point type", "[io]", PointXYZ,
                   PointXYZI, PointXYZIT, Eigen::Vector3f, Eigen::Vector3d) {
  using P = TestType;
  // One directory per point type: ctest runs the five cases in parallel, and tmp_dir() empties
  // the directory it returns (one case read another's half-written a.ply in CI).
  const auto dir = fastlo_test::tmp_dir(std::string("io_cloud_types_") + typeid(P).name());
  std::vector<P> pts;
  for (int i = 0; i < 5; ++i) {
    P p = point::make<P>(0.5f * i, -1.f - i, 2.25f);
    point::set_intensity(p, 3.f * i);
    point::set_time(p, 0.01 * i);
    pts.push_back(p);
  }
  auto check = [&](const std::vector<P>& back) {
    REQUIRE(back.size() == pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      CHECK(point::position(back[i]) == point::position(pts[i]));
      CHECK(point::intensity(back[i]) == point::intensity(pts[i]));
    }
  };
  io::write_kitti_bin(dir / "a.bin", pts);
  check(io::read_kitti_bin<P>(dir / "a.bin"));
  for (bool binary : {true, false}) {
    io::write_ply(dir / "a.ply", pts, binary);
    io::write_pcd(dir / "a.pcd", pts, binary);
    for (const char* f : {"a.ply", "a.pcd"}) {
      const auto back = io::read_cloud<P>(dir / f);
      check(back);
      for (std::size_t i = 0; i < pts.size(); ++i) CHECK(point::time(back[i]) == point::time(pts[i]));
    }
  }
}
