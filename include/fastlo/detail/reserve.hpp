// SPDX-License-Identifier: MIT
#pragma once
/// detail::reserve_touched(v, k, fill): grow v's capacity to at least k elements and write every
/// element up to k once, so that the pages behind them are mapped now. reserve() alone only
/// allocates: the first write to each 4 KiB page then faults in the middle of a frame, and a
/// fault costs ~10 us on a virtual machine (docs/benchmarks.md, "Frames that stall"). v's
/// elements are kept; the ones written past its size are destroyed again.

#include <cstddef>

namespace fastlo::detail {

template <class V>
void reserve_touched(V& v, std::size_t k, const typename V::value_type& fill) {
  const std::size_t n0 = v.size();
  if (k <= n0) return;
  v.reserve(k);
  v.resize(k, fill);
  v.resize(n0);
}

}  // namespace fastlo::detail
