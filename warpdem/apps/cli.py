"""Command line: ``warpdem run | demo | export | merge | repair | info | bench``."""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import warp as wp

import warpdem as wd
from warpdem.analysis import packing_fraction_in_box
from warpdem.apps.bench import add_arguments
from warpdem.apps.bench import main as bench_main
from warpdem.budget import CPU_CORE_RATE, GPU_RATE, LONG_RUN_STEPS, check_run_length, human_bytes, human_time
from warpdem.errors import SimulationError, check_positive
from warpdem.io.checkpoint import checkpoint_scene
from warpdem.io.hdf5 import repair_results
from warpdem.io.resume import check_resume_scene
from warpdem.io.vtu import export_vtu
from warpdem.parallel.parts import merge_results
from warpdem.parallel.run import launched_on_several_ranks, run_distributed, run_distributed_stages
from warpdem.scene.toml import scene_from_text
from warpdem.specimen.stages import run_stages

DEMO_SCENE = "demo.toml"

# exit codes (docs/output.md, "Exit codes"): 0 done; 2 the input (scene file, option, checkpoint,
# results file) is wrong, the message says which field and why; 3 the run itself went wrong
# (SimulationError: non-finite values, lost contacts, ...); 70 an error warpdem did not expect
# (a bug: rerun with --debug and report the traceback); 130 interrupted (a checkpoint is written)
EXIT_INPUT, EXIT_RUN, EXIT_INTERNAL, EXIT_INTERRUPTED = 2, 3, 70, 130
NO_CUDA_DRIVER = "Could not find or load the NVIDIA CUDA driver"  # what Warp's native library prints


def _quiet_warp(device: str | None = None):
    """Warp initialised for the command line: quiet, and without the native library's "no CUDA
    driver" line on a machine without a GPU unless ``device`` asks for CUDA (a CPU user has
    nothing to do about it). Anything else Warp prints at start-up is passed on."""

    # the CLI is an application: it may set Warp's options (the library never does)
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    sys.stderr.flush()  # (wp.init is a no-op once Warp is initialised)
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:  # the line comes from C, past sys.stderr: catch fd 2
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        lines = caught.read().decode(errors="replace").splitlines()
    wants_cuda = device is not None and device.startswith("cuda")
    for line in lines:
        if wants_cuda or NO_CUDA_DRIVER not in line:
            print(line, file=sys.stderr)
    return wp


def run_scene(scene, device, out_dir: Path, progress: bool = True, duration=None, resume=None,
              scene_from_checkpoint: bool = False, dry_run: bool = False, yes: bool = False) -> int:
    """Run a scene with its [run] and [output] settings; print the summary. Returns an exit code.

    A checkpoint is written to OUT/checkpoint.h5 (``[output] checkpoint``) at the end, every
    ``[output] checkpoint_interval`` [s] if set, and on Ctrl-C / SIGTERM. ``resume``: continue from
    such a checkpoint to the scene's duration (results then go to RESULTS_from_stepN.h5)."""

    run = dict(scene.run_settings)
    file_device = run.pop("device", None)
    device = device or file_device
    file_duration, steps = run.pop("duration", None), run.pop("steps", None)
    if duration is None:
        duration = file_duration
    else:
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
            provenance = (f"# the scene of checkpoint {resume} (run with --scene-from-checkpoint), as JSON\n"
                          + json.dumps(checkpoint_scene(resume)))
        else:
            check_resume_scene(scene, resume)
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

    rate, where = (GPU_RATE, "one GPU") if sim.device.is_cuda else (CPU_CORE_RATE, "one CPU core")
    print(f"estimate              {remaining} steps: about {human_time(remaining * max(sim.particle_count, 1) / rate)} "
          f"(at {rate:.2g} particle-steps/s, typical of {where}); memory at least "
          f"{human_bytes(sim.memory_estimate)}")
    if dry_run:
        print(f"dry run: {remaining} steps of {sim.dt:.4e} s would follow (to t = {sim.time + remaining * sim.dt:.6g} s); "
              "nothing was run or written")
        return 0
    vtu = out_dir / out["vtu"] if out.get("vtu") else None
    with wd.HDF5Writer(path, contacts=bool(out.get("contacts", False)), scene_text=provenance,
                       vtu=vtu) as writer:
        summary = sim.run(steps=remaining, progress=progress, output=writer, output_interval=out.get("interval"),
                          checkpoint=checkpoint, checkpoint_interval=out.get("checkpoint_interval"),
                          allow_long=True)  # (its length was checked before it was built, with --yes)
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

    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    if (scene.fluid.precision or scene.precision) == "float64":
        import jax

        jax.config.update("jax_enable_x64", True)


def cmd_run(args) -> int:
    _quiet_warp(args.device)

    scene = wd.Scene.from_toml(args.scene)

    if scene.fluid is not None:
        _prepare_jax(scene)
    if scene.stages and (args.resume or args.duration is not None):
        raise ValueError("a scene with [[stages]] runs them in full; --from-stage NAME restarts it at a stage "
                         "(not --resume / --duration)")
    if launched_on_several_ranks():  # mpirun -np K with K > 1
        if scene.stages:
            return run_distributed_stages(scene, args.device, Path(args.out), from_stage=args.from_stage,
                                          progress=not args.no_progress, grid=args.grid, dry_run=args.dry_run)
        if args.from_stage:
            raise ValueError(f"--from-stage {args.from_stage!r}: the scene has no [[stages]]")
        if args.scene_from_checkpoint:
            raise ValueError("--scene-from-checkpoint: for a one-rank run (under mpirun the ranks build the scene "
                             "file's scene)")
        if args.resume:
            check_resume_scene(scene, args.resume, base_dir=Path(args.scene).parent, remedy="")
        return run_distributed(scene, args.device, Path(args.out), progress=not args.no_progress,
                               duration=args.duration, resume=args.resume, grid=args.grid, dry_run=args.dry_run,
                               yes=args.yes)
    if args.grid:
        raise ValueError("--grid: the sub-domains of a run under mpirun -np K (K > 1)")
    if scene.stages:
        run_stages(scene, args.device, Path(args.out), from_stage=args.from_stage, progress=not args.no_progress,
                   dry_run=args.dry_run)
        return 0
    if args.from_stage:
        raise ValueError(f"--from-stage {args.from_stage!r}: the scene has no [[stages]]")
    if args.scene_from_checkpoint and not args.resume:
        raise ValueError("--scene-from-checkpoint: only with --resume CHECKPOINT")
    return run_scene(scene, args.device, Path(args.out), progress=not args.no_progress, duration=args.duration,
                     resume=args.resume, scene_from_checkpoint=args.scene_from_checkpoint, dry_run=args.dry_run,
                     yes=args.yes)


def cmd_demo(args) -> int:
    _quiet_warp(args.device)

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

    res = wd.read_results(path)
    x, r = res["position"][-1], res["radius"]
    top = np.percentile(x[:, 2] + r, 95)
    lo, hi = np.array([0.004, 0.004, 0.004]), np.array([0.026, 0.026, top - 0.004])
    if (hi <= lo).any():
        return

    phi = packing_fraction_in_box(x, r, lo, hi)
    print(f"bed height            {top * 1000:.1f} mm; packing fraction in the bulk {phi:.3f}")


def cmd_info(args) -> int:
    wp = _quiet_warp("cuda")  # info reports the devices: the driver line says why there is no GPU

    import h5py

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
    results = Path(args.results)
    if results.name.endswith(".parts.json"):  # the parts of a run on several MPI ranks: merge them first
        results = merge_results(results)
        print(f"merged the parts into {results}")
    written = export_vtu(results, args.vtu)
    for series, paths in written.items():
        if paths:
            print(f"{series:<10} {len(paths)} VTU files and {Path(args.vtu) / (series + '.pvd')}")
    return 0


def cmd_merge(args) -> int:
    print(f"wrote {merge_results(Path(args.index), Path(args.out) if args.out else None)}")
    return 0


def cmd_repair(args) -> int:
    path, snapshots = repair_results(Path(args.results), Path(args.out) if args.out else None)
    print(f"wrote {path}: {snapshots} complete snapshots, closed (any HDF5 tool reads it)")
    return 0


def cmd_bench(args) -> int:
    _quiet_warp(getattr(args, "device", None))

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
    p = sub.add_parser("repair", help="close the results file of a killed run for any HDF5 tool")
    p.add_argument("results", help="results HDF5 file")
    p.add_argument("--out", default=None, help="file to write (default: the results file, replaced)")
    p.set_defaults(func=cmd_repair)
    p = sub.add_parser("info", help="versions and devices")
    p.set_defaults(func=cmd_info)
    p = sub.add_parser("bench", help="throughput benchmark (particle-steps/s, contacts/s)")

    add_arguments(p)
    p.set_defaults(func=cmd_bench)
    args = parser.parse_args(argv)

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
