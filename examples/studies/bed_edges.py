"""Whole-bed pressure drop of a fixed bed whose ends lie anywhere in a cell, against Ergun, with and
without the porosity's smoothing (docs/coupling.md, "Bed edges" and "Smoothing").

The bed is the one of tests/test_coupling_edges.py (a 4 x 4 x 16 simple-cubic lattice of fixed
0.95 mm spheres, clear fluid above and below, a velocity inlet at 5 mm/s, water); the sweep moves
its bottom by a fraction of a cell and changes the cells and the smoothing length.

    python examples/studies/bed_edges.py [--smoothing 0 1e-3 2e-3] [--cells 2e-3 3e-3 5e-3]
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))  # the test's bed, built the same way
from test_coupling_edges import balance, ergun, lattice_bed  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--smoothing", type=float, nargs="+", default=[0.0, 1e-3, 2e-3], help="[m]; 0: off")
    parser.add_argument("--cells", type=float, nargs="+", default=[2e-3, 3e-3, 5e-3], help="cell heights [m]")
    parser.add_argument("--offsets", type=float, nargs="+", default=[0.0, 0.3, 0.6], help="of a cell")
    parser.add_argument("--duration", type=float, default=0.06)
    args = parser.parse_args()
    for b in args.smoothing:
        for cell in args.cells:
            ratios = []
            for offset in args.offsets:
                sim, eps, length, width = lattice_bed(cell, "velocity", 1, offset=offset * cell, smoothing=b or None)
                sim.run(duration=args.duration)
                dp, push, superficial = balance(sim, width)
                ratios.append(dp / ergun(eps, superficial, length))
            print(f"smoothing {b * 1e3:.1f} mm, cells {cell * 1e3:.1f} mm: whole-bed dp / Ergun at ends "
                  f"{args.offsets} of a cell in: {', '.join(f'{r:.3f}' for r in ratios)}", flush=True)


if __name__ == "__main__":
    main()
