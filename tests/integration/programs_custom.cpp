// SPDX-License-Identifier: MIT
// The customisation examples run end to end: a user point type (custom_point_type) and a user
// kernel (custom_kernel) each drive Odometry over a synthetic room and must recover the motion.
#include <catch2/catch.hpp>

#include <cstdio>
#include <string>

#include "programs_common.hpp"
#include "test_data.hpp"

namespace {

/// "error per scan <m> m <deg> deg" from the example's output.
bool parse_error(const std::string& out, double& m, double& deg) {
  const auto at = out.find("error per scan ");
  return at != std::string::npos &&
         std::sscanf(out.c_str() + at, "error per scan %lf m %lf deg", &m, &deg) == 2;
}

void run_example(const char* name) {
  const std::filesystem::path bin = fastlo_test::example_binary(name);
  if (bin.empty()) {
    WARN("SKIPPED: example program '" << name << "' not built in " FASTLO_EXAMPLES_BIN_DIR);
    return;
  }
  const auto dir = fastlo_test::tmp_dir(std::string("programs_custom_") + name);
  const auto r = fastlo_test::run_program(bin, "", dir);
  INFO(name << " stdout:\n" << r.out << "stderr:\n" << r.err);
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::EndsWith("OK\n"));
  double m = 1.0, deg = 1.0;
  REQUIRE(parse_error(r.out, m, deg));
  CHECK(m < 0.005);
  CHECK(deg < 0.02);
  WARN(r.out.substr(0, r.out.find('\n')));
}

}  // namespace

TEST_CASE("custom_point_type: a driver struct adapted by PointTraits recovers the motion",
          "[programs][custom]") {
  run_example("custom_point_type");
}

TEST_CASE("custom_kernel: a user Fair kernel recovers the motion despite clutter",
          "[programs][custom]") {
  run_example("custom_kernel");
}
