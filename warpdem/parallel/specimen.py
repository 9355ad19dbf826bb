"""The specimen of an element test on several MPI ranks: a specimen box or a deformable periodic
cell.

Each rank's local Simulation sums its own particles' loads in int64 fixed point, as one rank
does (ghosts add none): a box's loads on its six walls, a cell's stress, stiffness and damping
sums (``Solver.specimen_load_sums``). After every step the ranks sum these integers
(:class:`.exchange.RankReducer`: exact in any order) and each launches the same control kernel on
the same sums (``Solver.control_specimen_now``; the step's own launch of it is off), so every
rank moves the walls, or strains the cell, as one rank would, bit for bit. At a
re-decomposition the specimen's whole state (:func:`specimen_state`: the control's device
arrays, the wall planes or the cell's lengths and rates, and the host settings) passes from each
rank's old local Simulation to its new one. :class:`DistributedSpecimen` is
``DistributedSimulation.specimen``: the methods of :class:`warpdem.specimen.box.SpecimenBox` or
:class:`warpdem.specimen.cell.PeriodicCell`, called on every rank alike.
"""

import json

import numpy as np
import warp as wp

from warpdem.analysis import love_weber_stress
from warpdem.specimen.box import host_state, host_state_from_json, host_state_to_json, set_host_state

# the model's arrays that are part of a specimen's state (names as a checkpoint's index has them)
MODEL_ARRAYS = {"box": ("wall_origin", "wall_velocity"), "cell": ("cell",)}
PER_PARTICLE = ("cell_load",)  # a control's arrays of the rank's own particles (rewritten every step)


def _control(sim):
    solver = sim.solver
    return ("cell", solver.cell_control) if solver.cell_control is not None else ("box", solver.wall_control)


def specimen_state(sim) -> dict:
    """The specimen's state in ``sim``: host copies of its control's device arrays, of the model's
    wall planes (anchors, velocities) or the cell's lengths and rates, and the host settings."""
    kind, control = _control(sim)
    device = {name: value.numpy().copy() for name, value in vars(control).items()
              if isinstance(value, wp.array) and name not in PER_PARTICLE}
    for name in MODEL_ARRAYS[kind]:
        device[name] = getattr(sim.model, name).numpy().copy()
    return {"device": device, "host": host_state(sim.specimen)}


def set_specimen_state(sim, state: dict) -> None:
    """Give ``sim``'s specimen the ``state`` of :func:`specimen_state`. A cell's lengths at the
    last rebuild become its lengths now (``sim`` was built, and its list rebuilt, just now)."""
    kind, control = _control(sim)
    for name, value in state["device"].items():
        if name == "cell":
            value = np.array(value)
            value[2] = value[0]
        (getattr(sim.model, name) if name in MODEL_ARRAYS[kind] else getattr(control, name)).assign(value)
    set_host_state(sim.specimen, state["host"])


def cell_lengths(state: dict) -> np.ndarray:
    """A deformable cell's lengths now [m], (3,), from its :func:`specimen_state` (float64)."""
    return np.array(state["device"]["length"][0], dtype=np.float64)


def write_specimen_state(group, state: dict) -> None:
    """Store a :func:`specimen_state` in an HDF5 group (a checkpoint's index)."""
    for name, value in state["device"].items():
        group[name] = value
    group.attrs["host"] = json.dumps(host_state_to_json(state["host"]))


def read_specimen_state(group) -> dict:
    """A :func:`specimen_state` from :func:`write_specimen_state`'s group."""
    return {"device": {name: value[()] for name, value in group.items()},
            "host": host_state_from_json(json.loads(group.attrs["host"]))}


class DistributedSpecimen:
    """``DistributedSimulation.specimen``: the specimen box or periodic cell over the ranks.
    Control calls (``control``, ``set_servo``, ``reset_strain``) and read-outs of the walls or
    the cell (``spans``, ``strain``, ``wall_loads``, ``cell_loads``, ...) go to the rank's local
    specimen, the same on every rank (call them on all ranks alike); the stresses take the whole
    scene's contacts (gathered, in one rank's order: one rank's stress bit for bit). Collective
    without ``contacts``."""

    def __init__(self, run):
        self._run = run

    def __getattr__(self, name):
        return getattr(self._run.sim.specimen, name)

    def stress(self, contacts: dict | None = None) -> np.ndarray:
        """Normal stress per axis (3,) [Pa], as ``SpecimenBox.stress`` (from the wall forces) or
        ``PeriodicCell.stress`` (the Love-Weber stress's diagonal)."""
        if self._run.deforming:
            return np.diag(self.stress_tensor(contacts)).copy()
        run = self._run
        c = run.contacts() if contacts is None else contacts
        return run.sim.specimen.stress_from_wall_forces(run._wall_forces(c))

    def stress_tensor(self, contacts: dict | None = None) -> np.ndarray:
        """The Love-Weber stress (3, 3) [Pa] over the cell or the box, as the one-rank
        ``stress_tensor``."""

        run = self._run
        c = run.contacts() if contacts is None else contacts
        return love_weber_stress(c, run.positions(), self.volume(), separation=run._separation)


__all__ = ["DistributedSpecimen", "cell_lengths", "read_specimen_state", "set_specimen_state", "specimen_state",
           "write_specimen_state"]
