// SPDX-License-Identifier: MIT
// The fixed robust kernels: weight(0) = 1, non-increasing, in [0, 1], the formulas at chosen
// points (expected values worked out by hand), and the detected update hook.
#include <fastlo/kernel/cauchy.hpp>
#include <fastlo/kernel/concept.hpp>
#include <fastlo/kernel/geman_mcclure.hpp>
#include <fastlo/kernel/huber.hpp>
#include <fastlo/kernel/l2.hpp>
#include <fastlo/kernel/pko.hpp>
#include <fastlo/kernel/pko_reference.hpp>
#include <fastlo/kernel/tukey.hpp>
#include <fastlo/kernel/welsch.hpp>

#include <catch2/catch.hpp>

#include <cmath>

using namespace fastlo::kernel;

TEMPLATE_TEST_CASE("kernel weights are 1 at 0, in [0, 1] and non-increasing", "[kernel]", L2, Huber,
                   Cauchy, GemanMcClure, Tukey, Welsch, Pko, PkoCauchy, PkoReference) {
  static_assert(is_kernel_v<TestType>, "every shipped kernel satisfies the concept");
  const TestType k{};
  CHECK(k.weight(0.0) == 1.0);
  double prev = k.weight(0.0);
  for (int i = 1; i <= 3000; ++i) {
    const double r = 1e-4 * i * i / 3.0;  // 0 .. 300 m, dense near 0
    const double w = k.weight(r);
    CHECK(w >= 0.0);
    CHECK(w <= 1.0);
    CHECK(w <= prev);
    prev = w;
  }
}

TEST_CASE("kernel formulas at chosen points", "[kernel]") {
  SECTION("L2") {
    const L2 k;
    CHECK(k.weight(0.7) == 1.0);
    CHECK(k.weight(1e6) == 1.0);
  }
  SECTION("Huber: 1 inside delta, delta / r beyond") {
    const Huber k(Huber::Config{0.2});
    CHECK(k.weight(0.1) == 1.0);
    CHECK(k.weight(0.2) == 1.0);
    CHECK(k.weight(0.4) == Approx(0.5).epsilon(1e-15));
    CHECK(k.weight(1.0) == Approx(0.2).epsilon(1e-15));
    CHECK(Huber{}.weight(0.25) == Approx(0.4).epsilon(1e-15));  // default delta 0.1 m
  }
  SECTION("Cauchy: c^2 / (c^2 + r^2)") {
    const Cauchy k(Cauchy::Config{0.1});
    CHECK(k.weight(0.1) == Approx(0.5).epsilon(1e-15));
    CHECK(k.weight(0.3) == Approx(0.1).epsilon(1e-14));  // 0.01 / 0.1
    CHECK(k.weight(0.05) == Approx(0.8).epsilon(1e-15));  // 0.01 / 0.0125
  }
  SECTION("Geman-McClure: (c^2 / (c^2 + r^2))^2") {
    const GemanMcClure k(GemanMcClure::Config{0.1});
    CHECK(k.weight(0.1) == Approx(0.25).epsilon(1e-15));
    CHECK(k.weight(0.3) == Approx(0.01).epsilon(1e-14));
    CHECK(k.weight(0.05) == Approx(0.64).epsilon(1e-15));
  }
  SECTION("Tukey: (1 - (r/c)^2)^2 inside c, 0 beyond") {
    const Tukey k(Tukey::Config{0.2});
    CHECK(k.weight(0.1) == Approx(0.5625).epsilon(1e-15));  // (1 - 1/4)^2
    CHECK(k.weight(0.2) == 0.0);
    CHECK(k.weight(0.5) == 0.0);
    CHECK(k.weight(0.04) == Approx(0.9216).epsilon(1e-15));  // (1 - 0.04)^2
  }
  SECTION("Welsch: exp(-(r/c)^2 / 2)") {
    const Welsch k(Welsch::Config{0.1});
    CHECK(k.weight(0.1) == Approx(std::exp(-0.5)).epsilon(1e-15));
    CHECK(k.weight(0.2) == Approx(std::exp(-2.0)).epsilon(1e-15));
  }
}

TEST_CASE("kernel configs reject non-positive scales with a message", "[kernel]") {
  CHECK_THROWS_WITH(Huber(Huber::Config{0.0}), Catch::Contains("huber.hpp") && Catch::Contains("delta"));
  CHECK_THROWS_AS(Cauchy(Cauchy::Config{-1.0}), fastlo::InvariantError);
  CHECK_THROWS_AS(GemanMcClure(GemanMcClure::Config{0.0}), fastlo::InvariantError);
  CHECK_THROWS_AS(Tukey(Tukey::Config{0.0}), fastlo::InvariantError);
  CHECK_THROWS_AS(Welsch(Welsch::Config{0.0}), fastlo::InvariantError);
  Pko::Config bad;
  bad.alpha_min = 0.0;
  CHECK_THROWS_WITH(Pko(bad), Catch::Contains("pko.hpp"));
}

TEST_CASE("the update hook is detected on adaptive kernels only", "[kernel]") {
  STATIC_REQUIRE(has_update_v<Pko>);
  STATIC_REQUIRE(has_update_v<PkoCauchy>);
  STATIC_REQUIRE(has_update_v<PkoReference>);
  STATIC_REQUIRE_FALSE(has_update_v<Huber>);
  STATIC_REQUIRE_FALSE(has_update_v<L2>);
  STATIC_REQUIRE_FALSE(has_update_v<Cauchy>);
  STATIC_REQUIRE_FALSE(has_update_v<Tukey>);
  // maybe_update is a no-op for a fixed kernel and forwards for PKO.
  Huber h;
  const double r[20] = {0.01, 0.02, 0.5, 0.03, 0.01, 0.02, 0.01, 0.04, 0.9, 0.02,
                        0.01, 0.03, 0.02, 0.01, 0.05, 0.02, 0.7, 0.01, 0.02, 0.03};
  maybe_update(h, r, 20, 0);
  CHECK(h.weight(0.2) == Approx(0.5));
  Pko p;
  maybe_update(p, r, 20, 0);
  CHECK(p.last_stats().refit);
  CHECK(p.last_stats().samples == 20);
}
