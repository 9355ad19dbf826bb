"""Rolling resistance on and off (accuracy-versus-speed issue): what it buys and costs.

    python examples/studies/rolling.py [--count N] [--out docs/img]

A column of spheres (d = 2 mm, mu = 0.5) collapses onto a rough floor; after a fixed time the
heap's height, its spread and its kinetic energy tell whether it has come to rest. Spheres
without rolling resistance keep rolling (a rolling contact dissipates nothing), so they spread
into a layer; constant-torque rolling resistance stops them in a heap. Cost: wall time of the
same run (the rolling model is compiled in only where a scene uses it). With --out:
rolling.png, the heap's spread and kinetic energy against the wall time (the default: off).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from plotting import figure

import warpdem as wd
from warpdem.scene.packing import lattice_positions, uniform_radii


def collapse(count: int, rolling_friction: float, duration: float = 0.6):
    scene = wd.Scene(gravity=(0, 0, -9.81), rolling="constant_torque" if rolling_friction > 0 else "none")
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.3,
                       rolling_friction=rolling_friction)
    width = 0.02
    pos = lattice_positions((-width / 2, -width / 2, 0.0), (width / 2, width / 2, 0.3), 0.0025, jitter=2e-4, seed=1,
                            count=count)
    scene.add_spheres(pos, uniform_radii(len(pos), 0.0009, 0.0011, seed=2), "glass")
    scene.add_plane((0, 0, 0), (0, 0, 1), "glass")
    sim = wd.Simulation(scene, device="cpu")
    t0 = time.perf_counter()
    sim.run(duration=duration)
    wall = time.perf_counter() - t0
    x = sim.positions()
    spread = float(np.percentile(np.hypot(x[:, 0], x[:, 1]), 90))
    return float(x[:, 2].max()), spread, sim.kinetic_energy(), wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=1500)
    parser.add_argument("--out", default=None, help="folder for rolling.png")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    print("| rolling resistance | heap height [mm] | 90 % of spheres within [mm] | kinetic energy [J] | wall time [s] |")
    print("|---|---|---|---|---|")
    rows = []
    for mu_r in (0.0, 0.05, 0.2):
        height, spread, kinetic, wall = collapse(args.count, mu_r)
        label = "off (none compiled)" if mu_r == 0 else f"constant torque, mu_r = {mu_r:g}"
        rows.append((mu_r, spread, kinetic, wall))
        print(f"| {label} | {height * 1e3:.1f} | {spread * 1e3:.1f} | {kinetic:.2e} | {wall:.1f} |")
    if args.out:
        with figure(f"{args.out}/rolling.png", 2, size=(9.0, 3.8)) as (fig, (left, right)):
            for axis, column, ylabel in ((left, 1, "90 % of the spheres within [mm]"),
                                         (right, 2, "kinetic energy after 0.6 s [J]")):
                for mu_r, *values in rows:
                    y = values[column - 1] * (1e3 if column == 1 else 1.0)
                    axis.plot(values[2], y, "*" if mu_r == 0 else "o", ms=12 if mu_r == 0 else 7,
                              color="C3" if mu_r == 0 else "C0")
                    axis.annotate("off (default)" if mu_r == 0 else f"mu_r = {mu_r:g}", (values[2], y), fontsize=7,
                                  xytext=(5, 3), textcoords="offset points")
                axis.set_xlabel("cost: wall time of the run [s] (CPU)")
                axis.set_ylabel(ylabel)
                if column == 2:
                    axis.set_yscale("log")
            left.set_title("a column collapsing: without rolling resistance no heap forms", fontsize=9)


if __name__ == "__main__":
    main()
