"""``warpdem run scene.toml`` under ``mpirun -np K`` (K > 1): the same scene file, on K ranks.

Every rank reads the scene; the run goes through :class:`DistributedSimulation` on the grid of
boxes that cuts the least area through the scene (its domain, else its particles' extent):
slabs across the longest axis, or a 2D or 3D grid where that cuts less; ``--grid KXxKYxKZ``
chooses it. Results go to one part per
rank plus an index, merged into the ordinary results file at the end (:mod:`.parts`); the
checkpoint is one part per rank plus an index (at the end, every ``[output] checkpoint_interval``
and on SIGINT / SIGTERM), and ``--resume`` restarts from it on any number of ranks. A pore fluid
is held whole by every rank (:mod:`.fluid`); rank 0 writes its fields; a specimen box's walls are
moved, and a deformable periodic cell strained, on the loads of every rank's particles
(:mod:`.specimen`). A scene's ``[[stages]]`` run through :func:`run_distributed_stages` (the
element-test procedures on the whole scene, :mod:`.whole_scene`).
"""

from __future__ import annotations

import os
import time as _time
import warnings
from pathlib import Path

import numpy as np
import warp as wp

from warpdem.budget import check_run_length
from warpdem.contact.timestep import time_step_limits
from warpdem.errors import NumericalSafetyWarning
from warpdem.io.hdf5 import read_results
from warpdem.parallel.parts import ResultsPart, merge_results, part_path, write_checkpoint, write_results_index
from warpdem.parallel.runner import DistributedSimulation
from warpdem.progress import ProgressBar
from warpdem.simulation import StopRequest
from warpdem.specimen.stages import run_stages

# [run] keys the distributed run honours; the others are refused (they name single-rank machinery)
RUN_KEYS = ("duration", "steps", "dt", "dt_factor", "skin", "device")
STOP_CHECK_STEPS = 256  # the ranks agree on a stop request this often
_SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE")  # MPICH, Open MPI, MVAPICH


def launched_on_several_ranks() -> bool:
    """Whether this process was started by mpirun/mpiexec among several (from the launcher's
    environment, so that a plain run never imports MPI)."""
    for name in _SIZE_VARIABLES:
        if int(os.environ.get(name, "1") or 1) > 1:
            return True
    return False


def parse_grid(text: str | None, ranks: int):
    """``"2x1x3"`` -> (2, 1, 3), checked against the rank count; None -> None (the runner picks)."""
    if text is None:
        return None
    try:
        grid = tuple(int(k) for k in text.lower().split("x"))
    except ValueError:
        grid = ()
    if len(grid) != 3 or min(grid) < 1:
        raise ValueError(f"--grid {text!r}: three box counts >= 1 as KXxKYxKZ, e.g. 2x2x1")
    if int(np.prod(grid)) != ranks:
        raise ValueError(f"--grid {text}: {int(np.prod(grid))} boxes for {ranks} MPI ranks (their product must be the "
                         "rank count)")
    return grid


def rank_device(device: str, local_rank: int, cuda_count: int) -> str:
    """The Warp device of one rank: ``"cuda"`` (no ordinal) spreads the ranks of one host over its
    GPUs (local rank modulo the GPU count); anything else is taken as given."""
    if device != "cuda":
        return device
    if cuda_count < 1:
        raise ValueError("--device cuda: this host has no CUDA device")
    return f"cuda:{local_rank % cuda_count}"


def check_run_keys(run: dict, also=()) -> None:
    """Refuse ``[run]`` keys the distributed run does not honour (``also``: more that it does)."""
    unknown = sorted(set(run) - set(RUN_KEYS) - set(also))
    if unknown:
        raise ValueError(f"mpirun: [run] {', '.join(unknown)} not supported on several ranks (known: "
                         f"{', '.join(RUN_KEYS + tuple(also))})")


def _rank_device(comm, device: str) -> str:
    """This rank's device: ``"cuda"`` spreads a host's ranks over its GPUs (:func:`rank_device`)."""
    if device != "cuda":
        return device
    from mpi4py import MPI

    local = comm.Split_type(MPI.COMM_TYPE_SHARED)
    try:
        return rank_device(device, local.Get_rank(), wp.get_cuda_device_count())
    finally:
        local.Free()


def dry_run_ranks(dist, remaining: int | None = None) -> str:
    """What a dry run under mpirun reports (every rank calls it: the counts are gathered): the
    particles each rank owns and the steps that would follow."""
    counts = dist.comm.allgather(int(dist.owned_count))
    line = (f"dry run on {len(counts)} ranks: owned particles per rank {counts} (imbalance "
            f"{max(counts) / max(sum(counts) / len(counts), 1e-300) - 1:.2f}); the numerical-safety report of the "
            "whole scene: `warpdem run --dry-run` without mpirun")
    if remaining is not None:
        line += (f"\n{remaining} steps of {dist.dt:.4e} s would follow (to t = {dist.time + remaining * dist.dt:.6g} "
                 "s); nothing was run or written")
    return line


class OnRanks:
    """How :func:`warpdem.specimen.stages.run_stages` builds, restarts and reports a
    DistributedSimulation over ``comm`` (on ``grid`` boxes, else the runner's choice)."""

    kind = "distributed"

    def __init__(self, comm, device, grid):
        self.comm, self.device, self.grid = comm, device, grid
        self.rank = comm.Get_rank()

    def open(self, scene, allow_overlap: bool):
        settings = {k: v for k, v in scene.run_settings.items() if k not in ("duration", "steps", "device")}
        check_run_keys(settings, also=("allow_overlap",))  # (the local Simulations allow overlaps anyway)
        return DistributedSimulation(self.comm, scene, grid=self.grid, device=self.device or "cpu",
                                     dt=settings.get("dt"), dt_factor=settings.get("dt_factor"),
                                     skin=settings.get("skin"))

    def resume(self, checkpoint: Path, scene):
        return DistributedSimulation.from_checkpoint(self.comm, scene, checkpoint, grid=self.grid,
                                                     device=self.device or "cpu")

    def dry_run_report(self, sim) -> str:
        return dry_run_ranks(sim)


def run_distributed_stages(scene, device, out_dir: Path, from_stage=None, progress: bool = True,
                           grid: str | None = None, dry_run: bool = False) -> int:
    """A scene's ``[[stages]]`` on the ranks of MPI.COMM_WORLD (:func:`warpdem.specimen.stages.run_stages`)."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.Get_rank() != 0:  # every rank reaches the same measures and warnings: rank 0 speaks for all
        warnings.filterwarnings("ignore", category=NumericalSafetyWarning)
    device = _rank_device(comm, device or scene.run_settings.get("device") or "cpu")
    run_stages(scene, device, out_dir, from_stage=from_stage, progress=progress, dry_run=dry_run,
               runner=OnRanks(comm, device, parse_grid(grid, comm.Get_size())))
    return 0


def _run_length(run: dict, duration):
    """(steps, duration [s]) of a run: ``duration`` given overrides the scene's [run]."""
    if duration is not None:
        return None, duration
    if run.get("duration") is None and run.get("steps") is None:
        raise ValueError("[run]: give duration [s] or steps")
    return run.get("steps"), run.get("duration")


def _to_next_rebuild(dist, done: int, remaining: int, next_snapshot: int, interval: int, write_snapshot):
    """Single steps until every rank has just rebuilt its list (snapshots written on the way):
    where a superquadric run's checkpoint is taken. A pair's solve depends on which pairs known
    to be apart were solved since the last rebuild (their warm starts), which a checkpoint does
    not hold; a resume rebuilds, so from there it continues bitwise. Returns (done, next_snapshot)."""
    before = dist.decompositions
    while dist.decompositions == before and done < remaining:
        if done == next_snapshot:
            write_snapshot()
            next_snapshot += interval
        dist.step(1)
        done += 1
    return done, next_snapshot


def _build(comm, scene, run: dict, boxes, device, resume, steps, duration, yes: bool, path: Path, say):
    """The DistributedSimulation of a run (new, its length checked first, or resumed from a
    checkpoint), and the results path (a resumed run's named by its first step)."""
    if resume is None:
        dt = time_step_limits(scene).time_step(run.get("dt"), run.get("dt_factor"))
        check_run_length(scene, dt, steps if steps is not None else int(round(duration / dt)), yes)
        dist = DistributedSimulation(comm, scene, grid=boxes, device=device, dt=run.get("dt"),
                                     dt_factor=run.get("dt_factor"), skin=run.get("skin"))
        return dist, path
    dist = DistributedSimulation.from_checkpoint(comm, scene, Path(resume), grid=boxes, device=device)
    say(f"resumed from {resume} at step {dist.step_count} (t = {dist.time:.6g} s) on {comm.Get_size()} ranks")
    return dist, path.with_name(f"{path.stem}_from_step{dist.step_count}{path.suffix}")


def _merge_and_report(dist, out: dict, out_dir: Path, path: Path, checkpoint: Path, done: int, wall: float,
                      ranks: int) -> None:
    """Rank 0 after a run: the parts merged into one results file (and VTU), and the summary."""
    vtu = out_dir / out["vtu"] if out.get("vtu") else None  # written as the parts merge
    merged = merge_results(path.with_name(f"{path.stem}.parts.json"), path, vtu=vtu)
    last = read_results(merged)
    print(f"{done} steps in {wall:.1f} s ({dist.particle_count * done / wall:.3g} particle-steps/s on "
          f"{ranks} ranks), {dist.decompositions} decompositions, load imbalance {dist.imbalance():.3f}\n"
          f"final kinetic energy {last['kinetic_energy'][-1]:.4e} J, coordination {last['coordination_number'][-1]:.3f}")
    print(f"results               {merged}  (parts: {path.stem}.rank*.h5)")
    print(f"checkpoint            {checkpoint}  (parts: {checkpoint.stem}.rank*.h5)")
    if vtu is not None:
        print(f"ParaView              {vtu}/particles.pvd")
    if dist.fluid is not None:
        print(dist.fluid.summary())


def run_distributed(scene, device, out_dir: Path, progress: bool = True, duration=None, resume=None,
                    grid: str | None = None, dry_run: bool = False, yes: bool = False) -> int:
    """The distributed counterpart of ``cli.run_scene`` (same arguments, same files merged);
    ``grid``: ``"KXxKYxKZ"`` boxes (default: the grid that cuts the least area)."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    rank, ranks = comm.Get_rank(), comm.Get_size()
    say = print if rank == 0 else (lambda *a, **k: None)
    boxes = parse_grid(grid, ranks)
    run = dict(scene.run_settings)
    check_run_keys(run)
    device = _rank_device(comm, device or run.get("device") or "cpu")
    steps, duration = _run_length(run, duration)
    out = scene.output_settings
    contacts = bool(out.get("contacts", False))
    if not dry_run:
        out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / out.get("file", "results.h5")
    checkpoint = out_dir / out.get("checkpoint", "checkpoint.h5")
    dist, path = _build(comm, scene, run, boxes, device, resume, steps, duration, yes, path, say)
    total = steps if steps is not None else int(round(duration / dist.dt))
    remaining = total - dist.step_count
    say(f"warpdem: {scene.summary()}\n{ranks} MPI ranks, {dist.decomposition.describe()}, device {device}, "
        f"dt = {dist.dt:.4e} s, skin = {dist.skin:.3e} m (the distributed runner moves every step through the host: "
        "a correctness layer, not yet a fast one)")
    if remaining <= 0:
        say(f"nothing to run: the checkpoint is at step {dist.step_count}, the run ends at step {total}")
        return 0
    if resume is not None:
        check_run_length(scene, dist.dt, remaining, yes)
    if dry_run:
        say(dry_run_ranks(dist, remaining))
        return 0
    interval_time = out.get("interval")
    interval = max(1, int(round(interval_time / dist.dt))) if interval_time else max(1, remaining // 20)
    every = remaining if out.get("checkpoint_interval") is None else max(
        1, int(round(out["checkpoint_interval"] / dist.dt)))
    part = ResultsPart(part_path(path, rank), rank, ranks, len(scene.planes), len(scene.meshes), contacts=contacts,
                       superquadrics=dist.superquadrics,
                       fluid=scene.fluid if rank == 0 else None)
    if rank == 0:
        write_results_index(path, scene.source_text or "", dist.dt, dist.dt_critical, str(device), ranks,
                            contacts=contacts)
    bar = ProgressBar(remaining, enabled=progress and rank == 0)
    t0 = _time.perf_counter()
    done, next_snapshot, next_checkpoint = 0, interval, every
    stop = StopRequest()  # SIGINT / SIGTERM (mpirun forwards them to every rank)
    interrupted = None
    written = []  # the steps of the snapshots written

    def write_snapshot():
        if not written or written[-1] != dist.step_count:
            part.write(dist)
            written.append(dist.step_count)
            if dist.fluid is not None and rank == 0:  # the fluid's numerical-safety checks (the same on every rank)
                dist.fluid.check_stability(dist.time)

    try:
        write_snapshot()
        while done < remaining:
            n = min(next_snapshot - done, next_checkpoint - done, remaining - done, STOP_CHECK_STEPS)
            dist.step(n)
            done += n
            bar.update(done, dist.time)
            stopping = comm.allreduce(stop.requested is not None, op=MPI.LOR)  # all ranks stop together
            if (done == next_checkpoint or stopping) and dist.superquadrics and done < remaining:
                done, next_snapshot = _to_next_rebuild(dist, done, remaining, next_snapshot, interval, write_snapshot)
                next_checkpoint = done  # the checkpoint now (the schedule continues from here)
            if done == next_checkpoint or done == remaining or stopping:
                write_checkpoint(dist, checkpoint, scene.source_text or "")
                next_checkpoint += every if done == next_checkpoint else 0
            if done == next_snapshot or done == remaining or stopping:
                write_snapshot()
                next_snapshot += interval if done == next_snapshot else 0
            if stopping:
                interrupted = KeyboardInterrupt(f"{stop.requested or 'a signal on another rank'} at step "
                                                f"{dist.step_count} (t = {dist.time:.6g} s): checkpoint written to "
                                                f"{checkpoint}, results to {path}")
                break
    finally:
        bar.close()
        part.close()
        stop.release()
    wall = comm.allreduce(_time.perf_counter() - t0, op=MPI.MAX)
    comm.Barrier()
    if rank == 0:
        _merge_and_report(dist, out, out_dir, path, checkpoint, done, wall, ranks)
    else:
        dist.imbalance()  # collective
    if interrupted is not None:
        raise interrupted
    return 0


__all__ = ["launched_on_several_ranks", "parse_grid", "rank_device", "run_distributed", "run_distributed_stages"]
