"""Accuracy against cost of the time step (accuracy-versus-speed issue): dt as a fraction of the
Rayleigh step, from 0.02 to 0.5, and what the default step is for other restitutions and friction.

    python examples/studies/timestep.py [--out DIR]

Reference cases with known answers (docs/accuracy.md):
- an elastic head-on collision of two equal spheres (e = 1, unclipped): the kinetic energy after
  it must equal the energy before;
- a damped one (e = 0.5, unclipped): the rebound speed ratio must be 0.5 (Tsuji's mapping is
  exact for the continuous law);
- a sphere settling on a wall under gravity: the resting overlap must be Hertz's
  (3 m g / (4 E* sqrt r))^(2/3).
Collision errors are means over 8 collisions whose first touch falls at different points of a
step. Cost: steps per simulated second (1/dt); the wall time per step does not depend on dt. Writes a
table to stdout and timestep.png (matplotlib) with this material's default step marked, then a
second table: the default step (0.8 x the dense-packing limit, at most 0.2 x the Rayleigh time;
docs/physics.md "Time step") against the Rayleigh time for restitutions 0.05-0.9 with and
without friction.
"""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

import numpy as np
from plotting import figure, mark_default  # examples/studies/plotting.py

import warpdem as wd

FRACTIONS = (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
R, E, NU, RHO, V = 0.002, 1e7, 0.3, 2500.0, 0.5


PHASES = 8  # first touches spread over one step: a single collision's error depends on where it falls


def head_on(restitution: float, fraction: float, phase: float, precision: str = "float64", device: str = "cpu"):
    """(rebound / approach speed ratio, kinetic energy after / before, dt) of a head-on collision
    of two spheres (unclipped law) whose first touch falls ``phase`` (0..1) of a step after the
    start."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision=precision, clip_normal_force=False)
    scene.add_material("m", density=RHO, young=E, poisson=NU, friction=0.0, restitution=restitution)
    dt = fraction * wd.timestep.rayleigh_time_step(_two(scene, 0.0))
    gap = (1.0 + phase) * V * dt  # touching during the second step
    sim = wd.Simulation(_two(scene, gap), device=device, dt=dt, safety_warnings=False)
    before = sim.kinetic_energy()
    touched = False
    while True:
        sim.step(1)
        if len(sim.contacts()["i"]):
            touched = True
        elif touched:
            break
    v = sim.velocities()
    return (v[1, 0] - v[0, 0]) / V, sim.kinetic_energy() / before, sim.dt


def _material():
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0))
    scene.add_material("m", density=RHO, young=E, poisson=NU, friction=0.0, restitution=0.5)
    return scene


def _two(scene, gap):
    """The scene with two spheres approaching head-on at V, ``gap`` [m] apart."""
    import copy

    s = copy.deepcopy(scene)
    half = R + 0.5 * gap + 1e-12
    s.add_spheres([[-half, 0, 0], [half, 0, 0]], R, "m", velocities=[[V / 2, 0, 0], [-V / 2, 0, 0]])
    return s


def resting_overlap_error(fraction: float = 0.2, precision: str = "float64", height: float = 0.0,
                          device: str = "cpu") -> float:
    """Relative error of the resting overlap of a sphere settled on a wall at z = ``height`` [m]
    (float32's spacing grows with the coordinate), against Hertz's (3 m g / (4 E* sqrt r))^(2/3)."""
    scene = wd.Scene(gravity=(0.0, 0.0, -9.81), precision=precision)
    scene.add_material("m", density=RHO, young=E, poisson=NU, friction=0.0, restitution=0.3)
    scene.add_spheres([[0, 0, height + R]], R, "m")
    scene.add_plane((0, 0, height), (0, 0, 1), "m")
    # allow_overlap: in float32 at 1 m the touching start may round into a tiny overlap
    sim = wd.Simulation(scene, device=device, dt=fraction * wd.timestep.rayleigh_time_step(scene),
                        safety_warnings=False, allow_overlap=True)
    sim.run(duration=0.3)
    mass = RHO * 4 / 3 * math.pi * R**3
    e_star = E / (2 * (1 - NU**2))
    expected = (3 * mass * 9.81 / (4 * e_star * math.sqrt(R))) ** (2 / 3)
    return sim.contacts()["overlap"][0] / expected - 1.0


def default_fraction(restitution: float, friction: float) -> float:
    """This study's spheres' default dt / dt_R for a restitution and friction."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0))
    scene.add_material("m", density=RHO, young=E, poisson=NU, friction=friction, restitution=restitution)
    scene = _two(scene, 0.0)
    limits = wd.timestep.time_step_limits(scene)
    return limits.default / limits.rayleigh, limits.critical / limits.rayleigh


def study():
    rows = []
    for f in FRACTIONS:
        phases = (np.arange(PHASES) + 0.5) / PHASES
        elastic = [head_on(1.0, f, p) for p in phases]
        damped = [head_on(0.5, f, p) for p in phases]
        dt = elastic[0][2]
        energy = np.mean([abs(k - 1.0) for _, k, _ in elastic])
        restitution = np.mean([abs(ratio - 0.5) / 0.5 for ratio, _, _ in damped])
        rows.append((f, 1.0 / dt, energy, restitution, abs(resting_overlap_error(f))))
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("."))
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    rows = study()
    print("| dt / dt_Rayleigh | steps per simulated s | elastic energy error | restitution error (e = 0.5) | resting overlap error |")
    print("|---|---|---|---|---|")
    default, _ = default_fraction(0.5, 0.0)  # the collisions' material: e = 0.5, frictionless
    for f, cost, energy, restitution, resting in rows:
        print(f"| {f:g}{' (default)' if np.isclose(f, default) else ''} | {cost:.3g} | {energy:.2e} | {restitution:.2e} | "
              f"{resting:.2e} |")
    print()
    print("| restitution | default dt / dt_R, no friction | dt_critical / dt_R | default dt / dt_R, friction 0.5 | "
          "dt_critical / dt_R | steps against the 0.2 dt_R of earlier versions |")
    print("|---|---|---|---|---|---|")
    for e in (0.05, 0.1, 0.3, 0.5, 0.7, 0.9):
        (d0, c0), (d1, c1) = default_fraction(e, 0.0), default_fraction(e, 0.5)
        print(f"| {e:g} | {d0:.3f} | {c0:.3f} | {d1:.3f} | {c1:.3f} | {0.2 / d1:.2f}x |")
    rows = np.array(rows)
    with figure(args.out / "timestep.png") as (fig, ax):
        for column, label in ((2, "elastic collision: energy error"), (3, "restitution error (e = 0.5)"),
                              (4, "resting overlap error")):
            ax.loglog(rows[:, 1], np.maximum(rows[:, column], 1e-16), "o-", label=label)
        mark_default(ax, 1.0 / (default * wd.timestep.rayleigh_time_step(_two(_material(), 0.0))),
                     f"default dt = {default:.2g} dt_R (e = 0.5, no friction)")
        for f, cost in rows[:, :2]:
            ax.text(cost, 0.02, f"{f:g}", fontsize=7, ha="center", transform=ax.get_xaxis_transform())
        ax.set_xlabel("cost: steps per simulated second (dt / dt_R marked below)")
        ax.set_ylabel("relative error")
        ax.set_title("time step: error against cost (r = 2 mm, E = 10 MPa, 0.5 m/s)", fontsize=9)
        ax.legend(fontsize=7)


if __name__ == "__main__":
    main()
