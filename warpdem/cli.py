"""Command line: ``warpdem run | demo | export | merge | info | bench``."""

from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path

DEMO_SCENE = "demo.toml"

# exit codes (docs/output.md, "Exit codes"): 0 done; 2 the input (scene file, option, checkpoint,
# results file) is wrong, the message says which field and why; 3 the run itself went wrong
# (SimulationError: non-finite values, lost contacts, ...); 70 an error warpdem did not expect
# (a bug: rerun with --debug and report the traceback); 130 interrupted (a checkpoint is written)
EXIT_INPUT, EXIT_RUN, EXIT_INTERNAL, EXIT_INTERRUPTED = 2, 3, 70, 130
LONG_RUN_STEPS = 100_000_000  # a run above this many steps needs --yes (it says how long it would take)
# for the estimate shown with the refusal (docs/performance.md: one H100, one CPU core)
GPU_RATE, CPU_CORE_RATE = 3.0e9, 3.5e6  # particle-steps/s


def _quiet_warp():
    import warp as wp

    # the CLI is an application: it may set Warp's options (the library never does)
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    return wp


def first_difference(a, b, where: str = "") -> str | None:
    """Where two plain-data trees (dicts, lists, values) first differ, as 'key.key[3]: x != y'."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b), key=str):
            if key not in a or key not in b:
                return f"{where}{key}: only in {'the checkpoint' if key in a else 'the scene file'}"
            found = first_difference(a[key], b[key], f"{where}{key}.")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where.rstrip('.')}: {len(a)} entries in the checkpoint, {len(b)} in the scene file"
        for k, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f"{where.rstrip('.')}[{k}].")
            if found:
                return found
        return None
    return None if a == b else f"{where.rstrip('.')}: {a!r} in the checkpoint, {b!r} in the scene file"


def _check_resume_scene(scene, resume) -> None:
    """Refuse a checkpoint written for another scene (its particles would run under this file's
    settings, and the results would name this file's scene as theirs)."""
    import json

    from .checkpoint import checkpoint_scene
    from .scene_toml import scene_to_dict

    difference = first_difference(checkpoint_scene(resume), json.loads(json.dumps(scene_to_dict(scene))))
    if difference:
        raise ValueError(f"--resume {resume}: the checkpoint was written for another scene (first difference: "
                         f"{difference}); resume with the scene file it was written for, or pass "
                         "--scene-from-checkpoint to continue the checkpoint's own scene")


def _human_time(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_run_length(scene, dt: float, total: int, yes: bool) -> None:
    """Refuse a step that the precision cannot hold, and (without ``yes``) a run of more than
    LONG_RUN_STEPS steps, naming its length and what it would take."""
    import numpy as np

    if not np.isfinite(dt) or dt <= 0.0 or (scene.precision == "float32" and float(np.float32(dt)) == 0.0):
        raise ValueError(f"time step dt = {dt!r} s: not a positive step in {scene.precision} (usually the stiffness "
                         "or a tiny particle: check young / normal_stiffness and the radii)")
    if total > LONG_RUN_STEPS and not yes:
        work = float(total) * max(scene.particles.count, 1)
        raise ValueError(
            f"the run is {total:.4g} steps of dt = {dt:.4g} s ({total * dt:.4g} s of simulated time, {work:.3g} "
            f"particle-steps): about {_human_time(work / GPU_RATE)} on one GPU, {_human_time(work / CPU_CORE_RATE)} "
            f"on one CPU core. More than {LONG_RUN_STEPS:.0e} steps needs --yes; or shorten [run] duration, or "
            "check what sets dt (the stiffest material, the smallest particle)")


def run_scene(scene, device, out_dir: Path, progress: bool = True, duration=None, resume=None,
              scene_from_checkpoint: bool = False, dry_run: bool = False, yes: bool = False) -> int:
    """Run a scene with its [run] and [output] settings; print the summary. Returns an exit code.

    A checkpoint is written to OUT/checkpoint.h5 (``[output] checkpoint``) at the end, every
    ``[output] checkpoint_interval`` [s] if set, and on Ctrl-C / SIGTERM. ``resume``: continue from
    such a checkpoint to the scene's duration (results then go to RESULTS_from_stepN.h5)."""
    import warpdem as wd

    run = dict(scene.run_settings)
    file_device = run.pop("device", None)
    device = device or file_device
    file_duration, steps = run.pop("duration", None), run.pop("steps", None)
    if duration is None:
        duration = file_duration
    else:
        from .errors import check_positive

        check_positive("--duration", duration, "s")
        steps = None  # --duration overrides the file's duration or steps
    if duration is None and steps is None:
        raise ValueError("[run]: give duration [s] or steps")
    out = scene.output_settings
    if not dry_run:
        out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / out.get("file", "results.h5")
    checkpoint = out_dir / out.get("checkpoint", "checkpoint.h5")
    for name, target in (("file", path), ("checkpoint", checkpoint)):
        if not target.parent.is_dir() and not (dry_run and target.parent == out_dir):  # now, not at the end
            raise ValueError(f"[output] {name} = {out.get(name)!r}: the directory {target.parent} does not exist")
    provenance = scene.source_text
    if resume is not None:
        if scene_from_checkpoint:
            import json

            from .checkpoint import checkpoint_scene

            provenance = (f"# the scene of checkpoint {resume} (run with --scene-from-checkpoint), as JSON\n"
                          + json.dumps(checkpoint_scene(resume)))
        else:
            _check_resume_scene(scene, resume)
    scene.validate()  # before the step is computed from the materials (names what is missing)
    print(f"warpdem {wd.__version__}: {scene.summary()}")
    if resume is None:
        dt = wd.timestep.time_step_limits(scene).time_step(run.get("dt"), run.get("dt_factor"))
        check_run_length(scene, dt, steps if steps is not None else int(round(duration / dt)), yes)
        sim = wd.Simulation(scene, device=device, **run)
    else:
        sim = wd.Simulation.from_checkpoint(resume, device=device)
        print(f"resumed from {resume} at step {sim.step_count} (t = {sim.time:.6g} s)")
        path = path.with_name(f"{path.stem}_from_step{sim.step_count}{path.suffix}")
    total = steps if steps is not None else int(round(duration / sim.dt))
    if resume is not None:  # a fresh run was checked before it was built
        check_run_length(scene, sim.dt, total - sim.step_count, yes)
    remaining = total - sim.step_count
    if remaining <= 0:
        print(f"nothing to run: the checkpoint is at step {sim.step_count}, the run ends at step {total}")
        return 0
    print(f"device {sim.device} ({sim.device.name}), dt = {sim.dt:.4e} s ({sim.dt / sim.dt_critical:.3f} x critical), "
          f"skin = {sim.skin:.3e} m, neighbour capacity {sim.solver.neighbors.capacity}")
    print(sim.safety_report())
    if dry_run:
        print(f"dry run: {remaining} steps of {sim.dt:.4e} s would follow (to t = {sim.time + remaining * sim.dt:.6g} s); "
              "nothing was run or written")
        return 0
    vtu = out_dir / out["vtu"] if out.get("vtu") else None
    with wd.HDF5Writer(path, contacts=bool(out.get("contacts", False)), scene_text=provenance,
                       vtu=vtu) as writer:
        summary = sim.run(steps=remaining, progress=progress, output=writer, output_interval=out.get("interval"),
                          checkpoint=checkpoint, checkpoint_interval=out.get("checkpoint_interval"))
    print(summary)
    if sim.fluid is not None:
        print(sim.fluid.summary())
    print(f"results               {path}")
    print(f"checkpoint            {checkpoint}")
    if vtu is not None:
        print(f"ParaView              {vtu}/particles.pvd")
    return 0


def _prepare_jax(scene) -> None:
    """A coupled scene: JAX's settings the CLI (an application) may choose and the library does
    not. No preallocation of 75 % of the GPU (Warp allocates beside JAX), and x64 for a float64 fluid.
    Must run before JAX starts; a user's own XLA_PYTHON_CLIENT_PREALLOCATE wins."""
    import os

    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    if (scene.fluid.precision or scene.precision) == "float64":
        import jax

        jax.config.update("jax_enable_x64", True)


def cmd_run(args) -> int:
    _quiet_warp()
    import warpdem as wd

    scene = wd.Scene.from_toml(args.scene)
    from .parallel.run import launched_on_several_ranks

    if scene.fluid is not None:
        _prepare_jax(scene)
    if scene.stages and (args.resume or args.duration is not None):
        raise ValueError("a scene with [[stages]] runs them in full; --from-stage NAME restarts it at a stage "
                         "(not --resume / --duration)")
    if args.dry_run and (scene.stages or launched_on_several_ranks()):
        raise ValueError("--dry-run: for a one-rank run without [[stages]] (not yet for stages or MPI ranks)")
    if launched_on_several_ranks():  # mpirun -np K with K > 1
        from .parallel.run import run_distributed, run_distributed_stages

        if scene.stages:
            return run_distributed_stages(scene, args.device, Path(args.out), from_stage=args.from_stage,
                                          progress=not args.no_progress, grid=args.grid)
        if args.from_stage:
            raise ValueError(f"--from-stage {args.from_stage!r}: the scene has no [[stages]]")
        return run_distributed(scene, args.device, Path(args.out), progress=not args.no_progress,
                               duration=args.duration, resume=args.resume, grid=args.grid)
    if args.grid:
        raise ValueError("--grid: the sub-domains of a run under mpirun -np K (K > 1)")
    if scene.stages:
        from .stages import run_stages

        run_stages(scene, args.device, Path(args.out), from_stage=args.from_stage, progress=not args.no_progress)
        return 0
    if args.from_stage:
        raise ValueError(f"--from-stage {args.from_stage!r}: the scene has no [[stages]]")
    if args.scene_from_checkpoint and not args.resume:
        raise ValueError("--scene-from-checkpoint: only with --resume CHECKPOINT")
    return run_scene(scene, args.device, Path(args.out), progress=not args.no_progress, duration=args.duration,
                     resume=args.resume, scene_from_checkpoint=args.scene_from_checkpoint, dry_run=args.dry_run,
                     yes=args.yes)


def cmd_demo(args) -> int:
    _quiet_warp()
    from .scene_toml import scene_from_text

    text = resources.files("warpdem").joinpath("scenes", DEMO_SCENE).read_text()
    if args.write_scene:
        Path(args.write_scene).write_text(text)
        print(f"wrote {args.write_scene}")
        return 0
    scene = scene_from_text(text, name=DEMO_SCENE)
    code = run_scene(scene, args.device, Path(args.out), progress=not args.no_progress, duration=args.duration)
    if code == 0:
        _print_packing(Path(args.out) / "results.h5")
    return code


def _print_packing(path: Path) -> None:
    """Packing fraction of the deposited bed (bulk region away from walls and free surface)."""
    import numpy as np

    import warpdem as wd

    res = wd.read_results(path)
    x, r = res["position"][-1], res["radius"]
    top = np.percentile(x[:, 2] + r, 95)
    lo, hi = np.array([0.004, 0.004, 0.004]), np.array([0.026, 0.026, top - 0.004])
    if (hi <= lo).any():
        return
    from .analysis import packing_fraction_in_box

    phi = packing_fraction_in_box(x, r, lo, hi)
    print(f"bed height            {top * 1000:.1f} mm; packing fraction in the bulk {phi:.3f}")


def cmd_info(args) -> int:
    wp = _quiet_warp()
    import platform

    import h5py
    import numpy as np

    import warpdem as wd

    wp.init()
    print(f"warpdem {wd.__version__}")
    print(f"python  {platform.python_version()} ({platform.machine()})")
    print(f"warp    {wp.__version__}; numpy {np.__version__}; h5py {h5py.__version__}")
    for d in wp.get_devices():
        print(f"device  {d.alias}: {d.name}" + (f", {d.total_memory / 2**30:.1f} GiB" if d.is_cuda else ""))
    try:
        from mpi4py import MPI

        print(f"mpi     mpi4py with {MPI.Get_library_version().splitlines()[0].strip()}")
    except ImportError:
        print("mpi     mpi4py not installed (pip install '.[mpi]' for warpdem.parallel)")
    return 0


def cmd_export(args) -> int:
    from .vtu import export_vtu

    results = Path(args.results)
    if results.name.endswith(".parts.json"):  # the parts of a run on several MPI ranks: merge them first
        from .parallel.parts import merge_results

        results = merge_results(results)
        print(f"merged the parts into {results}")
    written = export_vtu(results, args.vtu)
    for series, paths in written.items():
        if paths:
            print(f"{series:<10} {len(paths)} VTU files and {Path(args.vtu) / (series + '.pvd')}")
    return 0


def cmd_merge(args) -> int:
    from .parallel.parts import merge_results

    print(f"wrote {merge_results(Path(args.index), Path(args.out) if args.out else None)}")
    return 0


def cmd_bench(args) -> int:
    _quiet_warp()
    from .bench import main as bench_main

    return bench_main(args)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="warpdem", description="DEM for granular soils on NVIDIA Warp")
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p):
        p.add_argument("--device", default=None, help="Warp device: cpu, cuda:0, ... (default: Warp's default)")
        p.add_argument("--out", default="results", help="output directory (default: results)")
        p.add_argument("--duration", type=float, default=None, help="override the run duration [s]")
        p.add_argument("--no-progress", action="store_true", help="no progress bar")

    p = sub.add_parser("run", help="run a scene file")
    p.add_argument("scene", help="scene TOML file")
    p.add_argument("--from-stage", default=None, metavar="NAME",
                   help="a scene with [[stages]]: start at stage NAME from the file the stage before it wrote")
    p.add_argument("--resume", default=None, metavar="CHECKPOINT",
                   help="continue from a checkpoint (written to OUT/checkpoint.h5) to the scene's duration; the "
                        "checkpoint must have been written for this scene file")
    p.add_argument("--dry-run", action="store_true",
                   help="read and check the scene, build the simulation, print its safety report; take no step")
    p.add_argument("--yes", action="store_true", help=f"run even beyond {LONG_RUN_STEPS:.0e} steps")
    p.add_argument("--scene-from-checkpoint", action="store_true",
                   help="with --resume: continue the checkpoint's own scene even where the scene file differs "
                        "(the results then record the checkpoint's scene)")
    p.add_argument("--grid", default=None, metavar="KXxKYxKZ",
                   help="under mpirun: the sub-domains along x, y, z (product = ranks; default: the grid that "
                        "cuts the least area, e.g. slabs across a tall box)")
    common(p)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("demo", help="run the embedded demo (gravity deposition of 5000 spheres)")
    common(p)
    p.add_argument("--write-scene", metavar="PATH", help="write the demo scene file and exit")
    p.set_defaults(func=cmd_demo)
    p = sub.add_parser("export", help="convert a results file for ParaView (VTU snapshots + .pvd)")
    p.add_argument("results", help="results HDF5 file (warpdem run --out DIR writes DIR/results.h5), or the parts' "
                                   "index of a run on several MPI ranks (DIR/results.parts.json: merged first)")
    p.add_argument("--vtu", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("merge", help="one results file from the parts of a run on several MPI ranks")
    p.add_argument("index", help="the parts' index (OUT/results.parts.json)")
    p.add_argument("--out", default=None, help="results file to write (default: the run's, beside the index)")
    p.set_defaults(func=cmd_merge)
    p = sub.add_parser("info", help="versions and devices")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("bench", help="throughput benchmark (particle-steps/s, contacts/s)")
    from .bench import add_arguments

    add_arguments(p)
    p.set_defaults(func=cmd_bench)
    args = parser.parse_args(argv)
    import warnings

    from .errors import SimulationError

    warnings.formatwarning = lambda message, category, *rest, **kw: f"warpdem: {category.__name__}: {message}\n"
    try:
        return args.func(args)
    except KeyboardInterrupt as exc:
        print(f"warpdem: interrupted{': ' + str(exc) if str(exc) else ''}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # one paragraph, never a traceback (unless --debug)
        if args.debug:
            raise
        if isinstance(exc, SimulationError):
            print(f"warpdem: the run failed: {exc}", file=sys.stderr)
            return EXIT_RUN
        if isinstance(exc, (ValueError, TypeError, OSError)):
            print(f"warpdem: error: {exc}", file=sys.stderr)
            return EXIT_INPUT
        print(f"warpdem: internal error ({type(exc).__name__}: {exc}); this is a bug in warpdem or a case it "
              "does not check yet: rerun with --debug for the traceback and report it", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
