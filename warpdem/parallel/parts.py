"""Output and restart of a run over several ranks: one file per rank plus an index.

Results: every rank appends to its own part (``results.rank<r>.h5``) the particles it owns at
each snapshot (ids and state, a variable number of rows since particles migrate) and its share
of the monitors (:meth:`DistributedSimulation.local_monitor`), rank 0 also the fluid's fields; rank 0 writes the index
(``results.parts.json``: the scene, dt, the parts). :func:`merge_results` turns the index into
the ordinary results file (``docs/output.md``), snapshot by snapshot, so no rank ever holds the
whole history; the run merges at its end and ``warpdem merge INDEX`` does it for a killed run.

Checkpoints: every rank writes the state of its particles and their contact history
(``checkpoint.rank<r>.h5``; with a fluid also the force it holds on them), rank 0 the index
(``checkpoint.h5``: the step, dt, skin, the parts, the fluid's and the specimen walls' state).
:func:`read_checkpoint` gathers all parts into the whole scene's state by particle id, which any
number of ranks can restart from (N ranks onto M).
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from warpdem.io.checkpoint import DISTRIBUTED_FORMAT
from warpdem.io.hdf5 import (CONTACT_FIELDS, HDF5Writer, append_contacts, append_rows, create_contact_datasets,
                             fluid_spec_shapes, results_header)
from warpdem.parallel.specimen import read_specimen_state, specimen_state, write_specimen_state
from warpdem.readouts import sort_contacts, state_kinetic_energy
from warpdem.scene.bodies import particle_masses, principal_inertia
from warpdem.scene.toml import scene_from_text

RESULTS_INDEX_FORMAT = "warpdem-results-parts"
CHECKPOINT_FORMAT = DISTRIBUTED_FORMAT
STATE_FIELDS = ("position", "velocity", "angular_velocity")
ROTATION_FIELDS = (("orientation", 4), ("angular_momentum", 3))  # superquadric scenes' parts also hold these


def part_path(path: Path, rank: int) -> Path:
    """``results.h5`` -> ``results.rank3.h5``."""
    return path.with_name(f"{path.stem}.rank{rank}{path.suffix}")


def index_path(path: Path) -> Path:
    """``results.h5`` -> ``results.parts.json``."""
    return path.with_name(f"{path.stem}.parts.json")


class ResultsPart:
    """One rank's results part: append :meth:`write` snapshots, flushed as they come."""

    def __init__(self, path: Path, rank: int, ranks: int, walls: int, meshes: int = 0, contacts: bool = False,
                 superquadrics: bool = False, fluid=None):
        path.parent.mkdir(parents=True, exist_ok=True)
        self.file = h5py.File(path, "w", libver="latest")
        self.file.attrs.update(rank=rank, ranks=ranks)
        s = self.file.create_group("snapshots")
        for name, dtype in (("time", np.float64), ("step", np.int64), ("first", np.int64), ("count", np.int64),
                            ("contact_count", np.int64),
                            ("max_overlap_ratio", np.float64)):
            s.create_dataset(name, (0,), maxshape=(None,), dtype=dtype, chunks=(256,))
        s.create_dataset("wall_force", (0, walls, 3), maxshape=(None, walls, 3), dtype=np.float64, chunks=True)
        for name in ("mesh_force", "mesh_torque"):
            s.create_dataset(name, (0, meshes, 3), maxshape=(None, meshes, 3), dtype=np.float64, chunks=True)
        rows = self.file.create_group("rows")
        rows.create_dataset("id", (0,), maxshape=(None,), dtype=np.int64, chunks=(4096,))
        self.fields = [(name, 3) for name in STATE_FIELDS] + (list(ROTATION_FIELDS) if superquadrics else [])
        for name, width in self.fields:
            rows.create_dataset(name, (0, width), maxshape=(None, width), dtype=np.float64, chunks=(4096, width))
        self.fluid = fluid is not None  # the fluid's (a FluidSpec) fields, each snapshot (one rank's part)
        if self.fluid:
            for name, shape in fluid_spec_shapes(fluid):
                s.create_dataset(name, (0, *shape), maxshape=(None, *shape), dtype=np.float64, chunks=(1, *shape))
        self.contacts = contacts
        if contacts:  # the rank's share of the contacts (DistributedSimulation.owned_contacts), per snapshot
            create_contact_datasets(self.file)
        self.file.swmr_mode = True
        self.snapshots = 0

    def write(self, run) -> None:
        """Append the owned particles and the local monitors of ``run`` (a DistributedSimulation)."""
        state = run._owned_state(attributes=False)
        rows, s = self.file["rows"], self.file["snapshots"]
        first = rows["id"].shape[0]
        for name in ("id", *(name for name, _ in self.fields)):
            append_rows(rows[name], first, state[name])
        count = len(state["id"])
        if self.contacts:  # before the snapshot row: a part killed in between lacks the snapshot, not its contacts
            contacts = run.owned_contacts() or {name: np.zeros((0, *shape), dtype)
                                                for name, (shape, dtype) in CONTACT_FIELDS.items()}
            append_contacts(self.file["contacts"], self.snapshots, contacts)
        values = {"time": run.time, "step": run.step_count, "first": first, "count": count, **run.local_monitor()}
        if self.fluid:
            values.update({f"fluid_{name}": value for name, value in run.fluid.fields().items()})
        for name, value in values.items():
            append_rows(s[name], self.snapshots, [value])
        self.snapshots += 1

    def close(self) -> None:
        self.file.close()


def write_results_index(path: Path, scene_text: str, dt: float, dt_critical: float, device: str, ranks: int,
                        contacts: bool = False) -> Path:
    """Rank 0: the index of the parts of results file ``path``; returns its path. ``contacts``:
    the parts hold the contacts too."""
    index = index_path(path)
    index.write_text(json.dumps({
        "format": RESULTS_INDEX_FORMAT, "scene": scene_text, "dt": dt, "dt_critical": dt_critical, "device": device,
        "parts": [part_path(path, r).name for r in range(ranks)], "results": path.name, "contacts": bool(contacts),
    }, indent=1))
    return index


def merge_results(index: Path, out: Path | None = None, vtu: Path | None = None) -> Path:
    """The ordinary results file from an index and its parts (the snapshots every part has);
    returns its path (default: the index's ``results`` name beside it). The contacts are merged
    too where the parts hold them; ``vtu``: a directory for the ParaView files of each snapshot
    (as a one-rank run's ``[output] vtu`` writes them)."""

    index = Path(index)
    meta = json.loads(index.read_text())
    if meta.get("format") != RESULTS_INDEX_FORMAT:
        raise ValueError(f"{index}: not a warpdem results index (format {meta.get('format')!r})")
    scene = scene_from_text(meta["scene"], name=index.name)
    out = Path(out) if out is not None else index.with_name(meta["results"])
    n = scene.particles.count
    domain = scene.domain
    periodic = domain.periodic if domain is not None else (False, False, False)
    box = np.where(periodic, np.asarray(domain.hi) - np.asarray(domain.lo), 1.0) if domain is not None else np.ones(3)
    header = results_header(scene, dt=meta["dt"], dt_critical=meta["dt_critical"], device=meta["device"],
                            periodic=periodic, box_length=box, scene_text=meta["scene"])
    header["attrs"]["ranks"] = len(meta["parts"])
    files = [h5py.File(index.with_name(name), "r", libver="latest", swmr=True) for name in meta["parts"]]
    try:
        snapshots = min(_complete_snapshots(f) for f in files)
        contacts = bool(meta.get("contacts"))
        writer = HDF5Writer(out, contacts=contacts, scene_text=meta["scene"], vtu=vtu)
        writer.start(header)
        with writer:
            for k in range(snapshots):
                writer.append(_merged_row(files, k, n, scene), _merged_contacts(files, k) if contacts else None)
        counts = np.stack([f["snapshots/count"][:snapshots] for f in files], axis=1)
    finally:
        for f in files:
            f.close()
    with h5py.File(out, "a") as f:  # the load balance over the run: particles owned by each rank
        f["snapshots/rank_particle_count"] = counts
    return out


def _merged_contacts(files, k: int) -> dict:
    """Snapshot ``k``'s contacts from every part, in the order one rank's are
    (:func:`warpdem.readouts.sort_contacts`): a merged file's contacts are one rank's."""
    parts = []
    for f in files:
        c = f["contacts"]
        first, count = int(c["first"][k]), int(c["count"][k])
        parts.append({name: c[name][first:first + count] for name in CONTACT_FIELDS})
    return sort_contacts({name: np.concatenate([p[name] for p in parts]) for name in CONTACT_FIELDS})


def _complete_snapshots(f) -> int:
    s = f["snapshots"]
    complete = min(s[name].shape[0] for name in s)
    rows = f["rows/id"].shape[0]
    while complete and s["first"][complete - 1] + s["count"][complete - 1] > rows:  # killed mid-append
        complete -= 1
    return complete


def _merged_row(files, k: int, n: int, scene) -> dict:
    fields = [(name, 3) for name in STATE_FIELDS]
    fields += [(name, width) for name, width in ROTATION_FIELDS if f"rows/{name}" in files[0]]
    state = {name: np.full((n, width), np.nan) for name, width in fields}
    seen = np.zeros(n, dtype=np.int64)
    monitors = {"contact_count": 0, "max_overlap_ratio": 0.0, "wall_force": np.zeros((len(scene.planes), 3)),
                "mesh_force": np.zeros((len(scene.meshes), 3)), "mesh_torque": np.zeros((len(scene.meshes), 3))}
    times = set()
    for f in files:
        s = f["snapshots"]
        first, count = int(s["first"][k]), int(s["count"][k])
        ids = f["rows/id"][first:first + count]
        for name, _ in fields:
            state[name][ids] = f[f"rows/{name}"][first:first + count]
        seen[ids] += 1
        times.add((float(s["time"][k]), int(s["step"][k])))
        monitors["contact_count"] += int(s["contact_count"][k])
        monitors["max_overlap_ratio"] = max(monitors["max_overlap_ratio"], float(s["max_overlap_ratio"][k]))
        for name in ("wall_force", "mesh_force", "mesh_torque"):
            monitors[name] += s[name][k]
    if len(times) != 1 or not (seen == 1).all():
        raise ValueError(f"snapshot {k}: the parts disagree (times {sorted(times)}; "
                         f"{int((seen == 0).sum())} particles missing, {int((seen > 1).sum())} doubled)")
    time, step = times.pop()
    planes = scene.planes
    walls = np.array([np.asarray(pl.point) + time * np.asarray(pl.velocity) for pl in planes]).reshape(-1, 3)
    masses, inertia = particle_masses(scene), principal_inertia(scene)
    if "orientation" in state:  # superquadrics: from the body momenta, as Simulation.kinetic_energy
        energy = state_kinetic_energy(masses, inertia, state["velocity"], orientations=state["orientation"],
                                      angular_momenta=state.pop("angular_momentum"))
    else:
        energy = state_kinetic_energy(masses, inertia, state["velocity"], state["angular_velocity"])
        state["orientation"] = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    poses = [mw.pose(time) for mw in scene.meshes]
    fluid = {name: f[f"snapshots/{name}"][k] for f in files for name, _ in fluid_spec_shapes(scene.fluid)
             if f"snapshots/{name}" in f} if scene.fluid is not None else {}
    return {
        **fluid,
        "time": time, "step": step, "kinetic_energy": energy,
        "coordination_number": 2.0 * monitors["contact_count"] / n, "max_overlap_ratio": monitors["max_overlap_ratio"],
        "wall_force": monitors["wall_force"], "wall_point": walls, **state,
        "mesh_force": monitors["mesh_force"], "mesh_torque": monitors["mesh_torque"],
        "mesh_pivot": np.array([c for _, c in poses]).reshape(-1, 3),
        "mesh_rotation": np.array([r for r, _ in poses]).reshape(-1, 3, 3),
    }


# ---------------------------------------------------------------------- checkpoints
def write_checkpoint(run, path: Path, scene_text: str) -> None:
    """Every rank: its part of a checkpoint of ``run`` (a DistributedSimulation) at ``path``
    (rank 0 also writes the index ``path``)."""
    comm, rank = run.comm, run.comm.Get_rank()
    state = run._owned_state()
    specimen = None
    if run.specimen is not None:  # the specimen's state (the same on every rank)
        specimen = specimen_state(run.sim)
    history = run.owned_history(state["id"])
    with h5py.File(part_path(path, rank), "w") as f:
        f.attrs.update(rank=rank, step=run.step_count)
        for name, value in state.items():
            f[f"particles/{name}"] = value
        for name, value in history.items():
            f[f"history/{name}"] = value
    comm.Barrier()  # every part is on disk before the index says the checkpoint exists
    if rank == 0:
        tmp = path.with_name(path.name + ".tmp")
        with h5py.File(tmp, "w") as f:
            f.attrs.update(format=CHECKPOINT_FORMAT, step=run.step_count, dt=run.dt, skin=run.skin,
                           load_units=json.dumps([float(u) for u in run.load_units]),
                           grid=json.dumps(run.grid), scene=scene_text,
                           parts=json.dumps([part_path(path, r).name for r in range(comm.Get_size())]))
            if run.fluid is not None:  # the whole fluid (every rank holds the same)
                for name, value in run.fluid.state_arrays().items():
                    f[name] = value
            if specimen is not None:
                write_specimen_state(f.create_group("specimen"), specimen)
        tmp.replace(path)
    comm.Barrier()


def read_checkpoint(path: Path) -> dict:
    """The whole scene's state from a distributed checkpoint: ``step``, ``dt``, ``skin``,
    ``grid`` (the boxes it ran on, None in older files; a resume picks its own), ``load_units``
    (the wall loads' fixed point the run kept since its start), ``scene`` (text),
    ``state`` (fields by particle id), ``history`` (every part's rows) and ``fluid`` (the fluid's
    state arrays, :meth:`coupling.coupled.FluidCoupling.state_arrays`; None without one) and
    ``specimen`` (the specimen box's or cell's state, :func:`.specimen.specimen_state`; None without)."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path}: not a distributed warpdem checkpoint (format {f.attrs.get('format')!r}); "
                             "a one-rank checkpoint restarts with `warpdem run --resume` without mpirun")
        meta = {k: f.attrs[k] for k in ("step", "dt", "skin", "scene")}
        grid = tuple(json.loads(f.attrs["grid"])) if "grid" in f.attrs else None
        load_units = tuple(json.loads(f.attrs["load_units"])) if "load_units" in f.attrs else None
        parts = json.loads(f.attrs["parts"])
        fluid = {f"fluid/{name}": value[()] for name, value in f["fluid"].items()} if "fluid" in f else None
        specimen = None
        if "specimen" in f:
            specimen = read_specimen_state(f["specimen"])
    pieces, histories = [], []
    for name in parts:
        with h5py.File(path.with_name(name), "r") as f:
            if int(f.attrs["step"]) != int(meta["step"]):
                raise ValueError(f"{name}: a part of step {int(f.attrs['step'])}, the index is at {int(meta['step'])}")
            pieces.append({k: v[()] for k, v in f["particles"].items()})
            histories.append({k: v[()] for k, v in f["history"].items()})
    ids = np.concatenate([p["id"] for p in pieces])
    n = len(ids)
    if not np.array_equal(np.sort(ids), np.arange(n)):
        raise ValueError(f"{path}: the parts do not hold every particle once")
    state = {}
    for name in pieces[0]:
        values = np.concatenate([p[name] for p in pieces])
        out = np.empty_like(values)
        out[ids] = values
        state[name] = out
    history = {k: np.concatenate([h[k] for h in histories]) for k in histories[0]}
    return {"step": int(meta["step"]), "dt": float(meta["dt"]), "skin": float(meta["skin"]), "grid": grid,
            "load_units": load_units,
            "scene": str(meta["scene"]), "state": state, "history": history, "fluid": fluid, "specimen": specimen}


__all__ = ["ResultsPart", "merge_results", "read_checkpoint", "write_checkpoint", "write_results_index"]
