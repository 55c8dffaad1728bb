// SPDX-License-Identifier: MIT
#pragma once
/// A correspondence map's content revision (correspondence/concept.hpp, `revision()`): a number
/// unique in the process, renewed by every change of the map, so that a solver can tell whether
/// the match caches it filled against a map still describe it (PointToPlaneIcp::Caches).
#include <atomic>
#include <cstdint>

namespace fastlo::detail {

class MapRevision {
 public:
  MapRevision() noexcept : value_(next()) {}
  // A copy holds the same content, so the same revision; a moved-from map does not.
  MapRevision(const MapRevision&) noexcept = default;
  MapRevision& operator=(const MapRevision&) noexcept = default;
  MapRevision(MapRevision&& o) noexcept : value_(o.value_) { o.renew(); }
  MapRevision& operator=(MapRevision&& o) noexcept {
    value_ = o.value_;
    o.renew();
    return *this;
  }
  ~MapRevision() = default;

  void renew() noexcept { value_ = next(); }
  std::uint64_t value() const noexcept { return value_; }

 private:
  static std::uint64_t next() noexcept {
    static std::atomic<std::uint64_t> counter{0};
    return counter.fetch_add(1, std::memory_order_relaxed) + 1;
  }
  std::uint64_t value_;
};

}  // namespace fastlo::detail
