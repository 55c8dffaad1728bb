// SPDX-License-Identifier: MIT
#pragma once
/// Range crop: keep points whose distance from the sensor lies in [min_range, max_range].
/// Non-finite points are always dropped.
#include <fastlo/point/traits.hpp>

#include <cmath>
#include <vector>

namespace fastlo::preprocess {

struct RangeConfig {
  double min_range = 0.0;
  double max_range = 1e9;
};

/// True when p is finite and its range is within cfg (compares squared ranges: no sqrt).
template <class P>
inline bool in_range(const P& p, const RangeConfig& cfg) {
  const double x = point::x(p), y = point::y(p), z = point::z(p);
  const double r2 = x * x + y * y + z * z;
  // NaN fails both comparisons; Inf fails the upper bound.
  return r2 >= cfg.min_range * cfg.min_range && r2 <= cfg.max_range * cfg.max_range;
}

/// Appends to out (cleared first) the points of in that pass in_range, in their input order.
template <class P>
void range_crop(const std::vector<P>& in, const RangeConfig& cfg, std::vector<P>& out) {
  point::require_point<P>();
  out.clear();
  out.reserve(in.size());
  for (const P& p : in)
    if (in_range(p, cfg)) out.push_back(p);
}

template <class P>
std::vector<P> range_crop(const std::vector<P>& in, const RangeConfig& cfg) {
  std::vector<P> out;
  range_crop(in, cfg, out);
  return out;
}

}  // namespace fastlo::preprocess
