#!/usr/bin/env bash
# The step-tuning measurements of docs/performance.md in one run on one GPU:
# the roofline probe, an A/B of the step kernel's tuning options on one settled bed (the fastest
# exact variant's tuning string goes to OUT_DIR/best_tuning.txt), and Nsight Compute on some.
#   bash examples/benchmarks/tuning_suite.sh OUT_DIR [N]
# VARIANTS: "name=tuning ..." (default below); NCU_VARIANTS: those to profile ("" for none).
# Needs warp-lang importable (PYTHONPATH), nvcc and ncu, and dembench.cu in ROOFLINE_SRC
# (default .gpu/part2/dembench.cu, a copy of ../shared/tools/roofline/dembench.cu).
set -uo pipefail
out=${1:-/tmp/warpdem-gpu}
n=${2:-1000000}
mkdir -p "$out"
src=${ROOFLINE_SRC:-.gpu/part2/dembench.cu}
old=packed_gather=0,hoist_material=0,lean_launch=0,touching_first=0
variants=${VARIANTS:-"old=$old default= nohoist=hoist_material=0 unsorted=touching_first=0 pack=packed_gather=1 \
motion=packed_motion=1 reg64=max_registers=64 motion_reg64=packed_motion=1,max_registers=64 \
motion_reg64_bd128=packed_motion=1,max_registers=64,block_dim=128 reg56=max_registers=56 \
fast=fast_math=1 skin25=skin_r=0.25"}
ncu_variants=${NCU_VARIANTS-"default="}
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,clocks.max.mem,driver_version --format=csv | tee "$out/gpu.txt"
if [ -f "$src" ] && command -v nvcc >/dev/null; then
  nvcc -O3 -arch=sm_90 -o /tmp/dembench "$src" && {
    /tmp/dembench L sc 100 200 20 8
    /tmp/dembench L fcc 126 200 20 16
  } 2>&1 | tee "$out/roofline.txt"
fi
args=()
for v in $variants; do args+=(--variant "$v"); done
timeout 300 python3 examples/benchmarks/step_variants.py --n "$n" --rounds 3 --save /tmp/bed.h5 \
  --best-to "$out/best_tuning.txt" "${args[@]}" 2>&1 | tee "$out/variants.txt"
if command -v ncu >/dev/null && [ -f /tmp/bed.h5 ]; then
  for v in $ncu_variants; do
    timeout 100 ncu --clock-control none --kernel-name regex:locals__step_ --launch-skip 100 --launch-count 1 --set full \
      python3 examples/benchmarks/step_variants.py --load /tmp/bed.h5 --graph 0 --rounds 1 --steps 20 \
      --variant "$v" > "$out/ncu_${v%%=*}.txt" 2>&1
    grep -E "Duration|Registers Per|Achieved Occupancy|Active Threads Per Warp|Executed Instructions  " "$out/ncu_${v%%=*}.txt"
  done
fi
