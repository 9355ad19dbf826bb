"""The Verlet skin and the rebuild frequency (accuracy-versus-speed issue): cost only.

    python examples/studies/skin.py [--n N] [--device cpu] [--out docs/img]

The list holds every pair within r_i + r_j + skin and is rebuilt once a particle moved skin/2,
so no contact is ever missed: the skin changes the result only by the order of each particle's
force sum (round-off, checked here against the default run). What it changes is the cost: a
thin skin rebuilds often, a thick one carries more list entries per step. The `warpdem bench`
bed is timed at each skin twice, falling (after 3000 steps from the lattice) and settled: the
best of 3 consecutive windows of 512 steps (the rebuild and entry counts over all of them). With --out: skin.png, the throughput against the skin (the default marked).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import warp as wp
from plotting import figure, mark_default

import warpdem as wd
from warpdem.apps.bench import RADIUS, bench_scene

SKINS = (0.1, 0.25, 0.5, 1.0, 2.0)  # x radius; default 0.5
ROUNDS = 3  # timed windows of 512 steps per skin


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default=None, help="folder for skin.png")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    scene, settle = bench_scene(args.n)
    settled = wd.Simulation(scene, device=args.device)
    settled.run(duration=settle)
    bed = settled.current_scene()
    curves = {}
    for label, start, warmup in (("falling", scene, 3000), ("settled", bed, 2 * 64)):
        print(f"\n{label}:\n")
        print("| skin / r | particle-steps/s | rebuilds per 1000 steps | list entries per particle | "
              "max position difference to skin 0.5 r [m] |")
        print("|---|---|---|---|---|")
        results = {}
        for skin in SKINS:
            sim = wd.Simulation(start, device=args.device, dt=settled.dt, skin=skin * RADIUS, allow_overlap=True)
            sim.step(warmup)  # compile, capture (and fall)
            rebuilds = sim.solver.rebuild_count
            rate = 0.0
            for _ in range(ROUNDS):  # the best of consecutive windows: a pause of the machine only slows one
                wp.synchronize_device(sim.device)
                t0 = time.perf_counter()
                sim.step(512)
                wp.synchronize_device(sim.device)
                rate = max(rate, args.n * 512 / (time.perf_counter() - t0))
            steps = ROUNDS * 512
            entries = float(sim.solver.neighbors.count.numpy().mean())
            results[skin] = (rate, (sim.solver.rebuild_count - rebuilds) / steps * 1000, entries, sim.positions())
        reference = results[0.5][3]
        curves[label] = results
        for skin, (rate, rebuilds, entries, x) in results.items():
            print(f"| {skin:g}{' (default)' if skin == 0.5 else ''} | {rate:.3g} | {rebuilds:.1f} | {entries:.1f} | "
                  f"{np.abs(x - reference).max():.2e} |")
    if args.out:
        with figure(f"{args.out}/skin.png") as (fig, ax):
            for label, results in curves.items():
                ax.semilogx(list(results), [r[0] for r in results.values()], "o-", label=label)
            mark_default(ax, 0.5, "default 0.5 r")
            ax.set_xlabel("skin / r")
            ax.set_ylabel(f"particle-steps/s ({args.device}, N = {args.n})")
            ax.set_title("Verlet skin: cost only (no contact is missed at any skin)", fontsize=9)
            ax.set_ylim(bottom=0)
            ax.legend(fontsize=7)


if __name__ == "__main__":
    main()
