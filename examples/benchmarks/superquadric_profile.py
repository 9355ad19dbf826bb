"""Where a settled superquadric bed spends its step (a GPU probe for the throughput work).

Settles the bench bed, prints Z, solver evaluations per contact, list occupancy and how many
entries the distance bound skips, then times full steps and the pair pass alone for both thread
layouts (the compacted work list, one thread per row). With PROFILE=1 it brackets one pair pass
(its three kernels: reset, select, solve_listed) and one step launch with
cuProfilerStart/Stop, so Nsight Compute sees just those:

    python3 examples/benchmarks/superquadric_profile.py 100000 ellipsoid
    PROFILE=1 ncu --profile-from-start off --launch-count 4 --section SpeedOfLight \\
        --section Occupancy --section WarpStateStats \\
        python3 examples/benchmarks/superquadric_profile.py 100000 ellipsoid

The "pair pass alone" figure re-launches the pass on a frozen state, where warm starts have
already converged: a lower bound of its share of a real step.
"""

import ctypes
import os
import sys
import time

import numpy as np
import warp as wp

import warpdem as wd
from warpdem.apps.bench import bench_scene


def main(n: int, shape: str, device: str = "cuda:0"):
    scene, settle = bench_scene(n, shape=shape)
    sim = wd.Simulation(scene, device=device, dt=wd.timestep.time_step_limits(scene).resolution)
    sim.step(int(settle / sim.dt))
    wp.synchronize()
    c = sim.contacts()
    pairs = int((c["wall"] < 0).sum())
    evaluations = c["solver_evaluations"][c["solver_evaluations"] > 0]
    nl = sim.solver.neighbors
    count = nl.count.numpy()
    valid = np.arange(nl.capacity)[:, None] < count[None, :]
    gap = nl.pair_gap.numpy()[valid]
    print(f"{shape} N={n} Z={2 * pairs / n:.2f} evaluations/contact {evaluations.mean():.2f} (max {evaluations.max()}) "
          f"list capacity {nl.capacity}, mean {count.mean():.1f} entries, {(gap > 0).sum()} of {valid.sum()} "
          f"entries skipped as apart; non-converged so far {sim.solver.nonconverged_count}", flush=True)
    solver = sim.solver
    for threads in (None, 1):
        solver.pair_threads_per_row = threads
        solver._invalidate()
        sim.step(2 * solver.block_steps)
        wp.synchronize()
        t0 = time.perf_counter()
        sim.step(1024)
        wp.synchronize()
        step = (time.perf_counter() - t0) / 1024
        t0 = time.perf_counter()
        for _ in range(200):
            for launch in solver._pair_launches[solver.parity]:
                launch.launch()
        wp.synchronize()
        alone = (time.perf_counter() - t0) / 200
        label = "default (compacted on a GPU)" if threads is None else f"{threads} per row"
        print(f"  pair-pass threads {label}: step {step * 1e6:.0f} us ({n / step:.3e} particle-steps/s), "
              f"pair pass alone {alone * 1e6:.0f} us", flush=True)
    if os.environ.get("PROFILE"):
        cuda = ctypes.CDLL("libcuda.so.1")
        solver.pair_threads_per_row = None
        solver._invalidate()
        sim.step(solver.block_steps)
        wp.synchronize()
        cuda.cuProfilerStart()
        for launch in solver._pair_launches[solver.parity]:  # reset, select, solve_listed
            launch.launch()
        solver._launches[solver.parity].launch()
        wp.synchronize()
        cuda.cuProfilerStop()


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100000, sys.argv[2] if len(sys.argv) > 2 else "ellipsoid",
         sys.argv[3] if len(sys.argv) > 3 else "cuda:0")
