"""Shared by the seepage examples: a sand bed deposited dry under gravity, and the same bed
saturated with water under a prescribed bottom boundary (a scene with a fluid).

The bed: spheres of d = 0.9-1.1 mm (density 2650 kg/m^3) rained from a loose random packing into
a box that is periodic sideways (no wall friction, no wall porosity layer) onto a plane at z = 0,
then brought to rest (unbalanced force ratio < 1 %). Sizes scale with ``width`` (in diameters).
"""

import numpy as np

import warpdem as wd
from warpdem.scene.generate import random_packing
from warpdem.specimen.procedures import run_to_equilibrium

DIAMETER = 1e-3  # mean particle diameter [m]
DENSITY = 2650.0  # quartz [kg/m^3]
WATER = {"density": 1000.0, "viscosity": 1.0e-3}
LATERAL = {"x-": "periodic", "x+": "periodic", "y-": "periodic", "y+": "periodic"}


def sand(scene):
    scene.add_material("sand", density=DENSITY, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)


def deposit_bed(width: float = 12.0, depth: float = 15.0, device=None, seed: int = 2):
    """Deposit a bed ``width`` x ``width`` diameters wide and about ``depth`` deep.
    Returns (positions (N, 3), radii (N,), box side [m], box height [m])."""
    side = width * DIAMETER
    height = 4.0 * depth * DIAMETER  # the loose packing (porosity 0.85) is ~4x the bed
    count = int(1.3 * side * side * height * 0.15 / (np.pi / 6 * DIAMETER**3))
    diameters = DIAMETER * np.random.default_rng(seed).uniform(0.9, 1.1, count)
    positions, radii = random_packing((0, 0, 0), (side, side, height), diameters, porosity=0.85, seed=seed)
    scene = wd.Scene(precision="float32")
    sand(scene)
    scene.set_domain((0, 0, 0), (side, side, height), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    sim = wd.Simulation(scene, device=device)
    sim.run(duration=float(np.sqrt(2 * height / 9.81)))
    # forces only: a lightly loaded float32 bed stays agitated at ~1e-3 of its elastic energy (its
    # contacts span few float32 spacings), which the seepage does not feel
    report = run_to_equilibrium(sim, unbalanced=0.01, max_time=0.5, kinetic_ratio=None)
    print(f"deposited {sim.particle_count} spheres: {report}")
    return sim.positions(), sim.radii(), side, height


def saturated_bed(bed, bottom, cells_per_side: int = 3, fluid_height_cells: int = 8, drag_law="ergun_wen_yu",
                  coupling_interval: int = 20, device=None, precision: str = "float64"):
    """The deposited ``bed`` in water: the fluid box spans the bed's footprint and
    ``fluid_height_cells`` cubic cells upward; ``bottom`` is the z- boundary, z+ is at zero
    excess pressure (the tail water)."""
    positions, radii, side, height = bed
    cell = side / cells_per_side
    scene = wd.Scene(precision=precision)
    sand(scene)
    scene.set_domain((0, 0, 0), (side, side, height), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    scene.add_fluid(**WATER, lo=(0, 0, 0), hi=(side, side, fluid_height_cells * cell),
                    cells=(cells_per_side, cells_per_side, fluid_height_cells), drag_law=drag_law,
                    coupling_interval=coupling_interval,
                    boundaries={**LATERAL, "z-": bottom, "z+": {"kind": "pressure", "value": 0.0}})
    return wd.Simulation(scene, device=device, allow_overlap=True)


def periodic_images(positions, radii, side):
    """The particles and their 8 sideways periodic images (for volumes of regions at the seams)."""
    shifts = [(i * side, j * side, 0.0) for i in (-1, 0, 1) for j in (-1, 0, 1)]
    return np.concatenate([positions + s for s in shifts]), np.tile(radii, len(shifts))


def bed_height(positions, radii) -> float:
    """The height below which 95 % of the particle tops lie [m] (a surface robust to a few loose grains)."""
    return float(np.percentile(positions[:, 2] + radii, 95))


def float64_fluid() -> None:
    """JAX's x64 mode, for a float64 fluid: an application's choice (the library never sets it)."""
    import jax

    jax.config.update("jax_enable_x64", True)


def pyplot():
    """matplotlib.pyplot on a file backend, or None (with a note) when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no figure (pip install 'warpdem[plots]')")
        return None
    return plt
