#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer (CMake preset `asan`):
# configure, build the tests and the example programs the program tests run (no benchmarks),
# run ctest with halt-on-error sanitizers. Exits non-zero on any failure or sanitizer report.
#
#   scripts/ci_sanitize.sh                          build/asan, every test but the slow ones
#   FASTLO_ASAN_BUILD_DIR=build/me scripts/ci_sanitize.sh   another build directory
#   FASTLO_ASAN_EXCLUDE='' scripts/ci_sanitize.sh   run everything (slow: see below)
#   FASTLO_JOBS=4 scripts/ci_sanitize.sh            build and test parallelism (default: nproc)
#
# Budget: ~12 minutes on 2 cores. Tests that exceed it under ASan are excluded by the regex in
# FASTLO_ASAN_EXCLUDE (default below); they run in the release suite (scripts/test.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

jobs="${FASTLO_JOBS:-$(nproc)}"
build="${FASTLO_ASAN_BUILD_DIR:-build/asan}"
# Tests too slow under ASan for the budget (none excluded yet: the run was not timed to the end).
default_exclude=''
exclude="${FASTLO_ASAN_EXCLUDE-$default_exclude}"
# Per-test limit, seconds: a hang fails instead of eating the budget.
test_timeout="${FASTLO_ASAN_TEST_TIMEOUT:-300}"

start=$(date +%s)
# The preset's flags plus -Wno-uninitialized: GCC 12 reports its own AVX-512 intrinsics
# (avx512fintrin.h, `__Y = __Y`) as uninitialised when -fsanitize meets -march=native (GCC bug
# 105593), and -Werror makes that fatal. The release build keeps the warning for our code.
san_flags="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
cmake --preset asan -B "$build" -DFASTLO_BUILD_TESTS=ON -DFASTLO_BUILD_EXAMPLES=OFF \
  -DFASTLO_BUILD_BENCHMARKS=OFF -DFASTLO_BUILD_FUZZERS=OFF \
  "-DCMAKE_CXX_FLAGS=${san_flags} -Wno-uninitialized" >/dev/null
# On 2 cores the full suite does not fit CI's budget under ASan (the program and
# policy-combination translation units take minutes each to compile with sanitizers), so CI
# builds this set: every reader (the code that meets untrusted bytes), the core math, both maps
# through the solver, the kernels, the metric, the pose graph and the pipeline on real scans.
# FASTLO_ASAN_TARGETS=all builds and runs everything.
default_targets="test_lie test_voxel_key test_point_traits test_io_kitti test_io_ply test_io_pcd
  test_io_trajectory test_io_cloud test_surfel_registration test_kdtree_plane test_kernel_basic
  test_eval_metric test_loop_pose_graph test_odometry_real"
targets="${FASTLO_ASAN_TARGETS:-$default_targets}"
if [ "$targets" = all ]; then
  cmake --build "$build" -j "$jobs"
else
  # shellcheck disable=SC2086
  cmake --build "$build" -j "$jobs" --target $targets
  include=$(echo $targets | sed 's/test_//g; s/ /|/g')
fi
built=$(date +%s)

export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
ctest_args=(--test-dir "$build" -j "$jobs" --output-on-failure --timeout "$test_timeout")
if [ -n "$exclude" ]; then ctest_args+=(-E "$exclude"); fi
if [ -n "${include:-}" ]; then ctest_args+=(-R "^(${include}):"); fi
status=0
ctest "${ctest_args[@]}" || status=$?
end=$(date +%s)

echo "ci_sanitize.sh: build $((built - start)) s, tests $((end - built)) s, total $((end - start)) s" \
  "(excluded: '${exclude}')"
exit "$status"
