"""Coupling interval and fluid grid on a moving bed (accuracy-versus-speed issue): heave onset.

    python examples/studies/heave_coupling.py

The bed of fluid_grid.py (about 2450 spheres, d = 0.9-1.1 mm, 12 mm laterally periodic) is
saturated and the excess pressure at its base ramped from 0.6 to 1.4 of Terzaghi's critical
head over 0.1 s, the top held at zero (as tests/test_coupling_runs.py). The bed heaves when its
load on the base falls below 1 % of its buoyant weight; the gradient then, over Terzaghi's
i_c = (Gs - 1)(1 - n), is the figure, for coupling intervals K = 5 ... 200 DEM steps (cells of
4 mm) and cells of 3, 4 and 6 mm (K = 20). Cost: wall seconds per simulated second on this CPU.
"""

import time
import warnings

import numpy as np
from fluid_grid import LATERAL, LENGTH, MU, RHO_F, deposited_bed

import warpdem as wd

G, DENSITY = 9.81, 2650.0
RAMP = 0.1  # s from 0.6 to 1.4 of the critical head
SETTINGS = [(5, 4e-3), (20, 4e-3), (50, 4e-3), (100, 4e-3), (200, 4e-3), (20, 6e-3), (20, 3e-3)]


def heave_onset(bed, interval: int, cell: float):
    """(onset gradient / i_c, wall s per simulated s, response time / fluid step) of one run."""
    positions, radii = bed
    solid = float(np.sum(4 / 3 * np.pi * radii**3))
    height = float(np.max(positions[:, 2] + radii))
    porosity = 1 - solid / (LENGTH * LENGTH * height)
    critical = (DENSITY / RHO_F - 1) * (1 - porosity)
    head_c = critical * RHO_F * G * height
    scene = wd.Scene(precision="float64")
    scene.add_material("sand", density=DENSITY, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0, 0, 0), (LENGTH, LENGTH, 60e-3), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    lateral, vertical = int(round(LENGTH / cell)), int(round(32e-3 / cell))
    bottom = {"kind": "pressure", "value": 0.6 * head_c, "rate": 0.8 * head_c / RAMP}
    scene.add_fluid(density=RHO_F, viscosity=MU, lo=(0, 0, 0), hi=(LENGTH, LENGTH, vertical * cell),
                    cells=(lateral, lateral, vertical), drag_law="ergun_wen_yu", coupling_interval=interval,
                    boundaries={**LATERAL, "z-": bottom, "z+": "pressure"})
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    buoyant_weight = (DENSITY - RHO_F) * G * solid
    chunk = 50  # steps between checks of the base load: the onset's resolution is chunk dt / RAMP x 0.8 i_c
    sim.step(max(chunk, interval))  # compile
    t0, start = time.perf_counter(), sim.time
    onset = None
    while sim.time < 1.2 * RAMP and onset is None:
        sim.step(chunk)
        if abs(sim.wall_forces()[0, 2]) < 0.01 * buoyant_weight:
            onset = sim.scene.fluid.boundary_values(sim.time)[2, 0] / (RHO_F * G * height) / critical
    wall = (time.perf_counter() - t0) / (sim.time - start)
    tau = sim.fluid.response_time()
    return onset, wall, tau / (interval * sim.dt), chunk * sim.dt / RAMP * 0.8


def main():
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    warnings.simplefilter("ignore", UserWarning)
    import jax

    jax.config.update("jax_enable_x64", True)
    bed = deposited_bed()
    print("| K | cell [mm] | response time / fluid step | onset gradient / i_c (resolution) | wall s per simulated s |")
    print("|---|---|---|---|---|")
    for interval, cell in SETTINGS:
        onset, wall, ratio, resolution = heave_onset(bed, interval, cell)
        text = "no heave by 1.4 i_c" if onset is None else f"{onset:.3f} (±{resolution:.3f})"
        print(f"| {interval} | {cell * 1e3:g} | {ratio:.0f} | {text} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
