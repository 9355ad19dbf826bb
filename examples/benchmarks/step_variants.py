"""A/B of the step kernel's tuning options (warpdem/step_tuning.py) on the settled bench bed.

One bed (``warpdem bench``'s scene) is settled once; then one Simulation per variant starts from
that same settled state, and the variants are timed in turn, ``--rounds`` times round-robin (so
a drift of the card's clocks shows as a spread, not as a difference). At the end every variant's
positions are compared with the first variant's after the same steps: tunings that only change
speed must agree bitwise.

    python examples/benchmarks/step_variants.py --device cuda:0 --n 1000000 \\
        --variant plain=packed_gather=0,hoist_material=0,lean_launch=0 --variant default= \\
        --variant nopack=packed_gather=0 --variant bd128=block_dim=128
    python examples/benchmarks/step_variants.py --device cuda:0 --n 100000 --shape ellipsoid \\
        --variant default= --variant cap128=pair_max_registers=128 --variant cap96=pair_max_registers=96

``--save FILE`` writes the settled bed as a checkpoint and ``--load FILE`` starts from one (so a
profiler can time a few launches without settling: ``--graph 0 --rounds 1 --steps 20``).
"""

import argparse
import os
import time

import numpy as np
import warp as wp

import warpdem as wd
from warpdem.apps.bench import bench_scene
from warpdem.engine.tuning import ENVIRONMENT_VARIABLE


def settled_scene(n: int, device: str, save: str | None, shape: str = "sphere"):
    scene, settle = bench_scene(n, shape=shape)
    sim = wd.Simulation(scene, device=device, dt=wd.timestep.time_step_limits(scene).resolution, safety_warnings=False)
    t0 = time.perf_counter()
    sim.step(int(settle / sim.dt))
    wp.synchronize_device(sim.device)
    print(f"settled N={n} for {sim.time:.3f} s in {time.perf_counter() - t0:.1f} s wall", flush=True)
    if save:
        sim.save_checkpoint(save)
    return sim


def build(variant: str, source, device: str, graph: bool):
    """A Simulation of the settled bed with ``variant``: step tunings, plus ``skin_r=F`` for a
    Verlet skin of F times the smallest radius (not a tuning: it changes the rebuilds)."""
    items = [item.strip() for item in variant.split(",") if item.strip()]
    skin = [float(item.partition("=")[2]) for item in items if item.startswith("skin_r=")]
    os.environ[ENVIRONMENT_VARIABLE] = ",".join(item for item in items if not item.startswith("skin_r="))
    if isinstance(source, str):
        sim = wd.Simulation.from_checkpoint(source, device=device)
    else:
        scene = source.current_scene()
        sim = wd.Simulation(scene, device=device, dt=source.dt, allow_overlap=True, safety_warnings=False,
                            skin=skin[0] * float(scene.particles.radius.min()) if skin else None)
    sim.solver.use_graph = graph
    return sim


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cuda:0")
    p.add_argument("--n", type=int, default=1_000_000)
    p.add_argument("--shape", default="sphere", help="the bench's particle shape (e.g. ellipsoid: the pair pass's "
                                                     "tuning, pair_max_registers=128)")
    p.add_argument("--steps", type=int, default=1024)
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--variant", action="append", default=[], help="NAME=TUNING (the tuning string may be empty)")
    p.add_argument("--save", default=None)
    p.add_argument("--load", default=None)
    p.add_argument("--graph", type=int, default=1)
    p.add_argument("--best-to", default=None,
                   help="write the tuning string of the fastest variant (median; fast_math and skin variants excluded)")
    args = p.parse_args()
    variants = [v.partition("=")[::2] for v in (args.variant or ["default="])]
    source = args.load if args.load else settled_scene(args.n, args.device, args.save, args.shape)
    sims = {}
    for name, tuning in variants:
        t0 = time.perf_counter()
        try:
            sims[name] = build(tuning, source, args.device, bool(args.graph))
            sims[name].step(2 * sims[name].solver.block_steps)  # compile, capture
            wp.synchronize_device(sims[name].device)
        except Exception as e:  # a variant that does not compile is reported, not fatal
            print(f"{name}: FAILED ({type(e).__name__}: {e})", flush=True)
            sims.pop(name, None)
            continue
        print(f"{name}: {sims[name].solver.tuning.describe()} skin={sims[name].skin:.3g} m  ready in {time.perf_counter() - t0:.1f} s", flush=True)
    rates = {name: [] for name in sims}
    for _ in range(args.rounds):
        for name, sim in sims.items():
            wp.synchronize_device(sim.device)
            t0 = time.perf_counter()
            sim.step(args.steps)
            wp.synchronize_device(sim.device)
            rates[name].append(sim.model.particle_count * args.steps / (time.perf_counter() - t0))
    first = next(iter(sims.values()), None)
    reference = first.positions() if first is not None else None
    device = f"{first.device.alias} ({first.device.name})" if first is not None else args.device
    for name, sim in sims.items():
        c = sim.contacts()
        difference = float(np.abs(sim.positions() - reference).max())
        print(f"{device} N={sim.model.particle_count} {name:<10} "
              + " ".join(f"{r:.3e}" for r in rates[name])
              + f" particle-steps/s  Z={2 * int((c['j'] >= 0).sum()) / sim.model.particle_count:.2f}"
              + f"  rebuilds={sim.solver.rebuild_count}  max |x - x_{next(iter(sims))}| = {difference:.3e} m"
              + f"  {sim.solver.bytes_per_particle:.0f} B/particle", flush=True)
    if args.best_to and rates:
        tunings = dict(variants)
        eligible = [name for name in rates if not sims[name].solver.tuning.fast_math and "skin_r" not in tunings[name]]
        best = max(eligible, key=lambda name: float(np.median(rates[name])))
        with open(args.best_to, "w") as f:
            f.write(sims[best].solver.tuning.changes().replace("default", "") + "\n")
        print(f"fastest: {best} ({sims[best].solver.tuning.changes()})", flush=True)


if __name__ == "__main__":
    main()
