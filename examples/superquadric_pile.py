"""A pile of ellipsoids and superballs poured into a box (superquadric particles).

    python examples/superquadric_pile.py [--device cuda:0] [--n 400] [--duration 0.4] [--out pile.h5]

Half the grains are ellipsoids (2 : 1.5 : 1), half superballs (blockiness 4), randomly oriented on
a loose lattice above a box; they fall and settle under gravity. Writes an HDF5 results file
(positions, orientations, contacts with their points; docs/output.md) and prints the run summary,
the settled bed's solid fraction (grain volume whose centres lie in the interior box over that
box's volume: an estimate), and how the grains lie: the mean |cos| of the angle between each
ellipsoid's shortest axis and the vertical (1: flat, 0.5: random). About 45 s on one CPU core.
"""

import argparse

import numpy as np

import warpdem as wd
from warpdem.scene.bodies import rotation_matrices
from warpdem.shapes.superquadric import shape as sq


def build_scene(n: int) -> wd.Scene:
    scene = wd.Scene(gravity=(0, 0, -9.81), contact="hertz_mindlin", precision="float32")
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.25, friction=0.5, restitution=0.4)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=0.4, restitution=0.5)
    spacing = 2.3e-3
    side = max(4, int(round((n / 3) ** (1 / 3) * 1.2)))
    layers = int(np.ceil(n / side**2))
    width = side * spacing
    pos = wd.packing.lattice_positions((0, 0, 0), (width, width, layers * spacing), spacing, jitter=2e-4, seed=1,
                                       count=n)
    q = wd.packing.random_orientations(n, seed=2)
    half = n // 2
    scene.add_superquadrics(pos[:half], (1.0e-3, 0.75e-3, 0.5e-3), exponents=(1.0, 1.0), material="sand",
                            orientations=q[:half])
    scene.add_superquadrics(pos[half:], (0.75e-3, 0.75e-3, 0.75e-3), blockiness=(4.0, 4.0), material="sand",
                            orientations=q[half:])
    pad = 0.2e-3
    scene.add_box((-pad, -pad, -pad), (width + pad, width + pad, layers * spacing + 2e-3), "steel")
    return scene


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default=None)
    parser.add_argument("--n", type=int, default=400)
    parser.add_argument("--duration", type=float, default=0.4, help="simulated time [s]")
    parser.add_argument("--out", default="pile.h5")
    args = parser.parse_args()

    scene = build_scene(args.n)
    print(scene.summary())
    sim = wd.Simulation(scene, device=args.device)
    with wd.HDF5Writer(args.out, contacts=True) as out:
        print(sim.run(duration=args.duration, progress=True, output=out, output_interval=args.duration / 20))
    print(f"non-converged contact solves: {sim.monitors[-1].nonconverged_contacts}")

    x, p = sim.positions(), scene.particles
    volume = np.array([sq.volume(*s.half_axes, *s.exponents) for s in scene.shapes])[p.shape]
    walls = np.array([pl.point for pl in scene.planes])
    lo = walls[[0, 2, 4], [0, 1, 2]] + 2e-3
    hi = np.array([walls[1, 0], walls[3, 1], np.percentile(x[:, 2], 90)]) - 2e-3
    inside = np.all((x > lo) & (x < hi), axis=1)
    if (hi > lo).all() and inside.any():
        print(f"solid fraction of the interior (estimate): {volume[inside].sum() / np.prod(hi - lo):.3f}")
    ellipsoid = p.shape == p.shape[0]
    short_axis = rotation_matrices(sim.orientations()[ellipsoid])[:, :, 2]
    print(f"ellipsoids lying flat: mean |cos(short axis, vertical)| = {np.abs(short_axis[:, 2]).mean():.3f}")
    print(f"results in {args.out}")


if __name__ == "__main__":
    main()
