"""A/B of the superquadric pair pass's thread layout on one settled bench bed (a GPU experiment).

The default (one thread per list entry on a GPU) against one thread per particle row, alternating on
the same settled bed, so that the comparison shares the card, the packing and the compile:

    python3 examples/benchmarks/superquadric_pair_threads.py --device cuda:0 --n 1000000 --shape ellipsoid
"""

import argparse
import time

import warp as wp

import warpdem as wd
from warpdem.bench import bench_scene


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default=None)
    p.add_argument("--n", type=int, default=1000000)
    p.add_argument("--shape", default="ellipsoid")
    p.add_argument("--steps", type=int, default=1024)
    args = p.parse_args()
    scene, settle = bench_scene(args.n, shape=args.shape)
    sim = wd.Simulation(scene, device=args.device, dt_factor=0.2)
    sim.step(int(settle / sim.dt))
    for threads in (None, 1, None, 1):
        sim.solver.pair_threads_per_row = threads
        sim.solver._invalidate()
        sim.step(2 * sim.solver.block_steps)  # capture the graphs of the new layout
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        sim.step(args.steps)
        wp.synchronize_device(sim.device)
        rate = args.n * args.steps / (time.perf_counter() - t0)
        label = "default" if threads is None else f"{threads} per row"
        print(f"{sim.device.name} N={args.n} {args.shape}: pair-pass threads {label:<14} {rate:.3e} particle-steps/s",
              flush=True)


if __name__ == "__main__":
    main()
