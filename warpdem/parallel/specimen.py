"""The specimen box of an element test on several MPI ranks.

Each rank's local Simulation sums the loads of its own particles on the six walls (int64 fixed
point, as one rank does; ghosts add none). After every step the ranks sum these loads
(:class:`.exchange.RankReducer`: integers, exact in any order) and each launches the same wall-control kernel on
the same sums (``Solver.control_walls_now``; the step's own launch of it is off), so every rank
moves the walls as one rank would, bit for bit. At a re-decomposition the walls' whole state
(:func:`box_state`: the planes' anchors and velocities, the servo's positions, learned drift, last
loads, modes, targets and settings, and the box's host settings) passes from each rank's old
local Simulation to its new one. :class:`DistributedSpecimen` is ``DistributedSimulation.specimen``:
the methods of :class:`warpdem.wall_control.SpecimenBox`, called on every rank alike.
"""

import copy
import json

import numpy as np

from ..wall_control import host_state, host_state_from_json, host_state_to_json


def box_state(sim) -> dict:
    """The specimen walls' state in ``sim``: host copies of the wall-control arrays, the wall
    planes (anchors, velocities) and the box's host settings."""
    wc, m, box = sim.solver.wall_control, sim.model, sim.specimen
    device = {name: value.numpy().copy() for name, value in vars(wc).items() if hasattr(value, "numpy")}
    device["wall_origin"], device["wall_velocity"] = m.wall_origin.numpy().copy(), m.wall_velocity.numpy().copy()
    return {"device": device, "host": host_state(box)}


def set_box_state(sim, state: dict) -> None:
    """Give ``sim``'s specimen walls the ``state`` of :func:`box_state`."""
    wc, m, box = sim.solver.wall_control, sim.model, sim.specimen
    for name, value in state["device"].items():
        target = getattr(m, name) if name in ("wall_origin", "wall_velocity") else getattr(wc, name)
        target.assign(value)
    for key, value in state["host"].items():
        setattr(box, key, copy.deepcopy(value))


def write_box_state(group, state: dict) -> None:
    """Store a :func:`box_state` in an HDF5 group (a checkpoint's index)."""
    for name, value in state["device"].items():
        group[name] = value
    group.attrs["host"] = json.dumps(host_state_to_json(state["host"]))


def read_box_state(group) -> dict:
    """A :func:`box_state` from :func:`write_box_state`'s group."""
    return {"device": {name: value[()] for name, value in group.items()},
            "host": host_state_from_json(json.loads(group.attrs["host"]))}


class DistributedSpecimen:
    """``DistributedSimulation.specimen``: the specimen box over the ranks. Control calls
    (``control``, ``set_servo``, ``reset_strain``) and read-outs of the walls (``spans``,
    ``strain``, ``wall_loads``, ...) go to the rank's local box, the same on every rank (call
    them on all ranks alike); :meth:`stress` takes the wall forces of every rank's contacts."""

    def __init__(self, run):
        self._run = run

    def __getattr__(self, name):
        return getattr(self._run.sim.specimen, name)

    def stress(self, contacts: dict | None = None) -> np.ndarray:
        """Boundary stress per axis (3,) [Pa], as ``SpecimenBox.stress``: from the whole scene's
        contacts now (gathered, in one rank's order: one rank's stress bit for bit) or the
        ``contacts`` given (``DistributedSimulation.contacts``). Collective without ``contacts``."""
        run = self._run
        c = run.contacts() if contacts is None else contacts
        return run.sim.specimen.stress_from_wall_forces(run._wall_forces(c))


__all__ = ["DistributedSpecimen", "box_state", "read_box_state", "set_box_state", "write_box_state"]
