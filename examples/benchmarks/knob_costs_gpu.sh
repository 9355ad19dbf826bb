#!/usr/bin/env bash
# The GPU cost of the accuracy knobs of docs/accuracy.md, in one run on one card (the default
# row is the baseline, rerun here): contact law, rolling resistance, coupling interval, the
# fluid step at grid sizes a 1e6-sphere bed gets from cells of 4, 2 and 1 diameters, and the
# superquadric solver's tolerance (the study itself, on a GPU bed).
#   bash examples/benchmarks/knob_costs_gpu.sh [OUT_DIR] [N]
# BENCH=0 skips the bench rows, SQ=0 the superquadric study (SQ_N grains, SQ_TIMEOUT seconds).
set -uo pipefail
out=${1:-/tmp/warpdem-gpu}
n=${2:-1000000}
mkdir -p "$out"
bench="python3 -m warpdem bench --device cuda:0 --steps 1000 --n $n"
if [ "${BENCH:-1}" = 1 ]; then
{
  $bench --law hertz_mindlin linear
  $bench --rolling constant_torque
  $bench --fluid-interval 0 10 50 200
} 2>&1 | grep -v "^Module" | tee "$out/knob_bench.txt"
python3 -m warpdem bench --device cuda:0 --fluid-grid 24 48 96 --steps 1600 2>&1 | grep -v "^Module" \
  | tee "$out/knob_fluid_grid.txt"
fi
[ "${SQ:-1}" = 1 ] && timeout ${SQ_TIMEOUT:-300} python3 examples/studies/superquadric_solver.py --device cuda:0 --n ${SQ_N:-100000} \
  --settings default midway_tolerance=1e-3 midway_tolerance=1e-4 midway_cap=3 2>&1 | grep -v "^Module" \
  | tee "$out/knob_superquadric.txt"
