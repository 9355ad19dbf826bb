#!/usr/bin/env bash
# The superquadric GPU figures of docs/performance.md: sphere baseline and the three superquadric
# presets at equal N on one card, in one run.  bash examples/benchmarks/superquadric_gpu.sh [N ...]
set -uo pipefail
sizes=${*:-1000000}
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm --format=csv,noheader
python3 -m warpdem.cli bench --device cuda:0 --n $sizes --steps 1000 --shape sphere ellipsoid superball blocky
