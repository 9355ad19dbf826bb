"""Dump the CUDA float64 state of the superquadric test cluster (for a comparison with a CPU run).

    OUT=dir python examples/benchmarks/superquadric_cuda_dump.py
"""
import os
import sys

import numpy as np
import warp as wp

wp.config.quiet = True
sys.path.insert(0, "tests")
from test_superquadric_engine import _cluster

import warpdem as wd

sim = wd.Simulation(_cluster(precision="float64"), device="cuda:0")
sim.run(duration=0.05)
np.savez(os.path.join(os.environ["OUT"], "sq_cluster_cuda_f64.npz"), x=sim.positions(), q=sim.orientations(), L=sim.angular_momenta())
print("dumped", sim.step_count)
