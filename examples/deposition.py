"""Gravity deposition with the Python API: the README example, runnable.

    python examples/deposition.py [--device cuda:0] [--duration 0.2]

Writes deposit.h5 and prints the run summary and the packing fraction of the bed's interior.
"""

import argparse

import numpy as np

import warpdem as wd


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default=None)
    parser.add_argument("--duration", type=float, default=0.2)
    args = parser.parse_args()

    scene = wd.Scene(gravity=(0, 0, -9.81), contact="hertz_mindlin", precision="float32")
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=0.4, restitution=0.6)
    scene.set_pair("glass", "steel", friction=0.3)
    positions = wd.packing.lattice_positions((0, 0, 0), (0.02, 0.02, 0.04), 0.0025, jitter=2e-4, seed=1)
    radii = wd.packing.uniform_radii(len(positions), 0.0009, 0.0011, seed=2)
    scene.add_spheres(positions, radii, material="glass")
    scene.add_box((-1e-4,) * 3, (0.0201, 0.0201, 0.06), material="steel")

    sim = wd.Simulation(scene, device=args.device)
    with wd.HDF5Writer("deposit.h5", contacts=True) as out:
        print(sim.run(duration=args.duration, progress=True, output=out, output_interval=0.01))
    x, r = sim.positions(), sim.radii()
    top = np.percentile(x[:, 2] + r, 95)
    phi = wd.analysis.packing_fraction_in_box(x, r, (0.003, 0.003, 0.003), (0.017, 0.017, top - 0.003))
    print(f"bed height {top * 1e3:.1f} mm, packing fraction {phi:.3f}, "
          f"floor carries {-sim.wall_forces()[4, 2]:.4f} N of {sim.masses().sum() * 9.81:.4f} N weight")


if __name__ == "__main__":
    main()
