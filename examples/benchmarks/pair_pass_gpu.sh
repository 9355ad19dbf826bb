#!/usr/bin/env bash
# A/B of the superquadric pair pass's layouts on one card, one settled bed per shape, in one run:
# one solve kernel (default), the split solve (midway kernel + finishing kernel), each with and
# without a register cap; then the registers each compiled pair-pass kernel uses.
#   bash examples/benchmarks/pair_pass_gpu.sh OUT_DIR [N] [SHAPE ...]   (default 100000 ellipsoid superball)
# Everything goes to OUT_DIR/pair_pass.txt. Needs warp-lang importable; cuobjdump for the registers.
set -uo pipefail
out=${1:-/tmp/warpdem-gpu}; shift || true
n=${1:-100000}; shift || true
shapes=${*:-ellipsoid superball}
mkdir -p "$out"
exec > >(tee -a "$out/pair_pass.txt") 2>&1
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-/tmp/warp-cache-pair-pass}
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm --format=csv,noheader
for shape in $shapes; do
  python3 examples/benchmarks/step_variants.py --device cuda:0 --n "$n" --shape "$shape" --rounds 3 \
    --variant default= --variant split=split_pair_solve=1 \
    --variant cap128=pair_max_registers=128 --variant split128=split_pair_solve=1,pair_max_registers=128
done
if command -v cuobjdump >/dev/null; then
  for f in $(find "$WARP_CACHE_PATH" -name "*.cubin" | grep -i superquadric_pass); do
    echo "$(basename "$(dirname "$f")")"
    cuobjdump -res-usage "$f" 2>/dev/null | grep -E "Function|REG"
  done
fi
