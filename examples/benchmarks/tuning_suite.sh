#!/usr/bin/env bash
# The step-tuning measurements of docs/performance.md in one run on one GPU:
# the roofline probe, an A/B of the step kernel's tuning options on one settled bed, and Nsight
# Compute on the plain and the default step kernel.
#   bash examples/benchmarks/tuning_suite.sh OUT_DIR [N]
# Needs warp-lang importable (PYTHONPATH), nvcc and ncu, and dembench.cu in ROOFLINE_SRC
# (default .gpu/part2/dembench.cu, a copy of ../shared/tools/roofline/dembench.cu).
set -uo pipefail
out=${1:-/tmp/warpdem-gpu}
n=${2:-1000000}
mkdir -p "$out"
src=${ROOFLINE_SRC:-.gpu/part2/dembench.cu}
plain=packed_gather=0,hoist_material=0,lean_launch=0
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,clocks.max.mem,driver_version --format=csv | tee "$out/gpu.txt"
if [ -f "$src" ] && command -v nvcc >/dev/null; then
  nvcc -O3 -arch=sm_90 -o /tmp/dembench "$src" && {
    /tmp/dembench L sc 100 200 20 8
    /tmp/dembench L fcc 126 200 20 16
  } 2>&1 | tee "$out/roofline.txt"
fi
timeout 330 python3 examples/benchmarks/step_variants.py --n "$n" --rounds 3 --save /tmp/bed.h5 \
  --variant plain=$plain --variant default= --variant nopack=packed_gather=0 --variant nohoist=hoist_material=0 \
  --variant gridstride=lean_launch=0 --variant motion=packed_motion=1 --variant bd128=block_dim=128 \
  --variant bd64=block_dim=64 --variant reg64=max_registers=64 --variant reg48=max_registers=48 \
  --variant fast=fast_math=1 --variant skin25=skin_r=0.25 --variant skin100=skin_r=1.0 2>&1 | tee "$out/variants.txt"
if command -v ncu >/dev/null && [ -f /tmp/bed.h5 ]; then
  for v in default= plain=$plain; do
    timeout 100 ncu --clock-control none --kernel-name regex:locals__step_ --launch-skip 100 --launch-count 1 --set full \
      python3 examples/benchmarks/step_variants.py --load /tmp/bed.h5 --graph 0 --rounds 1 --steps 20 \
      --variant "$v" > "$out/ncu_${v%%=*}.txt" 2>&1
    tail -5 "$out/ncu_${v%%=*}.txt"
  done
fi
