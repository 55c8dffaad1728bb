// SPDX-License-Identifier: MIT
#pragma once
/// A descriptor policy whose choice (Scan Context or LiDAR Iris) is made at run time, for the
/// example programs' --loop-closure.
///
/// fastlo::Slam<Point, Map, Kernel, Descriptor> fixes the descriptor at compile time. The
/// programs already compile 14 Slam types (2 maps x 7 kernels, chosen at run time by
/// select_run()); a second descriptor as a template argument would double that. This adapter
/// satisfies the descriptor-policy concept (loop/types.hpp) once and forwards to the chosen
/// policy, so one Slam type per map x kernel serves both methods:
///  - Descriptor is a std::variant of the two policies' descriptors;
///  - Key has the larger key size (LidarIris's 80); Scan Context's 20-value ring key fills the
///    head and the rest stays zero, so key distances, and hence the retrieval, are Scan
///    Context's (up to the float summation order; tests/unit/loop_descriptor_adapter.cpp).
/// Cost per keyframe: one variant dispatch; storage: a Scan Context descriptor's ~5 KB per
/// Iris keyframe on top of its ~86 KB.
#include <fastlo/core/types.hpp>
#include <fastlo/loop/lidar_iris.hpp>
#include <fastlo/loop/scan_context.hpp>
#include <fastlo/loop/types.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <variant>

namespace fastlo::app {

class LoopDescriptor {
 public:
  enum class Kind { kScanContext, kIris };

  static constexpr int kKeySize =
      std::max(loop::ScanContext::kKeySize, loop::LidarIris::kKeySize);

  struct Config {
    Kind kind = Kind::kScanContext;
    loop::ScanContext::Config scan_context{};
    loop::LidarIris::Config iris{};
    /// The chosen policy's accept_distance, filled in by the constructor (LoopDetector reads
    /// it here); set scan_context.accept_distance or iris.accept_distance instead.
    double accept_distance = loop::ScanContext::Config{}.accept_distance;
  };

  using Descriptor = std::variant<loop::ScanContext::Descriptor, loop::LidarIris::Descriptor>;
  using Key = Eigen::Matrix<float, kKeySize, 1>;

  LoopDescriptor() : LoopDescriptor(Config{}) {}
  explicit LoopDescriptor(const Config& config)
      : config_(config), scan_context_(config.scan_context), iris_(config.iris) {
    config_.accept_distance = config.kind == Kind::kIris ? config.iris.accept_distance
                                                         : config.scan_context.accept_distance;
  }

  const Config& config() const { return config_; }

  Descriptor compute(const Cloud& points_sensor_frame) const {
    if (config_.kind == Kind::kIris) return iris_.compute(points_sensor_frame);
    return scan_context_.compute(points_sensor_frame);
  }

  /// Both descriptors come from this policy, so they hold the same alternative.
  loop::Match compare(const Descriptor& query, const Descriptor& candidate) const {
    if (const auto* q = std::get_if<loop::LidarIris::Descriptor>(&query)) {
      if (const auto* c = std::get_if<loop::LidarIris::Descriptor>(&candidate))
        return iris_.compare(*q, *c);
    } else if (const auto* c = std::get_if<loop::ScanContext::Descriptor>(&candidate)) {
      return scan_context_.compare(std::get<loop::ScanContext::Descriptor>(query), *c);
    }
    return loop::Match{};  // mixed alternatives: no match (distance 1)
  }

  Key key(const Descriptor& d) const {
    Key k = Key::Zero();
    if (const auto* iris = std::get_if<loop::LidarIris::Descriptor>(&d)) {
      k.head<loop::LidarIris::kKeySize>() = iris_.key(*iris);
    } else {
      k.head<loop::ScanContext::kKeySize>() =
          scan_context_.key(std::get<loop::ScanContext::Descriptor>(d));
    }
    return k;
  }

 private:
  Config config_;
  loop::ScanContext scan_context_;
  loop::LidarIris iris_;
};

static_assert(loop::is_descriptor_policy_v<LoopDescriptor>);

}  // namespace fastlo::app
