"""What CUDA fast math (``WARPDEM_STEP_TUNING=fast_math=1``: approximate square roots and
divisions in the step kernel, +30 % on an H200) costs in accuracy, on the time-step study's
reference cases, float32, on a GPU:

    python examples/benchmarks/fast_math_accuracy.py --device cuda:0

Prints, with and without fast math: the elastic head-on collision's energy error and the damped
one's restitution error (means over the study's 8 first-touch phases, at the default dt), and the
resting overlap error of a sphere on a wall at z = 0 and at z = 1 m. The CPU ignores fast math.
"""

import argparse
import os
import sys
import warnings
from pathlib import Path

import numpy as np

import warpdem as wd

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
from timestep import PHASES, head_on, resting_overlap_error  # noqa: E402  (the same reference cases)

from warpdem.engine.tuning import ENVIRONMENT_VARIABLE  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda:0")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    print("| fast math | elastic energy error | restitution error (e = 0.5) | resting overlap error, z = 0 | at z = 1 m |")
    print("|---|---|---|---|---|")
    for fast in (0, 1):
        os.environ[ENVIRONMENT_VARIABLE] = f"fast_math={fast}"
        phases = [(k + 0.5) / PHASES for k in range(PHASES)]
        energy = np.mean([abs(head_on(1.0, 0.2, f, "float32", args.device)[1] - 1.0) for f in phases])
        restitution = np.mean([abs(head_on(0.5, 0.2, f, "float32", args.device)[0] / 0.5 - 1.0) for f in phases])
        rest0 = resting_overlap_error(0.2, "float32", 0.0, args.device)
        rest1 = resting_overlap_error(0.2, "float32", 1.0, args.device)
        print(f"| {'on' if fast else 'off'} | {energy:.3e} | {restitution:.3e} | {rest0:.3e} | {rest1:.3e} |", flush=True)


if __name__ == "__main__":
    main()
