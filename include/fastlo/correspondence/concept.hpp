// SPDX-License-Identifier: MIT
#pragma once
/// The correspondence-policy concept: what a map must offer to the registration solver.
///
///   class MyMap {
///    public:
///     struct Config { ... };                                   // plain aggregate
///     explicit MyMap(const Config& = {});
///     void insert(const fastlo::Cloud& world_points, const fastlo::Vec3d& sensor_origin);
///     bool match(const fastlo::Vec3f& world_query, fastlo::PlaneMatch& out) const;
///     std::size_t size() const;                                // stored points or voxels
///     bool empty() const;
///     void clear();
///   };
///
/// insert() adds a keyframe's points (world frame) and prunes what lies beyond the configured
/// radius of sensor_origin. match() is const, thread-safe for concurrent readers, allocates
/// nothing, and returns the best local plane near the query (or false). See
/// docs/customization.md#correspondence-policies.
///
/// Optional: a nested trivially copyable, default-constructible `MatchCache` and
///     bool match(const fastlo::Vec3f&, fastlo::PlaneMatch&, MatchCache&) const;
/// that gives the answer of match(q, out) while using, and updating, what the cache keeps from
/// the previous query of the same source point. PointToPlaneIcp keeps one default-constructed
/// cache per source point for the length of one align() call (the map does not change
/// meanwhile), so a map can start each Gauss-Newton iteration's search from the last one's;
/// with PointToPlaneIcp::Caches::kKeepSameMap also across the align() calls of one frame (the
/// odometry's retries and deskew refinements), whose points may start anywhere.
/// Optional with it: `std::uint64_t revision() const`, renewed by every change of the map
/// (detail::MapRevision); a solver then keeps caches only while it is unchanged.
#include <fastlo/core/plane.hpp>
#include <fastlo/core/types.hpp>

#include <cstdint>
#include <type_traits>
#include <utility>

namespace fastlo::correspondence {
namespace detail {
template <class M, class = void>
struct has_match : std::false_type {};
template <class M>
struct has_match<M, std::void_t<decltype(std::declval<const M&>().match(
                        std::declval<const Vec3f&>(), std::declval<PlaneMatch&>()))>>
    : std::is_same<decltype(std::declval<const M&>().match(std::declval<const Vec3f&>(),
                                                           std::declval<PlaneMatch&>())),
                   bool> {};
template <class M, class = void>
struct has_match_cache : std::false_type {};
template <class M>
struct has_match_cache<M, std::void_t<typename M::MatchCache,
                                      decltype(std::declval<const M&>().match(
                                          std::declval<const Vec3f&>(),
                                          std::declval<PlaneMatch&>(),
                                          std::declval<typename M::MatchCache&>()))>>
    : std::bool_constant<std::is_trivially_copyable_v<typename M::MatchCache> &&
                         std::is_default_constructible_v<typename M::MatchCache>> {};
template <class M, class = void>
struct has_revision : std::false_type {};
template <class M>
struct has_revision<M, std::void_t<decltype(std::declval<const M&>().revision())>>
    : std::is_convertible<decltype(std::declval<const M&>().revision()), std::uint64_t> {};
template <class M, class = void>
struct has_insert : std::false_type {};
template <class M>
struct has_insert<M, std::void_t<decltype(std::declval<M&>().insert(
                         std::declval<const Cloud&>(), std::declval<const Vec3d&>()))>>
    : std::true_type {};
template <class M, class = void>
struct has_config : std::false_type {};
template <class M>
struct has_config<M, std::void_t<typename M::Config>> : std::true_type {};
}  // namespace detail

template <class M>
inline constexpr bool is_map_v =
    detail::has_match<M>::value && detail::has_insert<M>::value && detail::has_config<M>::value;

/// True when M offers the cached match overload (see the top of this file).
template <class M>
inline constexpr bool has_match_cache_v = detail::has_match_cache<M>::value;

/// True when M offers `std::uint64_t revision() const`: a number that changes whenever the map
/// does (and differs between maps), so that kept match caches can be checked against it.
template <class M>
inline constexpr bool has_revision_v = detail::has_revision<M>::value;

/// Checked once at each entry point that takes a map policy.
template <class M>
constexpr void require_map() {
  static_assert(detail::has_config<M>::value,
                "fastlo: a correspondence policy needs a nested Config aggregate (see "
                "docs/customization.md#correspondence-policies)");
  static_assert(detail::has_match<M>::value,
                "fastlo: a correspondence policy needs 'bool match(const Vec3f&, PlaneMatch&) "
                "const' (see docs/customization.md#correspondence-policies)");
  static_assert(detail::has_insert<M>::value,
                "fastlo: a correspondence policy needs 'void insert(const Cloud&, const Vec3d&)' "
                "(see docs/customization.md#correspondence-policies)");
}

}  // namespace fastlo::correspondence
