"""Checkpoints: the complete state of a simulation in one HDF5 file, for an exact restart.

A checkpoint holds every device array the next step reads, in the solver's (cell-sorted) order
and as raw bits: particle state and attributes, the neighbour list with its tangential springs,
superquadric warm starts and distance bounds, contact masks and wall springs, the grid, the
status word (rebuild count, non-converged solves), the pair table (run-time friction), the wall
and the periodic-cell control state; plus the step count, the time-step settings, the scene it
came from (JSON of the scene schema) and the code version. Resuming on the same device therefore
continues bitwise identically to the run that was not interrupted.

Files are written to a temporary name in the same directory, flushed to disk and renamed over
the target, so a kill at any moment leaves the previous checkpoint intact. A SHA-256 over the
stored arrays and settings is checked on reading: a corrupt or truncated file, or one from
another format version, is a clear error, never a silently wrong state.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import warp as wp

from warpdem._version import __version__
from warpdem.engine.detection import CellGrid
from warpdem.safety import EnergyWatch
from warpdem.scene.toml import scene_from_dict, scene_to_dict
from warpdem.specimen.box import host_state, host_state_from_json, host_state_to_json, set_host_state

FORMAT = "warpdem-checkpoint"
DISTRIBUTED_FORMAT = "warpdem-distributed-checkpoint"  # the index of a run over MPI ranks (warpdem.parallel.parts)
FORMAT_VERSION = 3  # 2: mesh walls (candidate lists, mesh rebuild time); 3: the cell servo's integral term


class CheckpointError(ValueError):
    """A checkpoint that cannot be used (corrupt, truncated, another version or scene)."""


def _device_arrays(sim) -> dict:
    """Name -> the live device array, for everything a restart must restore."""
    s, nl, m, solver = sim.solver.state, sim.solver.neighbors, sim.model, sim.solver
    arrays = {f"state/{name}": getattr(s, name) for name in vars(s)}
    for name in ("count", "neighbor", "spring", "warm_start", "pair_gap", "pair_force", "pair_torque", "contact_mask",
                 "wall_spring", "wall_contact_mask", "reference_position", "mesh_candidate_count", "mesh_candidate",
                 "mesh_rebuild_time"):
        arrays[f"neighbors/{name}"] = getattr(nl, name)
    arrays.update({"solver/status": solver.status, "solver/rebuild_flag": solver.rebuild_flag,
                   "solver/external_force": solver.external_force,
                   "model/pair_params": m.pair_params, "model/wall_origin": m.wall_origin,
                   "model/wall_velocity": m.wall_velocity, "model/cell": m.cell})
    for prefix, control in (("walls", solver.wall_control), ("cell", solver.cell_control)):
        if control is not None:
            for name, value in vars(control).items():
                if isinstance(value, wp.array):
                    arrays[f"{prefix}/{name}"] = value
    return arrays


def _host_settings(sim) -> dict:
    nl, m = sim.solver.neighbors, sim.model
    settings = {
        "step_count": sim.step_count, "dt": sim.dt, "skin": sim.skin, "parity": sim.solver.parity,
        "block_steps": sim.solver.block_steps, "use_graph": sim.solver.use_graph,
        "rebuild_every_step": sim.solver._trigger < 0, "overlap_warning": sim.overlap_warning,
        "overlap_action": sim.overlap_action, "pair_threads_per_row": sim.solver.pair_threads_per_row,
        "capacity": nl.capacity, "mesh_capacity": nl.mesh_capacity, "grid": {"lo": nl.grid.lo.tolist(), "cell": nl.grid.cell.tolist(),
                                           "dims": list(nl.grid.dims)},
        "radius_max": m.radius_max, "radius_min": m.radius_min, "domain_hi": np.asarray(m.domain_hi).tolist(),
        # set when the model was built; a Simulation built from the scene as it is now (after
        # scale_radii) would derive others
        "domain_lo": np.asarray(m.domain_lo).tolist(), "load_units": [float(u) for u in m.load_units],
    }
    box = sim.specimen
    if box is not None:
        settings["specimen"] = host_state_to_json(host_state(box))
    return settings


def _digest(datasets: dict, text: str) -> str:
    h = hashlib.sha256(text.encode())
    for name in sorted(datasets):
        a = np.ascontiguousarray(datasets[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_checkpoint(sim, path) -> Path:
    """Write the simulation's complete state to ``path`` (atomically: temp file, fsync, rename)."""
    import h5py

    wp.synchronize_device(sim.device)
    path = Path(path)
    datasets = {name: a.numpy() for name, a in _device_arrays(sim).items()}
    if sim.fluid is not None:
        datasets.update(sim.fluid.state_arrays())
    settings = json.dumps(_host_settings(sim), default=float)
    scene = json.dumps(scene_to_dict(sim.scene))
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    _remove_stale_temp_files(path)
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["warpdem_version"] = __version__
            f.attrs["device"] = str(sim.device)
            f.attrs["settings"] = settings
            f.attrs["scene"] = scene
            f.attrs["sha256"] = _digest(datasets, settings + scene)
            for name, value in datasets.items():
                f.create_dataset(name, data=value)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _read_checkpoint(path: Path):
    """(settings, scene dict, datasets, device written on) of a checkpoint, its checksum verified;
    CheckpointError for a file that is not one, another version's, or damaged in any way (h5py's
    RuntimeError on a damaged B-tree, a flipped byte in a text or an attribute name, ...)."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise CheckpointError(f"checkpoint {path}: cannot be read as HDF5 ({e}); truncated or not a checkpoint") from e
    try:
        with f:
            _check_format(f, path)
            settings_text, scene_text = str(f.attrs["settings"]), str(f.attrs["scene"])
            datasets = {}
            f.visititems(lambda name, obj: datasets.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
            if _digest(datasets, settings_text + scene_text) != f.attrs["sha256"]:
                raise CheckpointError(f"checkpoint {path}: the checksum does not match its contents; the file is damaged")
            written_on = str(f.attrs["device"])
        return json.loads(settings_text), json.loads(scene_text), datasets, written_on
    except CheckpointError:
        raise
    except Exception as e:
        raise _damaged(path, e) from e


def _check_format(f, path) -> None:
    if f.attrs.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path}: not a warpdem checkpoint (format {f.attrs.get('format')!r})")
    if int(f.attrs["format_version"]) != FORMAT_VERSION or f.attrs["warpdem_version"] != __version__:
        raise CheckpointError(
            f"checkpoint {path}: written by warpdem {f.attrs['warpdem_version']} (checkpoint format "
            f"{int(f.attrs['format_version'])}); this is warpdem {__version__} (format {FORMAT_VERSION}). A "
            "checkpoint restarts only with the version that wrote it; rerun from the scene file instead")


def _damaged(path, e: Exception) -> CheckpointError:
    return CheckpointError(f"checkpoint {path}: cannot be read ({type(e).__name__}: {e}); the file is damaged "
                           "or not a checkpoint")


def checkpoint_scene(path) -> dict:
    """The scene (in scene_to_dict's form) a checkpoint was written for: what ``--resume``
    compares the scene file with. Reads the scene attribute only (loading the checkpoint then
    verifies its checksum)."""
    import h5py

    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            _check_format(f, path)
            return json.loads(str(f.attrs["scene"]))
    except CheckpointError:
        raise
    except Exception as e:
        raise _damaged(path, e) from e


def _remove_stale_temp_files(path: Path) -> None:
    """The temp files a killed writer left beside ``path`` (.NAME.tmpPID of a process gone)."""
    for stale in path.parent.glob(f".{path.name}.tmp*"):
        pid = stale.name.rsplit(".tmp", 1)[-1]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            stale.unlink(missing_ok=True)
        except PermissionError:
            pass  # another user's live process


def load_checkpoint(path, simulation_class, device=None):
    """A ``simulation_class`` (warpdem.Simulation, which calls this from ``from_checkpoint``)
    restored from a checkpoint; on the device it was written on (or ``device``)."""
    path = Path(path)
    settings, scene_data, datasets, written_on = _read_checkpoint(path)
    sim = simulation_class(scene_from_dict(scene_data), device=device or written_on, dt=settings["dt"],
                     skin=settings["skin"], allow_overlap=True, block_steps=settings["block_steps"],
                     rebuild_every_step=settings["rebuild_every_step"], graph=settings["use_graph"],
                     overlap_warning=settings["overlap_warning"], overlap_action=settings["overlap_action"],
                     neighbor_capacity=settings["capacity"], load_units=settings["load_units"])
    solver, nl, m = sim.solver, sim.solver.neighbors, sim.model
    if nl.capacity != settings["capacity"]:
        nl._allocate_lists(settings["capacity"])
    if nl.mesh_capacity != settings["mesh_capacity"]:
        nl.allocate_mesh_candidates(settings["mesh_capacity"])
    g = settings["grid"]
    m.radius_max, m.radius_min = settings["radius_max"], settings["radius_min"]
    m.domain_lo, m.domain_hi = np.array(settings["domain_lo"]), np.array(settings["domain_hi"])
    nl.grid = CellGrid(lo=np.array(g["lo"]), cell=np.array(g["cell"]), dims=tuple(g["dims"]))
    nl.regrid_arrays()
    solver.parity = settings["parity"]
    solver.pair_threads_per_row = settings["pair_threads_per_row"]
    for name, array in _device_arrays(sim).items():
        if name not in datasets:
            raise CheckpointError(f"checkpoint {path}: {name} is missing; the file does not match its scene")
        value = datasets[name]
        if tuple(array.shape) != tuple(value.shape[: array.ndim]):
            raise CheckpointError(f"checkpoint {path}: {name} has shape {value.shape}, the scene needs {array.shape}")
        array.assign(value)
    solver.refresh_packed()
    solver._invalidate()
    if sim.fluid is not None:
        missing = [name for name in sim.fluid.state_arrays() if name not in datasets]
        if missing:
            raise CheckpointError(f"checkpoint {path}: {missing[0]} is missing; the file does not match its scene")
        sim.fluid.restore_state_arrays(datasets)
    sim.step_count = settings["step_count"]
    if sim.specimen is not None and "specimen" in settings:
        set_host_state(sim.specimen, host_state_from_json(settings["specimen"]))
    sim._refresh_particle_constants()
    sim._energy_watch = EnergyWatch(sim)  # from the restored state
    return sim
