#!/usr/bin/env bash
# Builds the libFuzzer targets with clang++ (ASan + UBSan) in build/fuzz and runs each one.
#   scripts/fuzz.sh                     every target, 30 s each, FASTLO_JOBS (nproc) at a time
#   FASTLO_FUZZ_SECONDS=600 scripts/fuzz.sh ply pcd   two targets, 10 min each
# Prints the executions per target; exits non-zero when a target crashes, leaks, times out or
# breaks an invariant (the input is saved as build/fuzz/artifacts/<target>/crash-*).
# See docs/fuzzing.md.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${FASTLO_FUZZ_SECONDS:-30}"
jobs="${FASTLO_JOBS:-$(nproc)}"
build=build/fuzz
all=(kitti_bin calib kitti_poses tum ply pcd config)
if [ $# -gt 0 ]; then targets=("$@"); else targets=("${all[@]}"); fi

command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (apt-get install clang)" >&2; exit 2; }
cmake -S . -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DFASTLO_BUILD_FUZZERS=ON -DFASTLO_BUILD_TESTS=OFF -DFASTLO_BUILD_EXAMPLES=OFF \
  -DFASTLO_INSTALL=OFF >/dev/null
build_targets=(fuzz_seeds)
for t in "${targets[@]}"; do build_targets+=("fuzz_$t"); done
cmake --build "$build" -j "$jobs" --target "${build_targets[@]}"

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
# One fuzzer per core (FASTLO_JOBS), each for the full time: a target's executions do not
# depend on how many run beside it, and the stage's wall time drops by the job count.
run_one() {
  local t=$1
  local corpus="$build/corpus/$t"            # grows as the fuzzer finds new inputs; kept between runs
  local artifacts="$build/artifacts/$t"
  mkdir -p "$corpus" "$artifacts"
  local seeds=() dict=() d rc=0
  for d in "tests/fuzz/corpus/$t" "$build/tests/fuzz/seeds/$t"; do [ -d "$d" ] && seeds+=("$d"); done
  [ -f "tests/fuzz/dict/$t.dict" ] && dict=("-dict=tests/fuzz/dict/$t.dict")
  "$build/tests/fuzz/fuzz_$t" -max_total_time="$seconds" -rss_limit_mb=2048 -max_len=65536 \
    -timeout=25 -print_final_stats=1 -artifact_prefix="$artifacts/" ${dict[@]+"${dict[@]}"} \
    "$corpus" ${seeds[@]+"${seeds[@]}"} >"$build/fuzz_$t.log" 2>&1 || rc=$?
  echo "$rc" >"$build/fuzz_$t.rc"
}
running=0
for t in "${targets[@]}"; do
  echo "== fuzz_$t: ${seconds}s"
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait

failed=()
summary=()
for t in "${targets[@]}"; do
  log="$build/fuzz_$t.log"
  rc=$(cat "$build/fuzz_$t.rc" 2>/dev/null || echo 1)
  execs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' || true)
  [ -n "$execs" ] || execs=$(grep -Eo 'Done [0-9]+ runs' "$log" | grep -Eo '[0-9]+' || echo "?")
  if [ "$rc" -ne 0 ]; then
    failed+=("$t")
    summary+=("$(printf '%-12s FAILED (exit %d) after %s executions; see %s' "$t" "$rc" "$execs" "$log")")
    grep -E 'ERROR|SUMMARY|invariant|Test unit written' "$log" | head -n 8 || true
  else
    summary+=("$(printf '%-12s ok  %12s executions in %ss, corpus %s inputs' "$t" "$execs" \
      "$seconds" "$(ls "$build/corpus/$t" | wc -l)")")
  fi
done
echo
printf '%s\n' "${summary[@]}"
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz.sh: failures in: ${failed[*]}" >&2
  exit 1
fi
