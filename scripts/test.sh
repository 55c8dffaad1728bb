#!/usr/bin/env bash
# The whole test suite: installs missing Debian packages, configures, builds, runs ctest.
#   scripts/test.sh            release build in build/release
#   FASTLO_PRESET=asan scripts/test.sh   the same under ASan + UBSan
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
preset="${FASTLO_PRESET:-release}"
jobs="${FASTLO_JOBS:-$(nproc)}"
cmake --preset "$preset" -DFASTLO_BUILD_TESTS=ON -DFASTLO_BUILD_EXAMPLES=ON \
  -DFASTLO_BUILD_BENCHMARKS="${FASTLO_BUILD_BENCHMARKS:-OFF}" >/dev/null
cmake --build --preset "$preset" -j "$jobs"
ctest --preset "$preset" -j "$jobs"
