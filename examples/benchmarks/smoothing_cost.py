"""Cost of the porosity's diffusion smoothing (coupling.smoothing) on a device: milliseconds per
exchange for grids of the coupled bench's size and larger, bandwidth b in cells.

    python examples/benchmarks/smoothing_cost.py --device cuda:0 [--cells 28 64 128] [--bandwidth 1 2 3]
"""

import argparse
import time

import numpy as np
import warp as wp

from coupling.smoothing import PorositySmoother


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--cells", type=int, nargs="+", default=[28, 64, 128], help="cells per axis (a cube)")
    parser.add_argument("--bandwidth", type=float, nargs="+", default=[1.0, 2.0, 3.0], help="b in cells")
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    h = 4e-3  # cell [m] (4 diameters of the bench's 1 mm spheres)
    for precision, dtype in (("float32", wp.float32), ("float64", wp.float64)):
        for n in args.cells:
            field = wp.array(np.random.default_rng(0).uniform(0.35, 1.0, (n, n, n)), dtype=dtype, device=args.device)
            for b in args.bandwidth:
                smoother = PorositySmoother(b * h, (h, h, h), (n, n, n), (False, False, False), dtype, args.device)
                smoother(field)  # compile
                wp.synchronize_device(args.device)
                t0 = time.perf_counter()
                for _ in range(args.repeats):
                    smoother(field)
                wp.synchronize_device(args.device)
                ms = (time.perf_counter() - t0) / args.repeats * 1e3
                print(f"{args.device} {precision} {n}^3 cells, b = {b:g} cells ({smoother.steps} steps): "
                      f"{ms:.3f} ms per exchange", flush=True)


if __name__ == "__main__":
    main()
