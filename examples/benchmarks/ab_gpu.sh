#!/usr/bin/env bash
# A/B on one GPU, old and new code alternating in the same call: the final-state hashes of the
# bench beds (1e6 spheres, 1e5 ellipsoids; and the ellipsoids once settled, contacts everywhere) and `warpdem bench` throughput, twice each way.
#   bash examples/benchmarks/ab_gpu.sh OLD_TREE [OUT]
# OLD_TREE: a checkout (or `git archive` of warpdem/ and coupling/) of the code to compare with.
set -uo pipefail
OLD=${1:?old tree}; OUT=${2:-${OUT:-.}}
NEW=$PWD
hashes() { python3 examples/benchmarks/state_hashes.py --device cuda:0 --cases bench_spheres bench_ellipsoids \
             --bench-n 1000000 100000 --precisions float32 2>&1 | grep -E "^bench"
           python3 examples/benchmarks/state_hashes.py --device cuda:0 --cases bench_ellipsoids --bench-settled \
             --bench-n 1000000 100000 --precisions float32 2>&1 | grep -E "^bench" | sed 's/^bench_ellipsoids/settled_ellipsoids/'; }
bench() { python3 -m "$1" bench --device cuda:0 --steps 1000 --n 1000000 2>&1 | grep -E "particle-steps|sphere|ellipsoid" | tail -2
          python3 -m "$1" bench --device cuda:0 --steps 1000 --n 100000 --shape ellipsoid 2>&1 | grep -E "particle-steps|ellipsoid" | tail -2; }
oldcli=warpdem; [ -f "$OLD/warpdem/cli.py" ] && oldcli=warpdem.cli
nvidia-smi --query-gpu=name --format=csv,noheader | tee "$OUT/device.txt"
echo "== hashes new"; hashes | tee "$OUT/hash_new.txt"
echo "== hashes old"; PYTHONPATH="${PYTHONPATH/$NEW/$OLD}" hashes | tee "$OUT/hash_old.txt"
diff "$OUT/hash_old.txt" "$OUT/hash_new.txt" && echo "HASHES IDENTICAL"
for round in 1 2; do
  echo "== bench new ($round)"; bench warpdem | tee -a "$OUT/bench_new.txt"
  echo "== bench old ($round)"; (cd "$OLD" && PYTHONPATH="${PYTHONPATH/$NEW/$OLD}" bench "$oldcli") | tee -a "$OUT/bench_old.txt"
done
