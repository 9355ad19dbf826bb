"""Strong scaling of the distributed runner on CPU or GPU ranks: the deposition benchmark's scene
(``warpdem bench``'s, N spheres falling from their lattice into the walled box) stepped on K
ranks, against one plain Simulation of the same scene in the same job (rank 0 runs it first, the
others wait). Prints particle-steps/s for both, the parallel efficiency and where each rank's
time goes (DistributedSimulation.seconds).

    mpiexec -n 2 python examples/benchmarks/mpi_scaling.py --n 20000 --steps 400
    mpiexec -n 4 python examples/benchmarks/mpi_scaling.py --n 1000000 --steps 400 --device cuda
"""

import argparse
import time

import numpy as np
import warp as wp
from mpi4py import MPI

import warpdem as wd
from warpdem.apps.bench import bench_scene
from warpdem.parallel import runner
from warpdem.parallel.run import rank_device
from warpdem.parallel.runner import DistributedSimulation

TIMED = getattr(runner, "TIMED", ())  # (older code, for an A/B: no breakdown)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=20000)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--warmup", type=int, default=50, help="steps before timing (compilation, first rebuilds)")
    p.add_argument("--device", default="cpu", help="cpu, or cuda: one GPU per rank of a host")
    p.add_argument("--settled", action="store_true",
                   help="time the settled bed (rank 0 settles it first, as warpdem bench does) instead of the fall")
    args = p.parse_args()
    wp.config.quiet = True
    comm = MPI.COMM_WORLD
    rank, ranks = comm.Get_rank(), comm.Get_size()
    device = args.device
    if device == "cuda":
        local = comm.Split_type(MPI.COMM_TYPE_SHARED)
        device = rank_device(device, local.Get_rank(), wp.get_cuda_device_count())
    scene, settle = bench_scene(args.n)
    single_rate = None
    if rank == 0:  # the baseline, alone on the machine
        sim = wd.Simulation(scene, device=device, safety_warnings=False)
        if args.settled:
            sim.step(int(settle / sim.dt))
            scene = sim.current_scene()
            sim = wd.Simulation(scene, device=device, dt=sim.dt, allow_overlap=True, safety_warnings=False)
        sim.step(args.warmup)
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        sim.step(args.steps)
        wp.synchronize_device(sim.device)
        single_rate = args.n * args.steps / (time.perf_counter() - t0)
        dt = sim.dt
    dt = comm.bcast(dt if rank == 0 else None)
    single_rate = comm.bcast(single_rate)
    if args.settled:  # every rank starts from rank 0's settled bed
        scene = comm.bcast(scene if rank == 0 else None)
    run = DistributedSimulation(comm, scene, device=device, dt=dt)
    run.step(args.warmup)
    run.seconds = dict.fromkeys(TIMED, 0.0)  # this rank's breakdown from here
    decompositions = run.decompositions
    comm.Barrier()
    t0 = time.perf_counter()
    run.step(args.steps)
    comm.Barrier()
    wall = time.perf_counter() - t0
    rate = args.n * args.steps / wall
    spent = comm.gather(getattr(run, "seconds", {}))
    imbalance = run.imbalance()
    if rank == 0:
        name = wp.get_device(device).name
        phase = "settled" if args.settled else "falling"
        print(f"{name}, N = {args.n} spheres (the deposition benchmark's scene, {phase}), {args.steps} steps, "
              f"{ranks} ranks ({run.decomposition.describe()}), {run.decompositions - decompositions} "
              f"re-decompositions, load imbalance {imbalance:.3f}")
        print(f"one Simulation   {single_rate:.3e} particle-steps/s")
        print(f"{ranks} ranks        {rate:.3e} particle-steps/s  (speed-up {rate / single_rate:.2f}, "
              f"efficiency {rate / single_rate / ranks:.2f})")
        for name in TIMED:
            shares = np.array([s[name] for s in spent]) / wall
            print(f"  {name:<17} " + " ".join(f"{x:6.1%}" for x in shares) + "  of the wall time, by rank")


if __name__ == "__main__":
    main()
