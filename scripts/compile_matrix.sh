#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Every test translation unit, with the build's own flags (-Wall -Wextra -Wpedantic -Werror and
# the rest, from compile_commands.json), checked by the compiler/standard combinations that the
# two full builds do not cover: g++ -std=c++20 and clang++ -std=c++17. (scripts/test.sh builds
# and runs everything with g++ in C++17; scripts/ci_sanitize.sh builds and runs the tests with
# clang++ in C++20.) The check is -fsyntax-only: the front end in full (parsing, every template
# instantiation, every front-end warning as an error) without code generation, which costs
# about half of a g++ -O3 compile and a fifth with clang.
#
#   scripts/compile_matrix.sh                  both combinations
#   FASTLO_MATRIX="clang++:c++20" scripts/compile_matrix.sh     others (space-separated)
set -euo pipefail
cd "$(dirname "$0")/.."
combos="${FASTLO_MATRIX:-g++:c++20 clang++:c++17}"
case "$combos" in *clang*) bash scripts/deps.sh clang ;; *) bash scripts/deps.sh ;; esac
jobs="${FASTLO_JOBS:-$(nproc)}"
build="${FASTLO_MATRIX_BUILD_DIR:-build/matrix}"
start=$(date +%s)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON \
  -DFASTLO_BUILD_TESTS=ON -DFASTLO_BUILD_EXAMPLES=OFF -DFASTLO_BUILD_BENCHMARKS=OFF \
  -DFASTLO_BUILD_FUZZERS=OFF >/dev/null
list="$build/matrix_units.tsv"
cmake -DIN="$build/compile_commands.json" -DOUT="$list" -DFILTER="/tests/(unit|integration)/" \
  -P cmake/compile_commands_to_list.cmake
units=$(wc -l <"$list")
[ "$units" -gt 0 ] || { echo "compile_matrix.sh: no test units in $build/compile_commands.json"; exit 1; }

check_one() {  # <compiler> <std> <file> <flags...>
  local cxx="$1" std="$2" file="$3"
  shift 3
  local extra=()
  # clang does not know some GCC-only warning switches the build passes.
  [[ "$cxx" == clang* ]] && extra+=(-Wno-unknown-warning-option)
  if ! out=$("$cxx" "-std=$std" "$@" "${extra[@]}" -fsyntax-only "$file" 2>&1); then
    printf '%s\n' "compile_matrix.sh: FAILED $cxx -std=$std $file" "$out" >&2
    return 1
  fi
  [ -z "$out" ] || printf '%s\n' "$out" >&2
}
export -f check_one

status=0
for combo in $combos; do
  cxx="${combo%%:*}" std="${combo##*:}"
  t0=$(date +%s)
  # One shell command line per unit; each is parsed once, by eval (the flags carry quoted
  # definitions such as -DFASTLO_SOURCE_DIR=\"...\").
  # shellcheck disable=SC2016
  if ! while IFS=$'\t' read -r file flags; do printf '%s\0' "check_one $cxx $std '$file' $flags"; done <"$list" |
      xargs -0 -n 1 -P "$jobs" bash -c 'eval "$1"' _; then
    status=1
  fi
  echo "compile_matrix.sh: $cxx -std=$std, $units test units: $([ $status -eq 0 ] && echo ok || echo FAILED) in $(( $(date +%s) - t0 )) s"
done
echo "compile_matrix.sh: total $(( $(date +%s) - start )) s"
exit "$status"
