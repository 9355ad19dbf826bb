"""Does specialising the kernels per scene pay? One baseline and one change at a time, in one run.

    python examples/benchmarks/specialisation.py [--device cpu] [--n 10000] [--steps 512]

Baseline: Hertz-Mindlin, friction 0.5 (tangential history compiled in), no rolling resistance,
float32. Variants: friction 0 (the kernels carry no history at all), rolling resistance compiled in
(constant torque, mu_r = 0 so the physics is unchanged), the linear law, float64.
"""

import argparse

import warp as wp

from warpdem.apps.bench import format_row, measure

VARIANTS = [
    ("baseline", {}),
    ("frictionless: no history", {"friction": 0.0}),
    ("rolling model compiled in", {"rolling": "constant_torque"}),
    ("linear law", {"law": "linear"}),
    ("float64", {"precision": "float64"}),
]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--n", type=int, default=10000)
    parser.add_argument("--steps", type=int, default=512)
    parser.add_argument("--settle-time", type=float, default=0.08)
    args = parser.parse_args()
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    base = None
    for name, kw in VARIANTS:
        r = measure(args.n, args.device, args.steps, args.settle_time, **kw)
        base = base or r
        print(f"{name:<28} {r['particle_steps_per_s'] / base['particle_steps_per_s']:5.2f}x  {format_row(r)}", flush=True)


if __name__ == "__main__":
    main()
