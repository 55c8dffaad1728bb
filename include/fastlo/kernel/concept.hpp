// SPDX-License-Identifier: MIT
#pragma once
/// The robust-kernel concept. A kernel needs only a weight function of the absolute residual
/// (metres); adaptive kernels add an optional update() hook that the solver detects:
///
///   struct MyKernel {
///     double weight(double abs_residual) const;                   // required, IRLS weight >= 0
///     void update(const double* abs_residuals, std::size_t n,     // optional: called once per
///                 int iteration);                                 // GN iteration, before weights
///   };
///
/// iteration is 0 on the first Gauss-Newton iteration of a registration, so a kernel can tell
/// frames apart and warm-start across them. See docs/customization.md#robust-kernels.
#include <cstddef>
#include <type_traits>
#include <utility>

namespace fastlo::kernel {
namespace detail {
template <class K, class = void>
struct has_weight : std::false_type {};
template <class K>
struct has_weight<K, std::void_t<decltype(static_cast<double>(
                         std::declval<const K&>().weight(std::declval<double>())))>>
    : std::true_type {};
template <class K, class = void>
struct has_update : std::false_type {};
template <class K>
struct has_update<K, std::void_t<decltype(std::declval<K&>().update(
                         std::declval<const double*>(), std::declval<std::size_t>(),
                         std::declval<int>()))>> : std::true_type {};
}  // namespace detail

template <class K>
inline constexpr bool is_kernel_v = detail::has_weight<K>::value;
template <class K>
inline constexpr bool has_update_v = detail::has_update<K>::value;

template <class K>
constexpr void require_kernel() {
  static_assert(detail::has_weight<K>::value,
                "fastlo: a robust kernel needs 'double weight(double abs_residual) const' (see "
                "docs/customization.md#robust-kernels)");
}

/// Calls k.update(...) when the kernel has the hook; otherwise does nothing.
template <class K>
inline void maybe_update(K& k, const double* abs_residuals, std::size_t n, int iteration) {
  if constexpr (has_update_v<K>) {
    k.update(abs_residuals, n, iteration);
  } else {
    (void)k;
    (void)abs_residuals;
    (void)n;
    (void)iteration;
  }
}

}  // namespace fastlo::kernel
