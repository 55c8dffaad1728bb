// SPDX-License-Identifier: MIT
// libFuzzer target: the example programs' YAML config loader (examples/common/config_yaml.hpp).
// Bad input must be a ConfigError whose message starts with the file name; an accepted config
// must satisfy the checks the loader promises and survive dump -> parse unchanged.
#include "config_yaml.hpp"

#include "fuzz_common.hpp"

#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace fastlo;
  const std::string name = "config.yaml";
  try {
    const app::ProgramConfig c =
        app::parse_config(fastlo_fuzz::as_text(data, size), name, app::kitti_defaults());
    const PipelineConfig& p = c.pipeline();
    FASTLO_FUZZ_CHECK(p.voxel_size > 0.0 && p.source_voxel_size > 0.0);
    FASTLO_FUZZ_CHECK(p.max_range > p.min_range && p.min_range >= 0.0);
    FASTLO_FUZZ_CHECK(std::isfinite(p.frame_period) && p.frame_period > 0.0);
    FASTLO_FUZZ_CHECK(c.kernels.pko.alpha_max > c.kernels.pko.alpha_min);
    // Both odometry configs share the pipeline section.
    FASTLO_FUZZ_CHECK(c.kdtree.pipeline.voxel_size == p.voxel_size &&
                      c.kdtree.pipeline.registration.max_iterations ==
                          p.registration.max_iterations);
    const std::string text = app::dump_config(c);
    const app::ProgramConfig back = app::parse_config(text, "dump.yaml", app::ProgramConfig{});
    FASTLO_FUZZ_CHECK(app::dump_config(back) == text);
  } catch (const app::ConfigError& e) {
    const std::string msg = e.what();
    FASTLO_FUZZ_CHECK(msg.rfind(name + ": ", 0) == 0);
    FASTLO_FUZZ_CHECK(e.key().empty() || msg.rfind(name + ": " + e.key() + ": ", 0) == 0);
  }
  return 0;
}
