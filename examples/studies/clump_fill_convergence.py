"""How a clump filled into a grain's mesh approaches the grain as members are added: the table
in docs/physics.md ("Clump templates").

    python examples/studies/clump_fill_convergence.py [--voxels 48] [--spheres 1 5 10 20 40 80]

The grain: a bumpy ellipsoid (half-axes 2, 1.2, 0.8 mm, vertices moved radially by up to 10 %,
seed 3; warpdem.walls.mesh.shapes.ellipsoid), filled by warpdem.clumps.from_mesh.
"""

import argparse
import time

from warpdem.scene import clumps
from warpdem.walls.mesh import shapes as mesh_shapes


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--voxels", type=int, default=48)
    parser.add_argument("--spheres", type=int, nargs="+", default=[1, 5, 10, 20, 40, 80])
    args = parser.parse_args()
    grain = mesh_shapes.ellipsoid((0.002, 0.0012, 0.0008), bumps=0.1, seed=3)
    print("| spheres | volume / mesh's - 1 | largest principal-moment error | mass quadrature error | seconds |")
    print("|---|---|---|---|---|")
    for count in args.spheres:
        t0 = time.perf_counter()
        template, report = clumps.from_mesh(grain, spheres=count, voxels=args.voxels)
        print(f"| {count} | {100 * report.volume_error:+.1f} % | {100 * report.inertia_error:.1f} % | "
              f"{template.error:.1e} | {time.perf_counter() - t0:.1f} |", flush=True)


if __name__ == "__main__":
    main()
