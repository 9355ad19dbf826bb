"""Contact-table pressure: the checks on the neighbour list and the mesh history slots.

The neighbour list regrows by itself when a rebuild finds a row longer than its capacity, so a
full table never loses a contact; what can go wrong is that

- it grows past the device's memory (the list is N x capacity; one particle with many
  neighbours sets the capacity of all): :func:`check_list_growth` refuses the regrowth with the
  reason and the remedy before the allocation would fail, and :func:`check_mesh_candidate_growth`
  the same for the candidate triangles of mesh walls;
- it regrows again and again (each regrowth re-records the CUDA graphs): warned once;
- a particle touches more mesh triangles at once than it has history slots
  (``mesh_kernels.MESH_SLOTS``): the contacts beyond them act without tangential history (their
  friction restarts from zero every step); warned once, sampled when the monitors run.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import warp as wp

from warpdem.errors import NumericalSafetyWarning, SimulationError
from warpdem.walls.mesh.kernels import MESH_SLOTS

REGROWTH_WARNING = 2  # regrowths of the neighbour list (more than these) before the monitor says so
MEMORY_MARGIN = 0.9  # of the free memory a regrowth may take


def available_memory(device) -> int | None:
    """Free memory of a Warp device [B]: CUDA's count, or the host's available physical memory for
    the CPU (None where the system does not say)."""
    dev = wp.get_device(device)
    if dev.is_cuda:
        return int(dev.free_memory)
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check_list_growth(neighbors, needed: int, free: int | None) -> None:
    """Raise SimulationError when growing ``neighbors`` (a NeighborList) for ``needed`` entries per
    particle would not fit in ``free`` bytes (None: unknown, no check)."""
    if free is None:
        return
    extra = neighbors.list_bytes(neighbors.grown_capacity(needed))
    if extra <= MEMORY_MARGIN * free:
        return
    causes = ("overlaps far beyond the contact range (a compacting or exploding packing), or a skin of "
              f"{neighbors.skin:.3g} m thick against the particles")
    radius_ratio = neighbors.model.radius_max / neighbors.model.radius_min
    if radius_ratio > 3.0:
        causes = (f"the size range (radius ratio {radius_ratio:.3g}: the largest particles' rows set every "
                  f"particle's capacity), " + causes)
    raise SimulationError(
        f"the neighbour list must grow to {neighbors.grown_capacity(needed)} entries per particle (a particle has "
        f"{needed} neighbours within r_i + r_j + skin): {extra / 2**30:.2f} GiB more, with {free / 2**30:.2f} GiB free "
        f"on {neighbors.model.device}. Likely causes: {causes}. Remedies: a thinner skin "
        "(Simulation(skin=...)), a narrower size range, fewer particles per device, or float32 instead of float64")


def check_mesh_candidate_growth(neighbors, needed: int, free: int | None) -> None:
    """Raise SimulationError when growing the mesh-candidate list for ``needed`` triangles per
    particle would not fit in ``free`` bytes (None: no check)."""
    if free is None:
        return
    capacity = neighbors.grown_capacity(needed)
    extra = 4 * capacity * neighbors.model.particle_count  # int32 triangle indices
    if extra <= MEMORY_MARGIN * free:
        return
    raise SimulationError(
        f"the mesh-candidate list must grow to {capacity} triangles per particle (a particle has {needed} "
        f"triangles within reach): {extra / 2**30:.2f} GiB more, with {free / 2**30:.2f} GiB free on "
        f"{neighbors.model.device}. The mesh is much finer than the particles there: coarsen it (triangles about "
        "the particles' size or larger), or use plane walls for its flat parts")


class ContactTableWatch:
    """The run-time warnings of this module (each once per simulation)."""

    def __init__(self, friction: bool):
        self.friction = friction
        self.warned_regrowth = False
        self.warned_mesh_slots = False

    def check(self, sim, contacts: dict) -> None:
        self._check_regrowth(sim)
        if self.friction and not self.warned_mesh_slots:
            self._check_mesh_slots(sim, contacts)

    def _check_regrowth(self, sim) -> None:
        solver = sim.solver
        if self.warned_regrowth or solver.regrowths <= REGROWTH_WARNING:
            return
        self.warned_regrowth = True
        warnings.warn(
            f"step {sim.step_count}: the neighbour list regrew {solver.regrowths} times, now "
            f"{solver.neighbors.capacity} entries per particle ({solver.bytes_per_particle:.0f} B/particle): start "
            f"with Simulation(..., neighbor_capacity={solver.neighbors.capacity}); a count this high for spheres of "
            "one size means overlaps far beyond the contact range (a compacting or exploding packing)",
            NumericalSafetyWarning, stacklevel=4)

    def _check_mesh_slots(self, sim, contacts: dict) -> None:
        on_mesh = contacts["i"][contacts["mesh"] >= 0]
        if not len(on_mesh):
            return
        ids, counts = np.unique(on_mesh, return_counts=True)
        crowded = ids[counts > MESH_SLOTS]
        if not len(crowded):
            return
        self.warned_mesh_slots = True
        warnings.warn(
            f"step {sim.step_count} (t = {sim.time:.6g} s): {len(crowded)} particles (first id {crowded[0]}) touch more "
            f"than {MESH_SLOTS} mesh triangles at once (at most {counts.max()}); a particle keeps tangential history "
            f"for {MESH_SLOTS} mesh contacts, the others act without it (their friction restarts every step). "
            "Coarsen the mesh where particles sit in its folds (triangles larger than the particles), or use plane "
            "walls there", NumericalSafetyWarning, stacklevel=4)


__all__ = ["ContactTableWatch", "available_memory", "check_list_growth", "check_mesh_candidate_growth",
           "REGROWTH_WARNING"]
