// SPDX-License-Identifier: MIT
// PKO: the reference reproduction and our kernel on residuals from a known inlier/outlier
// mixture (80 % |N(0, 2 cm)|, 20 % U[0, 1 m], n = 5000): threshold band, weight separation,
// agreement of ours with the reference, determinism, warm start, schedule.
#include "kernel_mixture.hpp"

#include <fastlo/kernel/pko.hpp>
#include <fastlo/kernel/pko_reference.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <vector>

using namespace fastlo::kernel;
using fastlo_test::residual_mixture;

namespace {

constexpr double kSigma = 0.02;

template <class K>
void mean_weights(const K& k, const fastlo_test::Residuals& d, double& w_in, double& w_out) {
  double si = 0, so = 0;
  int ni = 0, no = 0;
  for (std::size_t i = 0; i < d.r.size(); ++i) {
    const double w = k.weight(d.r[i]);
    if (d.outlier[i]) {
      so += w;
      ++no;
    } else {
      si += w;
      ++ni;
    }
  }
  w_in = si / ni;
  w_out = so / no;
}

/// Index of a candidate alpha (exact match: both kernels draw from the same table).
int index_of(const std::vector<double>& c, double a) {
  for (std::size_t i = 0; i < c.size(); ++i)
    if (c[i] == a) return static_cast<int>(i);
  return -1;
}

}  // namespace

TEST_CASE("PKO tables: candidates and partition function", "[kernel][pko]") {
  // alpha_i = 0.1 + 9.9 (100^(i/100) - 1) / 99.
  CHECK(detail::pko_candidate(0, 100, 0.1, 10.0) == 0.1);
  CHECK(detail::pko_candidate(100, 100, 0.1, 10.0) == Approx(10.0).epsilon(1e-14));
  CHECK(detail::pko_candidate(50, 100, 0.1, 10.0) == Approx(1.0).epsilon(1e-14));  // 0.1 + 0.1 * 9
  // Huber: Z(a) = a + a ln(10 / a) in the continuum; the left Riemann sum with 0.01 steps over
  // 1001 nodes is within ~0.01 of it.
  for (double a : {0.5, 1.0, 4.0}) {
    const double z = detail::pko_partition<PkoHuberShape>(a, 10.0);
    CHECK(z == Approx(a + a * std::log(10.0 / a)).margin(0.012));
  }
  // Huber at alpha >= 10: w = 1 everywhere, 1001 nodes x 0.01.
  CHECK(detail::pko_partition<PkoHuberShape>(10.0, 10.0) == Approx(10.01).epsilon(1e-12));
  // Cauchy: a atan(10 / a) in the continuum.
  CHECK(detail::pko_partition<PkoCauchyShape>(1.0, 10.0) == Approx(std::atan(10.0)).margin(0.01));
}

TEST_CASE("PKO reference: threshold band and outlier suppression", "[kernel][pko]") {
  // Measured over seeds 1..20: threshold 0.20-0.32 sigma (mean 0.24); the JS criterion with the
  // weight-shaped Q matches the density height at 0 and so picks a sub-sigma Huber threshold
  // (docs/kernels.md). The band below leaves margin for the reference's 100-sample noise.
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const auto d = residual_mixture(5000, kSigma, 0.2, 1.0, seed);
    PkoReference k;
    k.update(d.r.data(), d.r.size(), 0);
    INFO("seed " << seed << " alpha " << k.alpha() << " s " << k.scale());
    CHECK(k.threshold() > 0.1 * kSigma);
    CHECK(k.threshold() < 0.6 * kSigma);
    // std(r)/6 of the mixture: mean 0.8 sigma sqrt(2/pi) + 0.2 * 0.5 = 0.112766,
    // E r^2 = 0.8 sigma^2 + 0.2 / 3 = 0.066987, std = 0.232961, s = 0.038827.
    CHECK(k.scale() == Approx(0.038827).epsilon(0.06));
    double wi, wo;
    mean_weights(k, d, wi, wo);
    CHECK(wo < 0.3 * wi);
  }
}

TEST_CASE("PKO (ours): threshold band, outlier suppression, inlier sigma", "[kernel][pko]") {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    const auto d = residual_mixture(5000, kSigma, 0.2, 1.0, seed);
    Pko k;
    k.update(d.r.data(), d.r.size(), 0);
    INFO("seed " << seed << " alpha " << k.alpha() << " s " << k.scale());
    // Measured 0.222-0.240 sigma on seeds 1..20 (the reference: 0.20-0.32); outlier/inlier mean
    // weight ratio <= 0.079, inlier sigma within 3.6 %.
    CHECK(k.threshold() > 0.18 * kSigma);
    CHECK(k.threshold() < 0.30 * kSigma);
    CHECK(k.inlier_sigma() == Approx(kSigma).epsilon(0.05));
    double wi, wo;
    mean_weights(k, d, wi, wo);
    CHECK(wo < 0.15 * wi);
    CHECK(k.last_stats().cold);
    CHECK(k.last_stats().samples == 5000);
  }
}

TEST_CASE("PKO Cauchy variant suppresses outliers too", "[kernel][pko]") {
  const auto d = residual_mixture(5000, kSigma, 0.2, 1.0, 3);
  PkoCauchy k;
  k.update(d.r.data(), d.r.size(), 0);
  PkoReferenceCauchy ref;
  ref.update(d.r.data(), d.r.size(), 0);
  INFO("ours " << k.threshold() << " ref " << ref.threshold());
  CHECK(k.threshold() > 0.1 * kSigma);
  CHECK(k.threshold() < 2.0 * kSigma);
  CHECK(k.threshold() / ref.threshold() == Approx(1.0).margin(0.5));
  double wi, wo;
  mean_weights(k, d, wi, wo);
  CHECK(wo < 0.3 * wi);
}

TEST_CASE("PKO (ours) agrees with the reference", "[kernel][pko]") {
  for (double out : {0.1, 0.2, 0.4}) {
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      const auto d = residual_mixture(5000, kSigma, out, 1.0, seed);
      Pko ours;
      ours.update(d.r.data(), d.r.size(), 0);
      PkoReference ref;
      ref.update(d.r.data(), d.r.size(), 0);
      PkoReferenceConfig every;
      every.sample_size = 5000;  // the reference's algorithm on every residual
      PkoReference ref_every(every);
      ref_every.update(d.r.data(), d.r.size(), 0);
      INFO("out " << out << " seed " << seed << " ours " << ours.alpha() << " ref "
                  << ref.alpha() << " ref(all) " << ref_every.alpha());
      CHECK(ours.scale() == Approx(ref.scale()).epsilon(1e-12));
      // Same algorithm on the same data: within one candidate step (~4.7 %) of the reference
      // run on all 5000 residuals (measured: identical on all 12 cases).
      const auto& c = ours.candidates();
      CHECK(std::abs(index_of(c, ours.alpha()) - index_of(c, ref_every.alpha())) <= 1);
      // Against the 100-sample reference: ratio measured 0.50-1.10. Its 100-sample EM lands in
      // either of two local optima of the mixture likelihood, up to 2x apart in alpha.
      CHECK(ours.alpha() / ref.alpha() > 0.4);
      CHECK(ours.alpha() / ref.alpha() < 2.5);
    }
  }
}

TEST_CASE("PKO is deterministic: same input, bit-identical alpha", "[kernel][pko]") {
  const auto d = residual_mixture(5000, kSigma, 0.2, 1.0, 11);
  Pko a, b;
  a.update(d.r.data(), d.r.size(), 0);
  b.update(d.r.data(), d.r.size(), 0);
  const double aa = a.alpha(), ab = b.alpha();
  CHECK(std::memcmp(&aa, &ab, sizeof(double)) == 0);
  CHECK(a.threshold() == b.threshold());
  CHECK(a.mixture().var[0] == b.mixture().var[0]);
  // A copy shares the tables and reproduces the next frame identically.
  Pko c = a;
  const auto d2 = residual_mixture(5000, kSigma * 1.05, 0.2, 1.0, 12);
  a.update(d2.r.data(), d2.r.size(), 0);
  c.update(d2.r.data(), d2.r.size(), 0);
  CHECK(a.alpha() == c.alpha());
  PkoReference r1, r2;
  r1.update(d.r.data(), d.r.size(), 0);
  r2.update(d.r.data(), d.r.size(), 0);
  CHECK(r1.alpha() == r2.alpha());
}

TEST_CASE("PKO warm start converges to the cold-start alpha", "[kernel][pko]") {
  // Consecutive similar frames (inlier sigma drifting 3 % per frame, 20 % and 40 % outliers):
  // the warm kernel spends 8 EM iterations and ~13 JS evaluations per frame and lands within
  // one candidate of a cold fit of the same frame.
  for (double out : {0.2, 0.4}) {
    for (double sigma : {0.02, 0.05}) {
      Pko warm;
      for (int f = 0; f < 8; ++f) {
        const auto d = residual_mixture(5000, sigma * (1.0 + 0.03 * f), out, 1.0, 200 + f);
        warm.update(d.r.data(), d.r.size(), 0);
        Pko cold;
        cold.update(d.r.data(), d.r.size(), 0);
        INFO("out " << out << " sigma " << sigma << " frame " << f << " warm " << warm.alpha()
                    << " cold " << cold.alpha());
        const auto& c = warm.candidates();
        CHECK(std::abs(index_of(c, warm.alpha()) - index_of(c, cold.alpha())) <= 1);
        if (f > 0) {
          CHECK_FALSE(warm.last_stats().cold);
          CHECK(warm.last_stats().em_iterations <= warm.config().em_warm_iterations);
          CHECK(warm.last_stats().candidates_evaluated < 30);
        }
      }
    }
  }
}

TEST_CASE("PKO schedule: refit at iteration 0 and on a spread change only", "[kernel][pko]") {
  const auto d = residual_mixture(5000, kSigma, 0.2, 1.0, 21);
  Pko k;
  k.update(d.r.data(), d.r.size(), 0);
  const double s0 = k.scale();
  const double a0 = k.alpha();
  CHECK(k.last_stats().refit);
  // Iteration 1 with the same spread: no refit, alpha and s kept.
  k.update(d.r.data(), d.r.size(), 1);
  CHECK_FALSE(k.last_stats().refit);
  CHECK(k.alpha() == a0);
  // Iteration 2 with residuals halved: spread changed by 50 % > 25 %, refit, s kept (the
  // reference keeps s from the first iteration too).
  std::vector<double> half(d.r);
  for (double& v : half) v *= 0.5;
  k.update(half.data(), half.size(), 2);
  CHECK(k.last_stats().refit);
  CHECK(k.scale() == s0);
  // A new frame (iteration 0) recomputes s.
  k.update(half.data(), half.size(), 0);
  CHECK(k.scale() == Approx(0.5 * s0).epsilon(1e-12));
  // The reference refits on every iteration and keeps s.
  PkoReference ref;
  ref.update(d.r.data(), d.r.size(), 0);
  const double rs = ref.scale();
  ref.update(half.data(), half.size(), 1);
  CHECK(ref.scale() == rs);
}

TEST_CASE("PKO weight equals Huber's at the chosen threshold", "[kernel][pko]") {
  const auto d = residual_mixture(2000, kSigma, 0.2, 1.0, 5);
  Pko k;
  k.update(d.r.data(), d.r.size(), 0);
  const double c = k.alpha() * k.scale();
  CHECK(k.threshold() == c);
  for (double r : {0.0, 0.5 * c, c, 2.0 * c, 1.0}) {
    const double expected = r <= c ? 1.0 : c / r;
    CHECK(k.weight(r) == Approx(expected).epsilon(1e-15));
  }
}

TEST_CASE("PKO edge cases keep a finite, valid kernel", "[kernel][pko]") {
  Pko k;
  CHECK(k.threshold() == Approx(0.1));  // initial_threshold before any update
  // Too few residuals: ignored.
  const double few[3] = {0.1, 0.2, 0.3};
  k.update(few, 3, 0);
  CHECK_FALSE(k.last_stats().refit);
  CHECK(k.threshold() == Approx(0.1));
  // All-zero residuals: s floors at 1e-6, the weight stays in [0, 1].
  std::vector<double> zeros(100, 0.0);
  k.update(zeros.data(), zeros.size(), 0);
  CHECK(std::isfinite(k.alpha()));
  CHECK(k.weight(0.0) == 1.0);
  CHECK(k.weight(1.0) >= 0.0);
  // Non-finite residuals are dropped from the fit and do not poison the spread.
  auto d = residual_mixture(1000, kSigma, 0.2, 1.0, 8);
  Pko clean;
  clean.update(d.r.data(), d.r.size(), 0);
  d.r[10] = std::nan("");
  Pko dirty;
  dirty.update(d.r.data(), d.r.size(), 0);  // the spread is NaN: update ignored
  CHECK(std::isfinite(dirty.threshold()));
  CHECK_FALSE(dirty.last_stats().refit);
}
