#!/usr/bin/env bash
# The GPU measurements of docs/performance.md, in one run on one card (baselines included).
#   bash examples/benchmarks/gpu_suite.sh [OUT_DIR] [bench sizes ...]
# Needs warp-lang importable (PYTHONPATH) and, for the roofline probe, nvcc and dembench.cu in
# ROOFLINE_SRC (default .gpu/part2/dembench.cu, a copy of ../shared/tools/roofline/dembench.cu).
set -uo pipefail
out=${1:-/tmp/warpdem-gpu}; shift || true
sizes=${*:-100000 1000000 4000000}
mkdir -p "$out"
src=${ROOFLINE_SRC:-.gpu/part2/dembench.cu}
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,clocks.max.mem --format=csv | tee "$out/gpu.txt"
python3 -m warpdem.cli info
if [ -f "$src" ] && command -v nvcc >/dev/null; then
  nvcc -O3 -arch=sm_90 -o /tmp/dembench "$src" && {
    /tmp/dembench L sc 100 200 20 8
    /tmp/dembench L fcc 126 200 20 16
  } 2>&1 | tee "$out/roofline.txt"
fi
python3 examples/benchmarks/warp_example_dem.py --device cuda:0 | tee "$out/warp_example_dem.txt"
python3 -m warpdem.cli bench --device cuda:0 --n $sizes --steps 1000 | tee "$out/bench_f32.txt"
python3 -m warpdem.cli bench --device cuda:0 --n 1000000 --steps 1000 --precision float64 | tee "$out/bench_f64.txt"
