"""A conical hopper (an STL mesh wall) filled with spheres and discharged through its outlet.

    python examples/hopper.py [--count N] [--device cuda:0] [--out DIR]

Steps: write the hopper as an STL file (warpdem.mesh_shapes) and read it back as a mesh wall;
rain spheres into it onto a gate (a plane across the outlet) and let them settle; remove the gate
(a new Simulation from ``current_scene()``: the contacts' history starts afresh, as when a real
gate is pulled) and record the discharged mass against time. The steady mass flow rate is
compared with Beverloo's law W = C rho_b sqrt(g) (D - k d)^(5/2) (C = 0.58, k = 1.5; rho_b the
bulk density of the settled fill), which holds for flat-bottomed silos: a conical hopper flows
faster (Rose & Tanaka's factor (tan theta)^-0.35 for half-angles theta below ~45 degrees), so a
ratio somewhat above 1 is expected. Writes ``hopper.png`` (matplotlib, if installed) and, with
``--out``, the run as results.h5 and VTU files for ParaView.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import warpdem as wd
from warpdem.walls.mesh.shapes import conical_hopper, write_mesh

DENSITY = 2500.0  # glass beads [kg/m^3]


def filling_scene(mesh_file: Path, radius=0.001, top_radius=0.03, outlet_radius=0.006, height=0.03,
                  count=3000, seed=1) -> wd.Scene:
    """The hopper (axis z, outlet at z = 0) from ``mesh_file``, a gate plane across the outlet,
    a catch floor 0.1 m below, and ``count`` spheres (radii 0.9-1.1 ``radius``) in a column above."""
    write_mesh(mesh_file, *conical_hopper(top_radius, outlet_radius, height, segments=48, rings=6))
    scene = wd.Scene(gravity=(0.0, 0.0, -9.81))
    scene.add_material("glass", density=DENSITY, young=5e7, poisson=0.25, friction=0.4, restitution=0.5)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=0.3, restitution=0.5)
    scene.add_mesh(mesh_file, "steel")
    spacing = 2.6 * radius
    rng = np.random.default_rng(seed)
    inner = top_radius - 2 * radius
    side = np.arange(-inner, inner + 1e-12, spacing)
    layers = []
    z = 2.0 * radius
    while sum(len(layer) for layer in layers) < count:
        x, y = np.meshgrid(side, side)
        cone = outlet_radius + (z - radius) / height * (top_radius - outlet_radius)  # the wall's radius just below
        keep = x**2 + y**2 < (min(cone, top_radius) - 2 * radius) ** 2
        layers.append(np.column_stack([x[keep], y[keep], np.full(keep.sum(), z)]))
        z += spacing
    positions = np.concatenate(layers)[:count] + rng.uniform(-0.1, 0.1, (count, 3)) * radius
    scene.add_spheres(positions, rng.uniform(0.9, 1.1, count) * radius, "glass")
    scene.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "steel")  # the gate
    scene.add_plane((0.0, 0.0, -0.1), (0.0, 0.0, 1.0), "steel")  # the catch floor
    return scene


def fill(scene: wd.Scene, device=None, settle_time=0.35, progress=True) -> wd.Simulation:
    sim = wd.Simulation(scene, device=device, dt_factor=0.25)
    sim.run(duration=settle_time, progress=progress)
    return sim


def discharge(filled: wd.Simulation, duration=0.6, samples=30, device=None, progress=True, writer=None):
    """Remove the gate and run; returns (times [s], discharged mass [kg], the simulation)."""
    scene = filled.current_scene()
    scene.planes = scene.planes[1:]  # the gate was the first plane
    sim = wd.Simulation(scene, device=device, dt_factor=0.25, allow_overlap=True)
    masses = sim.masses()
    times, out = [0.0], [0.0]
    for _ in range(samples):
        sim.run(duration=duration / samples, progress=False)
        below = sim.positions()[:, 2] < -2.0 * float(sim.radii().max())
        times.append(sim.time)
        out.append(float(masses[below].sum()))
        if writer is not None:
            writer.write(sim)
        if progress:
            print(f"  t = {sim.time:.3f} s: {below.sum()} of {sim.particle_count} spheres out", flush=True)
    return np.array(times), np.array(out), sim


def beverloo_rate(bulk_density, outlet_diameter, particle_diameter, c=0.58, k=1.5, g=9.81) -> float:
    """Beverloo's mass flow rate [kg/s] through a circular outlet."""
    return c * bulk_density * math.sqrt(g) * max(outlet_diameter - k * particle_diameter, 0.0) ** 2.5


def bulk_density(sim: wd.Simulation, outlet_radius, top_radius, height) -> float:
    """Mass per volume of the fill in the cone between 20 % and 60 % of its height [kg/m^3]."""
    x = sim.positions()
    lo, hi = 0.2 * height, 0.6 * height
    inside = (x[:, 2] > lo) & (x[:, 2] < hi)
    r_lo = outlet_radius + 0.2 * (top_radius - outlet_radius)
    r_hi = outlet_radius + 0.6 * (top_radius - outlet_radius)
    volume = math.pi * (hi - lo) / 3.0 * (r_lo**2 + r_lo * r_hi + r_hi**2)
    return float(sim.masses()[inside].sum() / volume)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=3000)
    parser.add_argument("--device", default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(".")
    out.mkdir(parents=True, exist_ok=True)
    top, outlet, height, radius = 0.03, 0.006, 0.03, 0.001
    scene = filling_scene(out / "hopper.stl", radius, top, outlet, height, count=args.count)
    print(scene.summary())
    print(scene.meshes[0].name, len(scene.meshes[0].triangles), "triangles")
    filled = fill(scene, args.device)
    rho_b = bulk_density(filled, outlet, top, height)
    writer = wd.HDF5Writer(out / "results.h5", vtu=out / "vtu") if args.out else None
    times, mass, sim = discharge(filled, device=args.device, writer=writer)
    if writer is not None:
        writer.close()
    total = float(sim.masses().sum())
    steady = (mass > 0.15 * total) & (mass < 0.6 * total)
    rate = np.polyfit(times[steady], mass[steady], 1)[0] if steady.sum() >= 3 else float("nan")
    expected = beverloo_rate(rho_b, 2 * outlet, 2 * radius)
    theta = math.degrees(math.atan((top - outlet) / height))
    print(f"bulk density {rho_b:.0f} kg/m^3 (solid fraction {rho_b / DENSITY:.3f}); hopper half-angle {theta:.0f} deg")
    print(f"discharge rate {rate * 1e3:.2f} g/s; Beverloo {expected * 1e3:.2f} g/s; ratio {rate / expected:.2f}")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(times, mass * 1e3, "o-", ms=3, label="warpdem")
    t0 = times[steady][0] if steady.any() else 0.0
    m0 = mass[steady][0] if steady.any() else 0.0
    ax.plot(times, np.clip(m0 + expected * (times - t0), 0, None) * 1e3, "--", label="Beverloo (C = 0.58, k = 1.5)")
    ax.set_xlabel("time after opening [s]")
    ax.set_ylabel("discharged mass [g]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "hopper.png", dpi=150)
    print(f"wrote {out / 'hopper.png'}")


if __name__ == "__main__":
    main()
