"""The superquadric contact solver's tolerance and iteration caps (accuracy-versus-speed issue).

    python examples/studies/superquadric_solver.py [--n N] [--device cpu] [--out docs/img]
        [--settings default midway_tolerance=1e-4 ...]

A bed of ellipsoids (1 : 0.75 : 0.6, ``warpdem bench --shape ellipsoid``) is settled with the
default solver. For each setting a float32 simulation continues from that bed for 64 steps
(its warm starts then are a run's) and its contact normal forces are compared with a float64
evaluation of the same state by a solver run far past convergence (midway residual 1e-12,
polish 1e-13 r and 1e-8 rad, caps 200); the cost is the wall time of the next 256 steps and the
mean solver evaluations per contact. The constants of warpdem/superquadric_contact.py are set
before the kernels are built (they are compile-time constants; the caches are cleared between
settings).
"""

import argparse
import sys
import time
import warnings

import numpy as np
import warp as wp

import warpdem as wd
import warpdem.shapes.superquadric.contact as sqc
from warpdem.apps.bench import bench_scene
from warpdem.shapes.superquadric import triangle as superquadric_mesh

DEFAULT = {"midway_tolerance": 1e-5, "midway_cap": 30, "polish_cap": 12}
SETTINGS = [
    {"midway_tolerance": 1e-3}, {"midway_tolerance": 1e-4}, {}, {"midway_tolerance": 1e-6},
    {"midway_cap": 3}, {"midway_cap": 6}, {"midway_cap": 12},
    {"polish_cap": 1}, {"polish_cap": 3}, {"polish_cap": 6},
]
REFERENCE = {"midway_tolerance": 1e-12, "polish_tolerance": (1e-13, 1e-8), "midway_cap": 200, "polish_cap": 200}


def configure(midway_tolerance=1e-5, midway_cap=30, polish_cap=12, polish_tolerance=None):
    """Set the solver's constants and drop every kernel built with the old ones."""
    sqc.MIDWAY_TOLERANCE[wp.float32] = sqc.MIDWAY_TOLERANCE[wp.float64] = midway_tolerance
    if polish_tolerance is not None:
        sqc.NEWTON_TOLERANCE[wp.float64] = polish_tolerance
    else:
        sqc.NEWTON_TOLERANCE[wp.float64] = (1.0e-12, 1.0e-6)
    sqc.MIDWAY_MAX_EVALUATIONS = midway_cap
    sqc.NEWTON_MAX_EVALUATIONS = polish_cap
    superquadric_mesh.NEWTON_MAX_EVALUATIONS = polish_cap
    clear_kernel_factories()


def clear_kernel_factories():
    """Drop every cached kernel factory of warpdem, so the next Simulation rebuilds its kernels
    from the constants set now. All of them, not a list: a factory that kept functions built
    with the old constants (make_contact_funcs did, once it was cached) silently makes the study
    time the default solver under another name."""
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] != "warpdem":
            continue
        for value in vars(module).values():
            if callable(getattr(value, "cache_clear", None)) and getattr(value, "__module__", "") == name:
                value.cache_clear()


def parse_setting(text: str) -> dict:
    """``"default"`` -> {}; ``"midway_cap=3"`` -> {"midway_cap": 3} (a key of DEFAULT)."""
    if text == "default":
        return {}
    name, _, value = text.partition("=")
    if name not in DEFAULT:
        raise SystemExit(f"--settings: unknown {name!r} (known: default, {', '.join(DEFAULT)})")
    return {name: type(DEFAULT[name])(float(value))}


def normal_forces(sim) -> dict:
    c = sim.contacts()
    pairs = c["j"] >= 0
    return {(int(i), int(j)): f for i, j, f in zip(c["i"][pairs], c["j"][pairs], c["normal_force"][pairs])}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", default=None, help="folder for superquadric_solver[_falling].png")
    parser.add_argument("--phase", default="settled", choices=["settled", "falling"],
                        help="the settled bed, or the grains 0.6 of the way through the settling time "
                             "(the bed forming: grains landing and colliding)")
    parser.add_argument("--settings", nargs="+", default=None, metavar="NAME=VALUE",
                        help="only these rows ('default' or e.g. midway_tolerance=1e-4, midway_cap=3; "
                             "each row compiles its own kernels, which costs minutes on a GPU)")
    args = parser.parse_args()
    settings = SETTINGS if args.settings is None else [parse_setting(text) for text in args.settings]
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    configure(**DEFAULT)
    scene, settle = bench_scene(args.n, shape="ellipsoid")
    settled = wd.Simulation(scene, device=args.device)
    settled.run(duration=settle if args.phase == "settled" else 0.6 * settle)
    bed, dt = settled.current_scene(), settled.dt
    print(f"bed: {args.n} ellipsoids, {args.phase}, after {settled.time:.3f} s; kinetic energy "
          f"{settled.kinetic_energy():.3e} J\n")
    print("| setting | particle-steps/s | evaluations/contact | capped solves | median / 99th pct / max "
          "normal-force error | contacts |")
    print("|---|---|---|---|---|---|")
    rows = []
    for change in settings:
        setting = {**DEFAULT, **change}
        configure(**setting)
        sim = wd.Simulation(bed, device=args.device, dt=dt, allow_overlap=True)
        sim.step(64)
        state = sim.current_scene()
        forces = normal_forces(sim)
        evaluations = sim.contacts()["solver_evaluations"]
        evaluations = float(evaluations[evaluations > 0].mean())
        capped_before = sim.solver.nonconverged_count
        wp.synchronize_device(sim.device)
        t0 = time.perf_counter()
        sim.step(256)
        wp.synchronize_device(sim.device)
        rate = args.n * 256 / (time.perf_counter() - t0)
        capped = (sim.solver.nonconverged_count - capped_before) / 256
        configure(**REFERENCE)
        state.precision = "float64"
        reference = normal_forces(wd.Simulation(state, device=args.device, dt=dt, allow_overlap=True))
        common = [k for k in forces if k in reference and reference[k] > 0]
        scale = np.median([reference[k] for k in common])
        errors = np.array([abs(forces[k] - reference[k]) / max(reference[k], 1e-3 * scale) for k in common])
        missing = len(set(reference) ^ set(forces))
        label = ", ".join(f"{k} {v:g}" for k, v in change.items()) or "default"
        rows.append((label, rate, evaluations, errors, change == {}))
        print(f"| {label} | {rate:.3g} | {evaluations:.2f} | {capped:.1f} per step | {np.median(errors):.1e} / "
              f"{np.percentile(errors, 99):.1e} / {errors.max():.1e} | {len(common)} (+{missing} in one only) |",
              flush=True)
    if args.out:
        plot(rows, args.out, "" if args.phase == "settled" else "_falling")


def plot(rows, folder, suffix=""):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # settings whose forces came out the same (the cap did not bind) share one point
    groups = []
    for label, rate, _, errors, is_default in rows:
        key = np.percentile(errors, 99)
        for group in groups:
            if group["error"] == key and abs(group["rate"] / rate - 1) < 0.05:
                group["labels"].append(label)
                group["default"] |= is_default
                break
        else:
            groups.append({"error": key, "rate": rate, "labels": [label], "default": is_default})
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, group in enumerate(groups):
        x, y = 1.0 / group["rate"], group["error"]
        ax.loglog(x, y, "*" if group["default"] else "o", ms=13 if group["default"] else 6,
                  color="C3" if group["default"] else "C0")
        text = " = ".join(sorted(group["labels"], key=lambda t: t != "default"))
        ax.annotate(text if len(text) < 60 else text[:57] + "...", (x, y), fontsize=7,
                    xytext=(5, -10 if k % 2 else 4), textcoords="offset points")
    ax.set_xlabel("cost: wall seconds per particle-step")
    ax.set_ylabel("99th percentile normal-force error")
    ax.set_title(f"superquadric solver: tolerance and caps (star: default){suffix.replace('_', ', ')}")
    fig.tight_layout()
    path = os.path.join(folder, f"superquadric_solver{suffix}.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
