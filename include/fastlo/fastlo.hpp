// SPDX-License-Identifier: MIT
#pragma once
/// Everything fastlo offers, in one include. Optional parallel parts (registration/
/// reduction_tbb.hpp, needs TBB) and the PKO reference reproduction (kernel/pko_reference.hpp)
/// are not included here.
#include <fastlo/version.hpp>

#include <fastlo/core/assert.hpp>
#include <fastlo/core/lie.hpp>
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>
#include <fastlo/core/voxel_key.hpp>

#include <fastlo/point/traits.hpp>
#include <fastlo/point/types.hpp>

#include <fastlo/preprocess/deskew.hpp>
#include <fastlo/preprocess/range_filter.hpp>
#include <fastlo/preprocess/voxel_downsample.hpp>

#include <fastlo/correspondence/concept.hpp>
#include <fastlo/correspondence/kdtree_plane.hpp>
#include <fastlo/correspondence/surfel_map.hpp>

#include <fastlo/kernel/cauchy.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/kernel/geman_mcclure.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/l2.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/kernel/tukey.hpp>
#include <fastlo/kernel/welsch.hpp>

#include <fastlo/registration/point_to_plane.hpp>
#include <fastlo/registration/result.hpp>

#include <fastlo/odometry/config.hpp>
#include <fastlo/odometry/free_space.hpp>
#include <fastlo/odometry/odometry.hpp>

#include <fastlo/loop/lidar_iris.hpp>
#include <fastlo/loop/loop_detector.hpp>
#include <fastlo/loop/pose_graph.hpp>
#include <fastlo/loop/scan_context.hpp>
#include <fastlo/loop/slam.hpp>
#include <fastlo/loop/types.hpp>

#include <fastlo/io/cloud.hpp>
#include <fastlo/io/error.hpp>
#include <fastlo/io/kitti.hpp>
#include <fastlo/io/pcd.hpp>
#include <fastlo/io/ply.hpp>
#include <fastlo/io/trajectory.hpp>

#include <fastlo/eval/ate.hpp>
#include <fastlo/eval/kitti_metric.hpp>
#include <fastlo/eval/matching.hpp>
#include <fastlo/eval/plot.hpp>
