// SPDX-License-Identifier: MIT
#pragma once
/// Optional parallel reduction for PointToPlaneIcp, with oneTBB (libtbb-dev). Not included by
/// fastlo.hpp: include it and link TBB::tbb yourself.
///
/// Chunks are processed in parallel but each chunk's partial sums are written to its own slot
/// and added in chunk order by the solver, so results are bit-identical to SequentialReduction
/// for any number of threads.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cstddef>

namespace fastlo {

struct TbbReduction {
  template <class F>
  void for_each_chunk(std::size_t n, F&& f) const {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        for (std::size_t i = r.begin(); i != r.end(); ++i) f(i);
                      },
                      tbb::simple_partitioner());
  }
};

}  // namespace fastlo
