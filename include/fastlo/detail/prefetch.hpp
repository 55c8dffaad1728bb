// SPDX-License-Identifier: MIT
#pragma once
/// detail::prefetch(p): ask the CPU to start loading the cache line at p. A hint only: it never
/// faults (p may be null or stale) and does nothing where the compiler has no such builtin.
/// The voxel tables use it to overlap the cache misses of probes whose keys are known early.

namespace fastlo::detail {

inline void prefetch(const void* p) {
#if defined(__GNUC__) || defined(__clang__)
  __builtin_prefetch(p);
#else
  (void)p;
#endif
}

}  // namespace fastlo::detail
