#!/usr/bin/env bash
# The coupling figures of docs/performance.md, in one run on one GPU (baseline included):
# where a coupling step's time goes, the fluid step alone at 64^3-256^3, and DEM throughput dry
# and coupled (one fluid step per 50 DEM steps) at N = 1e6 and 1e5.
set -euo pipefail
python3 examples/benchmarks/coupling_profile.py 1000000 cuda:0
python3 -m warpdem bench --fluid-grid 64 128 256 --steps 1600
python3 -m warpdem bench --n 1000000 --fluid-interval 0 50 --steps 1024
python3 -m warpdem bench --n 100000 --fluid-interval 0 50 --steps 1024
