#!/usr/bin/env bash
# The main job: simulate a drive with a loop, run fastlo on it, evaluate it, draw the plots.
# No dataset needed. Installs missing Debian packages, builds in build/release.
#   scripts/demo.sh [frames]        (default 400 frames: ~320 m, one loop and a revisit)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
frames="${1:-400}"
out="out/demo"
jobs="${FASTLO_JOBS:-$(nproc)}"
cmake --preset release -DFASTLO_BUILD_TESTS=OFF -DFASTLO_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build --preset release -j "$jobs" --target fastlo_simulate fastlo_kitti fastlo_eval
bin="build/release/examples"
rm -rf "$out"
mkdir -p "$out"
echo "== simulating $frames HDL-64E-like scans of a city drive (seed 1) =="
"$bin/fastlo_simulate" --out "$out/sequence" --sensor hdl64 --frames "$frames" --seed 1 \
  --trajectory loop --distortion off --threads "$jobs"
echo "== fastlo_kitti (surfel map, Huber kernel) =="
"$bin/fastlo_kitti" "$out/sequence" --config examples/config/simulated.yaml -o "$out/poses.txt" \
  --plot-trajectory "$out/trajectory_raw.svg" --plot-timing "$out/timing.svg" --quiet \
  | tee "$out/summary.txt"
echo "== evaluation against the ground truth (KITTI metric on 50-200 m segments) =="
"$bin/fastlo_eval" --gt "$out/sequence/poses_lidar.txt" --est "$out/poses.txt" \
  --lengths 50,100,150,200 --plot "$out/trajectory.svg" --plot-errors "$out/errors.svg" \
  --plot-axes xy | tee "$out/metric.txt"
echo "== pictures =="
echo "  $out/trajectory.svg  top-down trajectory, estimate against ground truth"
echo "  $out/errors.svg      translation and rotation error against segment length"
echo "  $out/timing.svg      per-frame processing time with median and p99"
