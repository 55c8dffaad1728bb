// SPDX-License-Identifier: MIT
// Every public header, with its templates instantiated for every policy combination and point
// type a user can pick: the unit that scripts/compile_matrix.sh checks under g++ -std=c++20
// (the test units are checked there with clang++ -std=c++17; the full builds are g++ C++17 and
// clang++ C++20). Compiled with the tests' warning flags; never linked or run: the functions
// below exist only to instantiate.
#include <fastlo/fastlo.hpp>
#include <fastlo/kernel/pko_reference.hpp>
#if __has_include(<tbb/parallel_for.h>)
#include <fastlo/registration/reduction_tbb.hpp>
#define FASTLO_HAVE_TBB 1
#endif

#include <string>
#include <vector>

namespace fastlo {

// Odometry: every map x kernel (the solver, the map and the kernel hooks), and every point type.
#define FASTLO_ODOMETRY_FOR_MAP(M)                                  \
  template class Odometry<PointXYZI, correspondence::M, kernel::L2>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::Huber>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::Cauchy>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::GemanMcClure>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::Tukey>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::Welsch>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::Pko>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::PkoCauchy>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::PkoReference>; \
  template class Odometry<PointXYZI, correspondence::M, kernel::PkoReferenceCauchy>;
FASTLO_ODOMETRY_FOR_MAP(SurfelMap)
FASTLO_ODOMETRY_FOR_MAP(KdTreePlaneMap)
#undef FASTLO_ODOMETRY_FOR_MAP
template class Odometry<PointXYZ>;
template class Odometry<PointXYZIT>;

template class Slam<PointXYZIT, correspondence::SurfelMap, kernel::Huber, loop::ScanContext>;
template class Slam<PointXYZIT, correspondence::KdTreePlaneMap, kernel::Pko, loop::LidarIris>;
template class loop::LoopDetector<loop::ScanContext>;
template class loop::LoopDetector<loop::LidarIris>;

namespace compile_check {

template <class P>
void io_and_preprocess(const std::vector<P>& pts) {
  const std::string path = "unused";
  (void)io::read_kitti_bin<P>(path);
  (void)io::read_ply<P>(path);
  (void)io::read_pcd<P>(path);
  (void)io::read_cloud<P>(path);
  io::write_kitti_bin(path, pts);
  io::write_ply(path, pts, true);
  io::write_pcd(path, pts, true);
  preprocess::RangeConfig rc;
  (void)preprocess::range_crop(pts, rc);
  (void)preprocess::voxel_downsample(pts, 0.5);
}

void everything() {
  io_and_preprocess(std::vector<PointXYZ>{});
  io_and_preprocess(std::vector<PointXYZI>{});
  io_and_preprocess(std::vector<PointXYZIT>{});
  Cloud cloud;
  PointToPlaneIcp<> icp;
  correspondence::SurfelMap surfels;
  correspondence::KdTreePlaneMap kd;
  kernel::Pko pko;
  (void)icp.align(cloud, surfels, pko, SE3d::Identity());
  (void)icp.align(cloud, kd, pko, SE3d::Identity());
#ifdef FASTLO_HAVE_TBB
  PointToPlaneIcp<TbbReduction> icp_tbb;
  (void)icp_tbb.align(cloud, kd, pko, SE3d::Identity());
#endif
  const std::vector<io::IndexedPose> indexed;
  const std::vector<io::StampedPose> stamped;
  const std::vector<SE3d> poses;
  (void)eval::match_by_index(poses, indexed);
  (void)eval::match_by_stamp(stamped, stamped, 0.01);
}

}  // namespace compile_check
}  // namespace fastlo
