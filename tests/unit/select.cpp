// SPDX-License-Identifier: MIT
// detail::kth_smallest: the value std::nth_element selects, for residual-like data, ties,
// zeros, infinities and values spanning more binades than its histogram.
#include <fastlo/detail/select.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace {

double by_nth_element(std::vector<double> v, std::size_t k) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// splitmix64 in [0, 1).
struct Rng {
  std::uint64_t s;
  double uniform() {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * (1.0 / 9007199254740992.0);
  }
};

}  // namespace

TEST_CASE("select: kth_smallest is the value nth_element selects", "[select]") {
  Rng rng{3};
  std::vector<double> scratch;
  for (int trial = 0; trial < 200; ++trial) {
    const std::size_t n = 1 + static_cast<std::size_t>(rng.uniform() * 3000);
    std::vector<double> v(n);
    for (double& x : v) {
      const double u = rng.uniform();
      // |residual|-like: mostly a few mm to cm, some far out, some exact zeros and ties,
      // some 40 binades down.
      x = u < 0.05   ? 0.0
          : u < 0.10 ? 0.01
          : u < 0.15 ? 1e-14 * rng.uniform()
          : u < 0.20 ? 5.0 * rng.uniform()
                     : 0.03 * std::abs(std::log(rng.uniform() + 1e-300)) * 0.3;
    }
    if (trial % 10 == 0) v[0] = std::numeric_limits<double>::infinity();
    const std::vector<double> before = v;
    for (const std::size_t k : {std::size_t{0}, n / 2, n - 1, n / 3}) {
      CAPTURE(trial, n, k);
      CHECK(fastlo::detail::kth_smallest(v, k, scratch) == by_nth_element(v, k));
    }
    CHECK(v == before);
  }
}
