#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# The compiler/standard combinations that the two full builds do not cover (scripts/test.sh
# builds and runs everything with g++ in C++17; scripts/ci_sanitize.sh builds and runs the tests
# with clang++ in C++20), checked with the build's own flags (-Wall -Wextra -Wpedantic -Werror
# and the rest, from compile_commands.json):
#   clang++ -std=c++17  tests/compile/instantiate_all.cpp: every public header with every map x
#   g++ -std=c++20      kernel x point type instantiated, under each pair. The library is what
#                       users compile in their own standard; the test units are test code that
#                       the two full builds already compile with both compilers, and checking
#                       them here too cost ~90 s of CI's 30-minute budget (FASTLO_MATRIX below
#                       still does it on request).
# The check is -fsyntax-only: the front end in full (parsing, every template instantiation,
# every front-end warning as an error) without code generation, which costs about half of a
# g++ -O3 compile and a fifth with clang.
#
#   scripts/compile_matrix.sh                  both combinations
#   FASTLO_MATRIX="clang++:c++17:all g++:c++20:all" scripts/compile_matrix.sh    others (space-separated
#                                              compiler:standard[:all|:library]; default: all)
set -euo pipefail
cd "$(dirname "$0")/.."
combos="${FASTLO_MATRIX:-g++:c++20:library clang++:c++17:library}"
case "$combos" in *clang*) bash scripts/deps.sh clang ;; *) bash scripts/deps.sh ;; esac
jobs="${FASTLO_JOBS:-$(nproc)}"
build="${FASTLO_MATRIX_BUILD_DIR:-build/matrix}"
start=$(date +%s)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_EXPORT_COMPILE_COMMANDS=ON \
  -DFASTLO_BUILD_TESTS=ON -DFASTLO_BUILD_EXAMPLES=OFF -DFASTLO_BUILD_BENCHMARKS=OFF \
  -DFASTLO_BUILD_FUZZERS=OFF >/dev/null
list="$build/matrix_units.tsv"
cmake -DIN="$build/compile_commands.json" -DOUT="$list" -DFILTER="/tests/(unit|integration|compile)/" \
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

# One job list over every combination, so that the units of one keep both cores busy while
# another's single unit runs (the library unit goes first: it is the longest).
first_jobs="$build/matrix_jobs_library.txt" other_jobs="$build/matrix_jobs_units.txt"
: >"$first_jobs"
: >"$other_jobs"
summary=""
for combo in $combos; do
  IFS=: read -r cxx std scope <<<"$combo"
  scope="${scope:-all}"
  units_file="$list"
  if [ "$scope" = library ]; then
    units_file="$build/matrix_units_library.tsv"
    grep -F "/tests/compile/instantiate_all.cpp" "$list" >"$units_file" || true
  fi
  n=$(wc -l <"$units_file")
  [ "$n" -gt 0 ] || { echo "compile_matrix.sh: no units for $combo"; exit 1; }
  summary="$summary $cxx -std=$std: $n units ($scope);"
  # One shell command line per unit; each is parsed once, by eval (the flags carry quoted
  # definitions such as -DFASTLO_SOURCE_DIR=\"...\").
  out="$other_jobs"
  [ "$scope" = library ] && out="$first_jobs"
  while IFS=$'\t' read -r file flags; do
    echo "check_one $cxx $std '$file' $flags"
  done <"$units_file" >>"$out"
done
status=0
# shellcheck disable=SC2016
cat "$first_jobs" "$other_jobs" | tr '\n' '\0' | xargs -0 -n 1 -P "$jobs" bash -c 'eval "$1"' _ ||
  status=1
echo "compile_matrix.sh:$summary $([ $status -eq 0 ] && echo ok || echo FAILED)"
echo "compile_matrix.sh: total $(( $(date +%s) - start )) s"
exit "$status"
