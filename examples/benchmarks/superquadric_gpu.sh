#!/usr/bin/env bash
# The superquadric GPU figures of docs/performance.md: the sphere baseline and superquadric presets
# at equal N on one card, in one run (auto settling, so the beds are dense).
#   bash examples/benchmarks/superquadric_gpu.sh N [SHAPE ...]   (default: 1000000, all three shapes)
set -uo pipefail
n=${1:-1000000}
shift || true
shapes=${*:-ellipsoid superball blocky}
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm --format=csv,noheader
python3 -m warpdem bench --device cuda:0 --n $n --steps 1024 --shape sphere $shapes
