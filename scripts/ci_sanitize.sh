#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer, built with clang++ in
# C++20 (so this stage is also the full clang / C++20 build of every test; scripts/test.sh is the
# g++ / C++17 one). Halt on the first report; exits non-zero on any failure or report.
#
#   scripts/ci_sanitize.sh                          build/asan-clang, every library test
#   FASTLO_ASAN_BUILD_DIR=build/x scripts/ci_sanitize.sh    another build directory
#   FASTLO_ASAN_CXX=g++ scripts/ci_sanitize.sh     GCC instead (slow: see below)
#   FASTLO_JOBS=4 scripts/ci_sanitize.sh            build and test parallelism (default: nproc)
#   FASTLO_ASAN_PROGRAMS=off scripts/ci_sanitize.sh  leave out the example programs and the five
#                                                   tests that drive them (programs_*,
#                                                   eval_program, sim_simulate_cli): ~6 min less
#   FASTLO_ASAN_REPEATS=on scripts/ci_sanitize.sh   also run the long drives that repeat
#                                                   code another test already runs (see below)
#
# Every test target is built and run, and so are the example programs the program tests drive
# (built with the same sanitizers, so a report in a program fails its test: the programs exit
# non-zero under halt_on_error).
#
# Build time is about two thirds of this stage. The tests listed below (o0_targets) compile
# long and run next to nothing, so they are built at -O0 (ASan finds at least as much there;
# run time ~12x, so only tests that run well under a second at -O1).
#
# Why clang: GCC 12 with -fsanitize and -g needs ~460 s for our heaviest test translation unit
# (variable tracking blows up in the policy-combination tests); clang 14 needs ~70 s at -O1 -g1.
set -euo pipefail
cd "$(dirname "$0")/.."

cxx="${FASTLO_ASAN_CXX:-clang++}"
cc="${FASTLO_ASAN_CC:-clang}"
[ "$cxx" = g++ ] && cc=gcc
if [ "$cxx" = clang++ ]; then bash scripts/deps.sh ninja-build clang libclang-rt-14-dev; else bash scripts/deps.sh ninja-build; fi
jobs="${FASTLO_JOBS:-$(nproc)}"
build="${FASTLO_ASAN_BUILD_DIR:-build/asan-clang}"
# A build directory configured with another generator cannot be reused.
if [ -f "$build/CMakeCache.txt" ] && ! grep -q "CMAKE_GENERATOR:INTERNAL=Ninja" "$build/CMakeCache.txt"; then
  rm -rf "$build"
fi
# Per-test limit, seconds: a hang fails instead of eating the budget.
test_timeout="${FASTLO_ASAN_TEST_TIMEOUT:-300}"

start=$(date +%s)
san_flags="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
# -O1 -g1: line tables are all a sanitizer stack trace needs, and -O1 keeps the run fast.
extra=""
# GCC 12 reports its own AVX-512 intrinsics (avx512fintrin.h, `__Y = __Y`) as uninitialised when
# -fsanitize meets -march=native (GCC bug 105593); -Werror would make that fatal.
[ "$cxx" = g++ ] && extra="-Wno-uninitialized"
programs="${FASTLO_ASAN_PROGRAMS:-on}"
examples=ON
[ "$programs" = off ] && examples=OFF
# Compile seconds at -O1 -> -O0 (clang 14, ASan + UBSan, one CI run against the one before it):
# catch_main 49 -> 15, surfel_registration 65 -> 31 (its run 0.8 -> 16 s), config_yaml 33 -> 17,
# the io_* and eval_* units 15-23 -> 6-12 each (runs +1-6 s). Not sim_world: 17 -> 10, run +13.
o0_targets="fastlo_catch_main;test_config_yaml;test_surfel_registration;test_plane_fit;test_lie"
o0_targets="$o0_targets;test_io_cloud;test_io_kitti;test_io_pcd;test_io_ply;test_io_trajectory"
o0_targets="$o0_targets;test_eval_ate;test_eval_matching;test_eval_metric;test_eval_plot"
o0_targets="$o0_targets;test_sim_trajectory"
cmake --preset asan -G Ninja -B "$build" -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_CXX_STANDARD=20 -DCMAKE_CXX_EXTENSIONS=OFF \
  -DFASTLO_BUILD_TESTS=ON -DFASTLO_BUILD_EXAMPLES="$examples" \
  "-DFASTLO_O0_TARGETS=${o0_targets}" \
  -DFASTLO_BUILD_BENCHMARKS=OFF -DFASTLO_BUILD_FUZZERS=OFF \
  "-DCMAKE_CXX_FLAGS=${san_flags} ${extra}" "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" \
  >/dev/null
program_tests=""
[ "$programs" = off ] && program_tests="programs_custom programs_kitti programs_mid360 eval_program sim_simulate_cli"
targets=()
for f in tests/unit/*.cpp tests/integration/*.cpp; do
  stem=$(basename "$f" .cpp)
  case " $program_tests " in *" $stem "*) continue ;; esac
  targets+=("test_$stem")
done
# Ninja builds several targets in parallel (CMake's Makefiles run the goals one after another).
# With the programs: everything (the tests and every example; not every program test depends
# on the program it runs, and a missing program would only skip its tests).
if [ "$programs" = off ]; then
  cmake --build "$build" -j "$jobs" --target "${targets[@]}"
else
  cmake --build "$build" -j "$jobs"
fi
built=$(date +%s)

export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
# Long drives that run no code under the sanitizers that another test does not already run:
# the determinism check (two identical runs of the loop drive that the loop-closure test runs),
# the Huber / Cauchy cases of the simulated-drive test (the same pipeline as its PKO cases
# with another weight function; every kernel has its own unit tests here), and fastlo_kitti's
# 330-scan loop drive, run three times (~100 s: the loop closure is test_slam_loop's, and the
# program's loop output is programs_mid360 --loop-closure's), and the covariance's Monte Carlo
# test (40 registrations of code the policy x kernel cases run; ~36 s). Together ~380 s of CPU
# under ASan; the release stage (scripts/test.sh) runs all of them.
repeats='slam_loop:slam: two runs give identical optimised trajectories'
repeats="$repeats|odometry_sim:simulated loop drive: drift under 0.5 % of distance - Combos - [0134]\$"
repeats="$repeats|programs_kitti:fastlo_kitti --loop-closure on a simulated drive"
repeats="$repeats|registration_policies:the covariance estimate predicts the spread"
# The regime matrix drives the same odometry code as odometry_sim's drives, for minutes a case
# under the sanitizers.
repeats="$repeats|regimes:"
alt=""
if [ -n "$program_tests" ]; then
  names=$(echo $program_tests | sed 's/ /|/g')
  alt="^($names):|^test_($names)_NOT_BUILT"
fi
if [ "${FASTLO_ASAN_REPEATS:-off}" != on ]; then
  alt="${alt:+$alt|}^($repeats)"
fi
exclude=()
[ -z "$alt" ] || exclude=(-E "$alt")
status=0
ctest --test-dir "$build" -j "$jobs" --output-on-failure --timeout "$test_timeout" "${exclude[@]}" || status=$?
end=$(date +%s)

echo "ci_sanitize.sh: ${#targets[@]} test programs with $cxx -std=c++20; build $((built - start)) s," \
  "tests $((end - built)) s, total $((end - start)) s"
exit "$status"
