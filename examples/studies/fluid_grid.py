"""The fluid grid resolution (accuracy-versus-speed issue): a fixed bed against Ergun.

    python examples/studies/fluid_grid.py [--out docs/img]

About 2450 spheres (d = 0.9-1.1 mm) are deposited dry in a 12 mm laterally periodic box (~15 mm
deep) and held in place; water flows up through them at a superficial velocity of 1 mm/s
(Ergun-Wen-Yu drag, float64). For cells of 6, 4, 3 and 2 mm (about 6 to 2 diameters) the
pressure drop between z = 4 and 10 mm (layer means, linearly interpolated between cell
centres) is compared with Ergun at the slab's geometric porosity and the Sauter diameter, and
with Ergun at the porosity the fluid itself uses there (which isolates the solver from the
porosity mapping). Cost: wall seconds per fluid step on this CPU.
"""

import argparse
import time
import warnings

import numpy as np

import warpdem as wd
from warpdem.analysis.volume import porosity as box_porosity
from warpdem.scene.generate import random_packing
from warpdem.specimen.procedures import run_to_equilibrium

RHO_F, MU = 1000.0, 1e-3
LENGTH, HEIGHT, SUPERFICIAL = 12e-3, 24e-3, 1e-3
Z0, Z1 = 4e-3, 10e-3
CELL_SIZES = (6e-3, 4e-3, 3e-3, 2e-3)
LATERAL = {"x-": "periodic", "x+": "periodic", "y-": "periodic", "y+": "periodic"}


def deposited_bed():
    diameters = 1e-3 * np.random.default_rng(0).uniform(0.9, 1.1, 4000)
    positions, radii = random_packing((0, 0, 0), (LENGTH, LENGTH, 60e-3), diameters, porosity=0.85, seed=2)
    scene = wd.Scene(precision="float32")
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0, 0, 0), (LENGTH, LENGTH, 60e-3), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.12)
    run_to_equilibrium(sim, unbalanced=0.01, max_time=0.3, kinetic_ratio=None)  # forces only, as the study was run
    return sim.positions(), sim.radii()


def ergun(n, d32):
    return (150 * MU * (1 - n) ** 2 * SUPERFICIAL / (n**3 * d32**2)
            + 1.75 * RHO_F * (1 - n) * SUPERFICIAL**2 / (n**3 * d32))


def layer_value(profile, cell, z):
    """A layer-mean profile (cell centres at (k + 1/2) cell) linearly interpolated at height z."""
    centres = (np.arange(len(profile)) + 0.5) * cell
    return float(np.interp(z, centres, profile))


def measure(bed, cell):
    positions, radii = bed
    scene = wd.Scene(precision="float64")
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0, 0, 0), (LENGTH, LENGTH, 60e-3), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    lateral = int(round(LENGTH / cell))
    scene.add_fluid(density=RHO_F, viscosity=MU, lo=(0, 0, 0), hi=(LENGTH, LENGTH, HEIGHT),
                    cells=(lateral, lateral, int(round(HEIGHT / cell))), drag_law="ergun_wen_yu",
                    boundaries={**LATERAL, "z-": {"kind": "velocity", "value": SUPERFICIAL}, "z+": "pressure"})
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    f = sim.fluid
    f.dt = 2e-3  # the fluid's own step; the particles stay where they are
    f.exchange()  # compile
    t0 = time.perf_counter()
    for _ in range(150):
        f.exchange()
    per_step = (time.perf_counter() - t0) / 150
    fields = f.fields()
    pressure = fields["pressure"].mean(axis=(0, 1))
    gradient = (layer_value(pressure, cell, Z0) - layer_value(pressure, cell, Z1)) / (Z1 - Z0)
    # the porosity the fluid sees between Z0 and Z1: cell layers weighted by their overlap
    layers = fields["porosity"].mean(axis=(0, 1))
    edges = np.arange(len(layers) + 1) * cell
    weights = np.clip(np.minimum(edges[1:], Z1) - np.maximum(edges[:-1], Z0), 0, None)
    return gradient, float((layers * weights).sum() / weights.sum()), per_step


def periodic_images(positions, radii):
    shifts = [(i * LENGTH, j * LENGTH, 0.0) for i in (-1, 0, 1) for j in (-1, 0, 1)]
    return np.concatenate([positions + s for s in shifts]), np.tile(radii, len(shifts))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="folder for fluid_grid.png")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    import jax

    jax.config.update("jax_enable_x64", True)
    bed = deposited_bed()
    positions, radii = bed
    d32 = 2 * np.sum(radii**3) / np.sum(radii**2)
    slab = box_porosity(*periodic_images(positions, radii), (0, 0, Z0), (LENGTH, LENGTH, Z1))
    print(f"bed: {len(radii)} spheres, d32 = {d32 * 1e3:.3f} mm, porosity of z = 4-10 mm {slab:.4f}\n")
    print("| cell [mm] | cell / d32 | gradient / Ergun (slab porosity) | fluid's porosity | gradient / Ergun "
          "(fluid's porosity) | wall s per fluid step |")
    print("|---|---|---|---|---|---|")
    rows = []
    for cell in CELL_SIZES:
        gradient, seen, per_step = measure(bed, cell)
        rows.append((cell, gradient / ergun(slab, d32) - 1, gradient / ergun(seen, d32) - 1, per_step))
        print(f"| {cell * 1e3:g}{' (as the tests)' if cell == 4e-3 else ''} | {cell / d32:.1f} | "
              f"{gradient / ergun(slab, d32):.4f} | {seen:.4f} | {gradient / ergun(seen, d32):.4f} | {per_step:.2e} |",
              flush=True)
    if args.out:
        import os

        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for cell, against_slab, against_seen, cost in rows:
            ax.loglog(cost, abs(against_slab), "o", color="C0")
            ax.loglog(cost, max(abs(against_seen), 1e-5), "s", color="C1", mfc="none")
            ax.annotate(f"{cell * 1e3:g} mm", (cost, abs(against_slab)), fontsize=7, xytext=(4, 3),
                        textcoords="offset points")
        ax.plot([], [], "o", color="C0", label="against Ergun at the slab's porosity")
        ax.plot([], [], "s", color="C1", mfc="none", label="against Ergun at the fluid's porosity")
        ax.set_xlabel("cost: wall seconds per fluid step (CPU)")
        ax.set_ylabel("|pressure gradient / Ergun - 1|")
        ax.set_title("fluid grid: error against cost (4 mm: the tests' grid)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = os.path.join(args.out, "fluid_grid.png")
        fig.savefig(path, dpi=120)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
