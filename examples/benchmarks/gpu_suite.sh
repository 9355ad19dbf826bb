#!/usr/bin/env bash
# The GPU measurements of docs/performance.md, in one run on one card (baselines included).
#   bash examples/benchmarks/gpu_suite.sh [OUT_DIR] [bench sizes ...]
# Needs warp-lang importable (PYTHONPATH) and, for the roofline probe, nvcc and dembench.cu in
# ROOFLINE_SRC (default .gpu/part2/dembench.cu, a copy of ../shared/tools/roofline/dembench.cu).
# ROWS (default "f64 poly ellipsoid") picks the extra rows at N = 1e6 (ellipsoids: 1e5);
# ROOFLINE=0 skips the probe (run it in the same call beforehand); EXAMPLE_DEM=1 adds Warp's own DEM example as a baseline.
# Everything goes to one file, OUT_DIR/gpu_suite.txt (the device call returns a few files only).
set -uo pipefail
out=${1:-/tmp/warpdem-gpu}; shift || true
sizes=${*:-100000 1000000 4000000}
rows=${ROWS-f64 poly ellipsoid}
mkdir -p "$out"
src=${ROOFLINE_SRC:-.gpu/part2/dembench.cu}
[ "${ROOFLINE:-1}" = 1 ] || src=/nonexistent
log="$out/gpu_suite.txt"
exec > >(tee -a "$log") 2>&1
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,clocks.max.mem,driver_version --format=csv
python3 -m warpdem info
if [ -f "$src" ] && command -v nvcc >/dev/null; then
  nvcc -O3 -arch=sm_90 -o /tmp/dembench "$src" && {
    /tmp/dembench L sc 100 200 20 8
    /tmp/dembench L fcc 126 200 20 16
  } 2>&1
fi
if [ "${EXAMPLE_DEM:-0}" = 1 ]; then
  python3 examples/benchmarks/warp_example_dem.py --device cuda:0
fi
bench="python3 -m warpdem bench --device cuda:0 --steps 1000"
$bench --n $sizes
for row in $rows; do
  case $row in
    f64) $bench --n 1000000 --precision float64 ;;
    poly) $bench --n 1000000 --radius-ratio 3 ;;
    ellipsoid) $bench --n 100000 --shape ellipsoid ;;
  esac
done
