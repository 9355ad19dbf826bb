"""A fluidised bed's pressure plateau, its load on the distributor and its porosity profile.

Glass beads (d = 0.9-1.1 mm, 2500 kg/m^3) deposited dry on a plane, then water pushed up through
the plane (a velocity inlet) at a multiple of Wen & Yu's minimum fluidisation velocity (7.97e-3
m/s for 1 mm glass in water, docs/validation.md). Above U_mf the fluid carries the bed: the
pressure drop between the boundaries equals the bed's buoyant weight per area and the plane
carries nothing. Prints, every 0.02 s: dp / W', the distributor's load / W', the bed's top and
the cell porosity profile; at the end the lag-1 autocorrelation of the bed cells' porosity
(near -1: alternating layers locked to the grid), from the particles' positions (the cells' own
porosity, whether or not the coupling smooths it: ``--smoothing B`` [m], coupling.smoothing).

    python examples/studies/fluidised_bed.py [--u-over-umf 2] [--cells 20] [--duration 0.6] [--smoothing 0]
"""

import argparse

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)
import warpdem as wd  # noqa: E402
from coupling.porosity import porosity_field  # noqa: E402
from warpdem.scene.generate import random_packing  # noqa: E402
from warpdem.specimen.procedures import run_to_equilibrium  # noqa: E402

RHO, MU, G, U_MF = 1000.0, 1.0e-3, 9.81, 7.97e-3
SIDE, HEIGHT = 8e-3, 50e-3


def bed_scene(positions, radii, superficial=None, cells=20, smoothing=None):
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=2500.0, young=1e7, poisson=0.3, friction=0.3, restitution=0.5)
    scene.set_domain((0, 0, 0), (SIDE, SIDE, HEIGHT), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "glass")
    scene.add_spheres(positions, radii, "glass")
    if superficial is not None:
        scene.add_fluid(density=RHO, viscosity=MU, lo=(0, 0, 0), hi=(SIDE, SIDE, HEIGHT), cells=(2, 2, cells),
                        drag_law="ergun_wen_yu", coupling_interval=20, smoothing_length=smoothing,
                        boundaries={**{s: "periodic" for s in ("x-", "x+", "y-", "y+")},
                                    "z-": {"kind": "velocity", "value": superficial},
                                    "z+": {"kind": "pressure", "value": 0.0}})
    return scene


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--u-over-umf", type=float, default=2.0)
    parser.add_argument("--cells", type=int, default=20, help="fluid cells along z (50 mm)")
    parser.add_argument("--duration", type=float, default=0.6)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--smoothing", type=float, default=None, help="the porosity's smoothing length [m]")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    diameters = 1e-3 * np.random.default_rng(args.seed).uniform(0.9, 1.1, 1500)
    positions, radii = random_packing((0, 0, 0), (SIDE, SIDE, HEIGHT), diameters, porosity=0.85, seed=1)
    dry = wd.Simulation(bed_scene(positions, radii), device=args.device, safety_warnings=False)
    dry.run(duration=0.1)
    run_to_equilibrium(dry, unbalanced=0.02, max_time=0.2, kinetic_ratio=None, warn=False)
    sim = wd.Simulation(bed_scene(dry.positions(), dry.radii(), args.u_over_umf * U_MF, args.cells, args.smoothing),
                        device=args.device, safety_warnings=False, allow_overlap=True)
    weight = (np.pi / 6 * (2 * sim.radii()) ** 3).sum() * (2500.0 - RHO) * G / SIDE**2  # buoyant, per area [Pa]
    print(f"{len(radii)} beads, U = {args.u_over_umf:g} U_mf, cells of {HEIGHT / args.cells * 1e3:.2f} mm, "
          f"buoyant weight per area {weight:.2f} Pa")
    plateau, distributor, profiles = [], [], []
    while sim.time < args.duration - 1e-12:
        sim.run(duration=0.02)
        fields = sim.fluid.fields()
        dp = fields["boundary_pressure_z-"].mean() - fields["boundary_pressure_z+"].mean()
        load = -sim.wall_forces()[0, 2] / SIDE**2  # the particles push the plane down: -z on it
        cells = (2, 2, args.cells)  # the cells' own porosity, from the particles
        profile = porosity_field(sim.positions(), sim.radii(), (0, 0, 0), (SIDE / 2, SIDE / 2, HEIGHT / args.cells),
                                 cells, periodic=(True, True, False)).mean(axis=(0, 1))
        print(f"t = {sim.time:.2f} s  dp / W' = {dp / weight:.4f}  distributor / W' = {load / weight:+.4f}  "
              f"top {sim.positions()[:, 2].max() * 1e3:.1f} mm  porosity {np.round(profile[:10], 2).tolist()}",
              flush=True)
        if sim.time > args.duration / 2:
            plateau.append(dp / weight)
            distributor.append(load / weight)
            profiles.append(profile)
    mean = np.mean(profiles, axis=0)
    inside = mean[1:np.argmax(mean > 0.9) - 1]  # the bed's cells, without the bottom one and the surface
    x = inside - inside.mean()
    lag1 = float((x[1:] * x[:-1]).sum() / (x * x).sum()) if len(x) > 2 else float("nan")
    print(f"second half: dp / W' = {np.mean(plateau):.4f} ({min(plateau):.4f}-{max(plateau):.4f}), distributor / W' "
          f"= {np.mean(distributor):+.4f}; bed cells' porosity {np.round(inside, 3).tolist()}, "
          f"std {inside.std():.3f}, lag-1 autocorrelation {lag1:+.2f}")


if __name__ == "__main__":
    main()
