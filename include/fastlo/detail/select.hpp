// SPDX-License-Identifier: MIT
#pragma once
/// Selection of the k-th smallest of non-negative doubles, the value std::nth_element finds,
/// without its data-dependent branches over the whole range.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

namespace fastlo::detail {

/// The k-th smallest (0-based, k < v.size()) of v, whose values are >= 0 and not NaN: exactly
/// the value std::nth_element(v.begin(), v.begin() + k, v.end()) puts at position k. A
/// non-negative double's bit pattern orders as its value, so its top bits (the exponent and
/// three mantissa bits: eight bins a binade) make a histogram in one pass; only the values in
/// the bin that holds the k-th are then selected among, in `scratch`. Residual magnitudes span
/// many binades, so that bin is a small share of them. v is not changed.
inline double kth_smallest(const std::vector<double>& v, std::size_t k,
                           std::vector<double>& scratch) {
  constexpr int kBins = 256;
  const auto key = [](double x) {
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    return static_cast<std::uint32_t>(bits >> 49);
  };
  std::uint32_t top = 0;
  for (const double x : v) top = std::max(top, key(x));
  // Bin 0 holds the largest values; values more than 32 binades below the largest share the
  // last bin (the order of the bins still follows the values').
  const auto bin = [&](double x) {
    return static_cast<int>(std::min<std::uint32_t>(kBins - 1, top - key(x)));
  };
  std::uint32_t count[kBins] = {};
  for (const double x : v) ++count[bin(x)];
  std::size_t below = 0;  // values in the bins of smaller values than bin b's
  int b = kBins - 1;
  while (below + count[b] <= k) below += count[b--];
  scratch.clear();
  for (const double x : v)
    if (bin(x) == b) scratch.push_back(x);
  const auto kth = scratch.begin() + static_cast<std::ptrdiff_t>(k - below);
  std::nth_element(scratch.begin(), kth, scratch.end());
  return *kth;
}

}  // namespace fastlo::detail
