"""Broad phase: the cell grid, the persistent Verlet list with contact history, and its rebuild.

A rebuild sorts particles by cell (stable radix sort, so the order is deterministic), reorders
every per-particle array into that order (neighbours then sit close in memory), finds each
particle's neighbours within r_i + r_j + skin and carries each pair's tangential spring over from
the old list. It is needed only when some particle has moved more than skin/2 since the last one;
the step kernel raises ``rebuild_flag`` and ``wp.capture_if`` runs the rebuild on the device.

Cost note: there is one grid with cells of at least 2 r_max + skin. With a radius ratio of 10 a
small particle sees up to ~1000x more candidates than in a monodisperse packing and the list
capacity is set by the largest particle's neighbour count (memory N x capacity); correct, but
slow. Multi-level grids are the subject of the GPU-throughput issue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from warpdem.engine import groups
from warpdem.engine.detection_kernels import detection_kernels
from warpdem.engine.model import Model, State
from warpdem.walls.mesh.kernels import INITIAL_MESH_CAPACITY, MESH_SLOTS, mesh_candidate_kernel

MAX_CELLS_PER_PARTICLE = 4  # the grid is coarsened beyond this many cells per particle
DEFORMING_CELL_ROOM = 1.1  # a deforming periodic cell's grid cells, in interaction ranges
INITIAL_CAPACITY = 16
GROWTH = 1.25


@dataclass
class CellGrid:
    """Uniform grid over [lo, lo + dims * cell] [m]."""

    lo: np.ndarray
    cell: np.ndarray  # (3,) cell edge [m]
    dims: tuple  # (3,) cells per axis

    @property
    def cell_count(self) -> int:
        return int(np.prod(self.dims))

    @classmethod
    def build(cls, model: Model, skin: float, radius_max: float | None = None) -> "CellGrid":
        """The grid for interaction range 2 radius_max + skin (default: the model's largest radius);
        a deforming cell's has cells 10 % longer than that, so that a few blocks of its strain need
        no new grid (Solver._follow_cell)."""
        reach = 2.0 * (model.radius_max if radius_max is None else radius_max) + skin
        extent = np.maximum(model.domain_hi - model.domain_lo, reach)
        budget = max(4096, MAX_CELLS_PER_PARTICLE * model.particle_count)
        cell = DEFORMING_CELL_ROOM * reach if model.config.deforming_cell else reach
        while True:
            dims = [
                max(1, int(math.floor(extent[a] / cell))) if model.periodic[a] else max(1, int(math.ceil(extent[a] / cell)))
                for a in range(3)
            ]
            if np.prod(dims, dtype=np.float64) <= budget:
                break
            cell *= 1.26
        for a in range(3):
            if model.periodic[a] and extent[a] < 2.0 * reach:
                raise ValueError(
                    f"periodic length along axis {'xyz'[a]} = {extent[a]:.6g} m: must be at least "
                    f"2 (2 r_max + skin) = {2 * reach:.6g} m so that each pair has one nearest image"
                )
        cell_vec = np.array([extent[a] / dims[a] if model.periodic[a] else cell for a in range(3)])
        return cls(lo=np.array(model.domain_lo, dtype=np.float64), cell=cell_vec, dims=tuple(dims))


class NeighborList:
    """Persistent full Verlet list with tangential springs, plus the buffers a rebuild needs.

    ``neighbor[k, i]`` is the sorted index of i's k-th neighbour (k < ``count[i]``), ``spring[k, i]``
    that pair's tangential spring [m], ``wall_spring[w, i]`` the spring of i against wall w (with
    mesh walls, rows from ``model.wall_count`` on are the mesh contact slots of
    :mod:`warpdem.walls.mesh.kernels`; ``mesh_candidate[k, i]`` are i's candidate triangles), and
    (superquadric scenes only) ``warm_start[k, i]`` the pair's last midway point relative to the
    centre of the pair's lower-id particle [m] (0: none).
    """

    def __init__(self, model: Model, skin: float, capacity: int = INITIAL_CAPACITY, touching_first: bool = False,
                 rows_by_id: bool = False, split_pair_solve: bool = False):
        self.model = model
        self.split_pair_solve = bool(split_pair_solve) and model.config.superquadrics
        self.skin = float(skin)
        self.grid = CellGrid.build(model, self.skin)
        self.kernels = detection_kernels(model.config.float_type, model.periodic, model.config.superquadrics,
                                         model.config.deforming_cell, touching_first, rows_by_id)
        n, dev, v3 = model.particle_count, model.device, model.vec3
        self.keep_springs = model.config.friction
        self.count = wp.zeros(n, dtype=wp.int32, device=dev)
        self.new_count = wp.zeros(n, dtype=wp.int32, device=dev)
        self.reference_position = wp.zeros(n, dtype=v3, device=dev)
        walls = model.wall_count + (2 * MESH_SLOTS if model.config.meshes else 0) if self.keep_springs else 0
        self.wall_spring = wp.zeros((walls, n), dtype=v3, device=dev)
        self.sorted_wall_spring = wp.zeros((walls, n), dtype=v3, device=dev)
        # bit k: entry k (wall k) was touching after the last step, so its spring may be set
        self.contact_mask = wp.zeros(n, dtype=wp.uint32, device=dev)
        self.new_contact_mask = wp.zeros(n, dtype=wp.uint32, device=dev)
        self.wall_contact_mask = wp.zeros(n, dtype=wp.uint32, device=dev)
        self.sorted_wall_contact_mask = wp.zeros(n, dtype=wp.uint32, device=dev)
        self.keys = wp.zeros(2 * n, dtype=wp.int32, device=dev)
        self.order = wp.zeros(2 * n, dtype=wp.int32, device=dev)
        self.cell_start = wp.zeros(self.grid.cell_count, dtype=wp.int32, device=dev)
        self.cell_end = wp.zeros(self.grid.cell_count, dtype=wp.int32, device=dev)
        self.key_bits = max(1, int(self.grid.cell_count - 1).bit_length())
        self.capacity = 0
        self._allocate_lists(capacity)
        # each particle's id in the whole scene (scene order): what rows are sorted by with
        # rows_by_id, and a superquadric pair's canonical order (superquadric_pass)
        self.rows_by_id = bool(rows_by_id)
        self.keyed = self.rows_by_id or model.config.superquadrics  # else a placeholder, never read
        self.row_key = wp.array(np.arange(n if self.keyed else 1, dtype=np.int32), device=dev)
        # mesh walls: candidate triangles per particle, the time of the last rebuild [s]
        self.mesh_kernel = mesh_candidate_kernel(model.config.float_type, model.config.moving_meshes)
        self.mesh_rebuild_time = wp.zeros(1, dtype=wp.float64, device=dev)
        self.mesh_candidate_count = wp.zeros(n if model.config.meshes else 1, dtype=wp.int32, device=dev)
        self.allocate_mesh_candidates(INITIAL_MESH_CAPACITY if model.config.meshes else 0)
        self.clock, self.dt = None, 0.0  # the solver's step clock and time step (the mesh poses at a rebuild)

    def set_row_keys(self, keys) -> None:
        """The particles' ids in the whole scene when this list is one rank's (scene order,
        distinct ints; default: the scene index): rows are sorted by them with ``rows_by_id``,
        and superquadric pairs are solved in their order."""
        if self.keyed:
            self.row_key.assign(np.asarray(keys, dtype=np.int32))

    def regrid(self, radius_max: float) -> None:
        """Rebuild the cell grid for particles up to ``radius_max`` [m] (after radii grew); the
        caller rebuilds the list and recaptures any graph (the grid enters the launches)."""
        self.grid = CellGrid.build(self.model, self.skin, radius_max)
        self.regrid_arrays()

    def regrid_arrays(self) -> None:
        """The cell-range arrays and sort width for the current ``grid``."""
        dev = self.model.device
        self.cell_start = wp.zeros(self.grid.cell_count, dtype=wp.int32, device=dev)
        self.cell_end = wp.zeros(self.grid.cell_count, dtype=wp.int32, device=dev)
        self.key_bits = max(1, int(self.grid.cell_count - 1).bit_length())

    def _allocate_lists(self, capacity: int) -> None:
        n, dev, v3 = self.model.particle_count, self.model.device, self.model.vec3
        spring_shape = (capacity, n) if self.keep_springs else (1, 1)
        warm_shape = (capacity, n) if self.model.config.superquadrics else (1, 1)
        old = [(name, getattr(self, name, None)) for name in ("neighbor", "spring", "warm_start")]
        old_capacity = self.capacity
        self.neighbor = wp.zeros((capacity, n), dtype=wp.int32, device=dev)
        self.spring = wp.zeros(spring_shape, dtype=v3, device=dev)
        self.warm_start = wp.zeros(warm_shape, dtype=v3, device=dev)
        self.new_neighbor = wp.zeros((capacity, n), dtype=wp.int32, device=dev)
        self.new_spring = wp.zeros(spring_shape, dtype=v3, device=dev)
        self.new_warm_start = wp.zeros(warm_shape, dtype=v3, device=dev)
        # superquadric pair results of this step, written for both rows by one solve (no history)
        self.pair_gap = wp.zeros(warm_shape, dtype=self.model.config.float_type, device=dev)  # 0: solve
        self.pair_force = wp.zeros(warm_shape, dtype=v3, device=dev)
        self.pair_torque = wp.zeros(warm_shape, dtype=v3, device=dev)
        # the entries (k, i) the pair pass solves this step, compacted on a GPU (superquadric_pass)
        work = capacity * n if self.model.config.superquadrics else 1
        self.pair_work = wp.zeros(work, dtype=wp.vec2i, device=dev)
        self.pair_work_count = wp.zeros(2, dtype=wp.int32, device=dev)  # the work list's, the finish list's
        # the split solve (StepTuning.split_pair_solve): the pairs its stage 2 finishes, as (work
        # index, j's entry for i), and stage 1's midway point and normal of each work entry
        split = work if self.split_pair_solve else 1
        self.pair_finish_work = wp.zeros(split, dtype=wp.vec2i, device=dev)
        self.midway_point = wp.zeros(split, dtype=v3, device=dev)
        self.midway_normal = wp.zeros(split, dtype=v3, device=dev)
        if old_capacity:
            for name, array in old:
                if array.shape[0] == old_capacity and array.shape[1] == n:  # not a (1, 1) placeholder
                    wp.copy(getattr(self, name), array, count=old_capacity * n)
        self.capacity = capacity

    def grow(self, needed: int) -> None:
        """Reallocate for at least ``needed`` neighbours per particle, keeping the current list."""
        self._allocate_lists(self.grown_capacity(needed))

    @staticmethod
    def grown_capacity(needed: int) -> int:
        """The capacity :meth:`grow` (and :meth:`grow_mesh_candidates`) allocates for ``needed``
        entries per particle (headroom)."""
        return int(math.ceil(needed * GROWTH)) + 2

    def list_bytes(self, capacity: int) -> int:
        """Device memory [B] of the per-entry arrays (neighbours, springs, warm starts, pair results,
        both generations) at ``capacity`` entries per particle."""
        arrays = [self.neighbor, self.new_neighbor, self.spring, self.new_spring, self.warm_start,
                  self.new_warm_start, self.pair_gap, self.pair_force, self.pair_torque]
        per_entry = sum(a.capacity for a in arrays if a.shape[0] == self.capacity and a.shape != (1, 1))
        per_entry += sum(a.capacity for a in self._work_arrays() if a.shape[0] > 1)  # flat, one row per entry
        return int(per_entry * capacity // self.capacity)

    def _work_arrays(self) -> list:
        """The superquadric pair pass's work lists (one row per list entry; a placeholder row
        where not used)."""
        return [self.pair_work, self.pair_finish_work, self.midway_point, self.midway_normal]

    def grow_mesh_candidates(self, needed: int) -> None:
        """Reallocate for at least ``needed`` candidate triangles per particle."""
        self.allocate_mesh_candidates(self.grown_capacity(needed))

    def allocate_mesh_candidates(self, capacity: int) -> None:
        """Room for ``capacity`` candidate triangles per particle (the next rebuild fills it)."""
        shape = (capacity, self.model.particle_count) if self.model.config.meshes else (1, 1)
        self.mesh_candidate = wp.zeros(shape, dtype=wp.int32, device=self.model.device)
        self.mesh_capacity = capacity

    @property
    def bytes_per_particle(self) -> float:
        arrays = [self.count, self.new_count, self.reference_position, self.wall_spring, self.sorted_wall_spring,
                  self.contact_mask, self.new_contact_mask, self.wall_contact_mask, self.sorted_wall_contact_mask,
                  self.keys, self.order, self.neighbor, self.spring, self.new_neighbor, self.new_spring,
                  self.warm_start, self.new_warm_start, self.pair_gap, self.pair_force, self.pair_torque,
                  *self._work_arrays(), self.cell_start, self.cell_end, self.mesh_candidate_count,
                  self.mesh_candidate]
        return sum(a.capacity for a in arrays) / self.model.particle_count

    def rebuild(self, state: State, scratch: State, status: wp.array, rebuild_flag: wp.array, block_step: int = 0):
        """Reorder ``state`` by cell and rebuild the list; ``scratch`` is overwritten.

        Launches only (no host synchronisation), so it can be captured in a CUDA graph.
        """
        m, g, dev = self.model, self.grid, self.model.device
        n = m.particle_count
        keys_k, ranges_k, gather_k, build_k, commit_k = self.kernels
        v3 = m.vec3
        lo, inv_cell = v3(*g.lo), v3(*(1.0 / g.cell))
        dims = wp.vec3i(*g.dims)
        wp.launch(keys_k, n, inputs=[state.position, lo, inv_cell, dims, m.cell], outputs=[self.keys, self.order],
                  device=dev)
        wp.utils.radix_sort_pairs(self.keys, self.order, n, end_bit=self.key_bits)
        self.cell_start.zero_()
        self.cell_end.zero_()
        wp.launch(ranges_k, n, inputs=[self.keys, n], outputs=[self.cell_start, self.cell_end], device=dev)
        walls = groups.wall_group(m, self)
        sorted_walls = groups.wall_group(m, self)
        sorted_walls.spring, sorted_walls.contact_mask = self.sorted_wall_spring, self.sorted_wall_contact_mask
        flags = groups.step_output_group(m, None, None, status, rebuild_flag)
        named = dict(order=self.order, outputs=flags, state=groups.state_group(m, state, None, None),
                     attrs=groups.attribute_group(m, state), walls=walls, sorted_walls=sorted_walls,
                     sorted_state=groups.state_group(m, scratch, None, None),
                     sorted_attrs=groups.attribute_group(m, scratch))
        wp.launch(gather_k, n, inputs=groups.by_name(gather_k, named), device=dev)
        wp.launch(
            build_k,
            n,
            inputs=[scratch.position, scratch.radius, scratch.particle_id, self.cell_start, self.cell_end, lo, inv_cell,
                    dims, v3(*m.box_length), m.cell, m.config.float_type(self.skin), self.order, self.count, self.neighbor,
                    self.spring, self.warm_start, state.particle_id, self.row_key, self.keep_springs, block_step,
                    status],
            outputs=[self.new_count, self.new_neighbor, self.new_spring, self.new_warm_start, self.new_contact_mask],
            device=dev,
        )
        if m.config.meshes:
            # before the commit, so an overflow here leaves the old state (the host regrows, rebuilds)
            wp.launch(
                self.mesh_kernel, n,
                inputs=[scratch.position, scratch.radius, m.config.float_type(self.skin), m.mesh_ids,
                        m.mesh_first_triangle, m.mesh_triangles, m.mesh_center, m.mesh_velocity,
                        m.mesh_angular_velocity, self.clock, m.config.float_type(self.dt), block_step, status],
                outputs=[self.mesh_candidate_count, self.mesh_candidate, self.mesh_rebuild_time], device=dev,
            )
        new = groups.neighbor_group(m, self)
        new.count, new.neighbor, new.spring, new.warm_start, new.contact_mask = (
            self.new_count, self.new_neighbor, self.new_spring, self.new_warm_start, self.new_contact_mask)
        named.update(keep_springs=self.keep_springs, domain=groups.domain_group(m, 0.0), new_nbrs=new,
                     nbrs=groups.neighbor_group(m, self))
        wp.launch(commit_k, n, inputs=groups.by_name(commit_k, named), device=dev)


__all__ = ["CellGrid", "NeighborList"]
