#!/usr/bin/env bash
# The whole test suite: installs missing Debian packages, configures, builds, runs ctest, then
# checks every public header under the other compiler/standard pairs.
#   scripts/test.sh                      release build in build/release (g++, C++17), ctest,
#                                        then scripts/compile_matrix.sh (clang++ C++17 and
#                                        g++ C++20: every header instantiated)
#   FASTLO_MATRIX=off scripts/test.sh    skip the compile matrix
#   FASTLO_PRESET=asan scripts/test.sh   the same under ASan + UBSan
# The fourth pair, clang++ C++20, is the sanitizer build (scripts/ci_sanitize.sh, run by CI).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
preset="${FASTLO_PRESET:-release}"
jobs="${FASTLO_JOBS:-$(nproc)}"
start=$(date +%s)
cmake --preset "$preset" -DFASTLO_BUILD_TESTS=ON -DFASTLO_BUILD_EXAMPLES=ON \
  -DFASTLO_BUILD_BENCHMARKS="${FASTLO_BUILD_BENCHMARKS:-OFF}" >/dev/null
cmake --build --preset "$preset" -j "$jobs"
built=$(date +%s)
ctest --preset "$preset" -j "$jobs"
tested=$(date +%s)
echo "test.sh: build $((built - start)) s, ctest $((tested - built)) s"
if [ "${FASTLO_MATRIX:-}" != off ]; then
  bash scripts/compile_matrix.sh
fi
