"""float32 against float64 (accuracy-versus-speed issue): what single precision costs in accuracy
and saves in time, on cases with known answers.

    python examples/studies/precision.py [--count N] [--out docs/img]

- restitution of a damped head-on collision (e = 0.5, unclipped; mean over 8 touch phases);
- energy of elastic, frictionless spheres in a closed box over 2e5 steps (between collisions);
- the resting overlap of a sphere on a wall against Hertz's, at height 0 and 1 m (float32's
  spacing grows with the coordinate);
- a deposition's bulk packing fraction (N spheres, the demo's materials) and its wall time.
Prints a table (docs/accuracy.md) and, with --out, precision.png: each error against the
deposition's cost for both precisions (float32, the default, starred).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import warpdem as wd
from warpdem.scene.packing import lattice_positions, uniform_radii

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plotting import figure  # noqa: E402
from timestep import NU, PHASES, RHO, E, head_on, resting_overlap_error  # noqa: E402  (the same reference cases)


def restitution_error(precision: str) -> float:
    """Mean relative error of e = 0.5 over 8 touch phases at the default dt (timestep.head_on)."""
    return float(np.mean([abs(head_on(0.5, 0.2, phase, precision)[0] - 0.5) / 0.5
                          for phase in (np.arange(PHASES) + 0.5) / PHASES]))


def energy_drift(precision: str, steps: int = 200_000) -> float:
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision=precision, clip_normal_force=False)
    scene.add_material("m", density=RHO, young=E, poisson=NU, friction=0.0, restitution=1.0)
    pos = lattice_positions((0, 0, 0), (0.04, 0.04, 0.04), 0.02)
    scene.add_spheres(pos, 0.004, "m", velocities=np.random.default_rng(4).normal(0, 0.3, (len(pos), 3)))
    scene.add_box((-0.005,) * 3, (0.045,) * 3, "m")
    sim = wd.Simulation(scene, device="cpu", block_steps=256, safety_warnings=False)
    start, worst = sim.kinetic_energy(), 0.0
    for _ in range(40):
        sim.step(steps // 40)
        if not len(sim.contacts()["i"]):
            worst = max(worst, abs(sim.kinetic_energy() / start - 1.0))
    return worst


def deposition(precision: str, count: int):
    """(bulk packing fraction, wall seconds per simulated second) of a deposition."""
    scene = wd.Scene(gravity=(0, 0, -9.81), precision=precision)
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=0.4, restitution=0.6)
    side = 0.02
    pos = lattice_positions((0, 0, 0), (side, side, 4 * side), 0.0024, jitter=2e-4, seed=1, count=count)
    scene.add_spheres(pos, uniform_radii(len(pos), 0.0009, 0.0011, seed=2), "glass")
    scene.add_box((-1e-4,) * 3, (side + 1e-4, side + 1e-4, 5 * side), "steel")
    sim = wd.Simulation(scene, device="cpu", safety_warnings=False)
    t0 = time.perf_counter()
    sim.run(duration=0.4)
    wall = time.perf_counter() - t0
    x, r = sim.positions(), sim.radii()
    top = np.percentile(x[:, 2] + r, 95)
    band = (x[:, 2] > 0.25 * top) & (x[:, 2] < 0.75 * top)
    solid = float((4 / 3 * math.pi * r[band] ** 3).sum())
    return solid / (side * side * 0.5 * top), wall / 0.4, sim.kinetic_energy()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=2000)
    parser.add_argument("--out", default=None, help="folder for precision.png")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    rows = {}
    for precision in ("float32", "float64"):
        packing, cost, kinetic = deposition(precision, args.count)
        rows[precision] = (restitution_error(precision), energy_drift(precision),
                           abs(resting_overlap_error(precision=precision)),
                           abs(resting_overlap_error(precision=precision, height=1.0)), packing, cost, kinetic)
    print("| precision | restitution error (e = 0.5) | elastic energy drift, 2e5 steps | resting overlap error at x = 0 "
          "| at x = 1 m | deposition packing fraction | wall s per simulated s | KE at the end [J] |")
    print("|---|---|---|---|---|---|---|---|")
    for precision, (rest, drift, near, far, packing, cost, kinetic) in rows.items():
        print(f"| {precision} | {rest:.2e} | {drift:.2e} | {near:.2e} | {far:.2e} | {packing:.4f} | {cost:.1f} | {kinetic:.2e} |")
    if args.out:
        plot(rows, Path(args.out) / "precision.png")


def plot(rows: dict, path) -> None:
    reference = rows["float64"][4]
    errors = {"restitution (e = 0.5)": 0, "elastic energy drift": 1, "resting overlap, contact at 0": 2,
              "resting overlap, contact at 1 m": 3, "packing fraction vs float64": 4}
    with figure(path, size=(6.0, 4.0)) as (fig, ax):
        for k, (label, column) in enumerate(errors.items()):
            costs, values = [], []
            for precision in ("float32", "float64"):
                row = rows[precision]
                value = abs(row[4] - reference) if column == 4 else row[column]
                if column == 4 and precision == "float64":
                    continue  # the reference itself
                costs.append(row[5])
                values.append(max(value, 1e-12))
            ax.loglog(costs, values, "-", color=f"C{k}", label=label)
            ax.loglog(costs[0], values[0], "*", color=f"C{k}", ms=12)  # float32, the default
            if len(costs) > 1:
                ax.loglog(costs[1], values[1], "o", color=f"C{k}")
        ax.set_xlabel("cost: wall seconds per simulated second of the deposition (CPU)")
        ax.set_ylabel("relative error (packing: absolute)")
        ax.set_title("precision: star float32 (default), circle float64", fontsize=9)
        ax.legend(fontsize=7)


if __name__ == "__main__":
    main()
