"""The ghosts' state on the device: writing what arrives (``Simulation.set_ghost_states``,
:class:`GhostWriter`) and packing what a rank sends (:class:`RowPacker`).

A ghost is a read-only copy of a particle another MPI rank integrates (``Simulation(part=RankPart(ghosts=G))``:
the scene's last G particles). After each step its owner's new state (and a superquadric's
orientation) arrives on the host in scene order; one kernel over the particles writes it into
the sorted state (a ghost's sorted slot is wherever the last rebuild put it) and raises the
rebuild flag when a ghost moved past the step's own trigger for the others (skin / 2 from where
the last rebuild saw it; in a deforming cell, beyond the cell's homogeneous motion). No array is
read back to the host. The other way, one kernel gathers the rows a rank's neighbours hold as
ghosts (by scene index) from the sorted state, so only those rows come back to the host for the
exchange.
"""

import functools

import numpy as np
import warp as wp

from warpdem.contact.laws import make_moved_past_skin


@functools.cache
def make_set_ghosts_kernel(ft, periodic: tuple, deforming: bool):
    vec3 = wp.types.vector(3, ft)
    moved_past_skin = make_moved_past_skin(ft, periodic, deforming)

    @wp.kernel(module="unique", enable_backward=False)
    def set_ghosts(particle_id: wp.array(dtype=wp.int32), ghost_start: int, ghosts: int,
                   xvw: wp.array(dtype=vec3), reference_position: wp.array(dtype=vec3), domain_lo: vec3,
                   box_length: vec3, cell: wp.array(dtype=vec3), reach: ft, trigger: ft,
                   position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3),
                   angular_velocity: wp.array(dtype=vec3), rebuild_flag: wp.array(dtype=wp.int32)):
        # xvw: the ghosts' positions, then velocities, then angular velocities (3 G rows)
        i = wp.tid()
        row = particle_id[i] - ghost_start
        if row < 0:
            return
        x = xvw[row]
        position[i] = x
        velocity[i] = xvw[ghosts + row]
        angular_velocity[i] = xvw[2 * ghosts + row]
        box = box_length
        if wp.static(deforming):  # the cell's lengths after the step just taken (and at the last rebuild)
            box = cell[0]
        if moved_past_skin(x, reference_position[i], domain_lo, box, cell[2], reach, trigger):
            rebuild_flag[0] = 1

    return set_ghosts


@functools.cache
def make_set_ghost_orientations_kernel(ft):
    quat = wp.types.quaternion(ft)

    @wp.kernel(module="unique", enable_backward=False)
    def set_ghost_orientations(particle_id: wp.array(dtype=wp.int32), ghost_start: int,
                               ghost_orientation: wp.array(dtype=quat), orientation: wp.array(dtype=quat)):
        i = wp.tid()
        row = particle_id[i] - ghost_start
        if row >= 0:
            orientation[i] = ghost_orientation[row]

    return set_ghost_orientations


def set_ghost_states(sim, positions, velocities, angular_velocities, orientations=None) -> None:
    """See :meth:`warpdem.Simulation.set_ghost_states`."""
    m = sim.model
    if not m.config.ghosts:
        raise ValueError("set_ghost_states: this Simulation has no ghosts (Simulation(..., part=RankPart(ghosts=G)))")
    if m.config.superquadrics and orientations is None:
        raise ValueError("set_ghost_states: superquadric ghosts need their orientations")
    writer = getattr(sim, "_ghost_writer", None)
    if writer is None:  # made once per Simulation
        writer = sim._ghost_writer = GhostWriter(sim)
    writer(positions, velocities, angular_velocities, orientations)


class GhostWriter:
    """Writes the ghosts' states into a Simulation: upload buffers allocated once and refilled,
    and the write-in launches recorded once per state buffer of the solver's double buffering
    (their arguments never change otherwise)."""

    def __init__(self, sim):
        m = sim.model
        self.sim = sim
        self.count = m.particle_count - m.ghost_start
        self.precision = np.dtype(sim.scene.precision)
        self.motion = wp.zeros(3 * self.count, dtype=m.vec3, device=m.device)  # x, v, w rows
        self.orientation = wp.zeros(self.count if m.config.superquadrics else 0,
                                    dtype=wp.types.quaternion(m.config.float_type), device=m.device)
        self._launches = {}

    def __call__(self, positions, velocities, angular_velocities, orientations=None) -> None:
        count, sim = self.count, self.sim
        _fill(self.motion, np.concatenate([np.asarray(a, dtype=np.float64).reshape(count, 3)
                                           for a in (positions, velocities, angular_velocities)]).astype(self.precision))
        if sim.model.config.superquadrics:
            # (w, x, y, z) rows as Warp's (x, y, z, w)
            q = np.asarray(orientations, dtype=np.float64).reshape(count, 4)[:, [1, 2, 3, 0]]
            _fill(self.orientation, q.astype(self.precision))
        for launch in self._recorded():
            launch.launch()
        sim.solver.refresh_packed()

    def _recorded(self) -> list:
        m, solver = self.sim.model, self.sim.solver
        state = solver.state
        key = (id(state.position), id(solver.neighbors.reference_position))
        if key not in self._launches:
            ft, dev = m.config.float_type, m.device
            kernel = make_set_ghosts_kernel(ft, tuple(m.periodic), m.config.deforming_cell)
            launches = [wp.launch(kernel, m.particle_count,
                                  inputs=[state.particle_id, m.ghost_start, self.count, self.motion,
                                          solver.neighbors.reference_position, m.vec3(*m.domain_lo),
                                          m.vec3(*m.box_length), m.cell,
                                          ft(2.0 * m.radius_max + solver.neighbors.skin), ft(solver._trigger)],
                                  outputs=[state.position, state.velocity, state.angular_velocity, solver.rebuild_flag],
                                  device=dev, record_cmd=True)]
            if m.config.superquadrics:
                launches.append(wp.launch(make_set_ghost_orientations_kernel(ft), m.particle_count,
                                          inputs=[state.particle_id, m.ghost_start, self.orientation],
                                          outputs=[state.orientation], device=dev, record_cmd=True))
            self._launches[key] = launches
        return self._launches[key]


def _fill(buffer, values: np.ndarray) -> None:
    """Copy host ``values`` into a device ``buffer`` (on a CPU straight into its memory)."""
    if buffer.device.is_cpu:
        buffer.numpy()[...] = values.reshape(buffer.numpy().shape)
    else:
        buffer.assign(values)


@functools.cache
def make_pack_kernels(ft, orientations: bool):
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)

    @wp.kernel(module="unique", enable_backward=False)
    def scene_slots(particle_id: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32)):
        i = wp.tid()
        slot[particle_id[i]] = i

    @wp.kernel(module="unique", enable_backward=False)
    def pack(rows: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32), position: wp.array(dtype=vec3),
             velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
             orientation: wp.array(dtype=quat), out: wp.array2d(dtype=wp.float64)):
        # row r: particle rows[r] (scene index) as x, v, w (and a superquadric's q as w, x, y, z)
        r = wp.tid()
        i = slot[rows[r]]
        for c in range(3):
            out[r, c] = wp.float64(position[i][c])
            out[r, 3 + c] = wp.float64(velocity[i][c])
            out[r, 6 + c] = wp.float64(angular_velocity[i][c])
        if wp.static(orientations):
            q = orientation[i]
            out[r, 9] = wp.float64(q[3])
            for c in range(3):
                out[r, 10 + c] = wp.float64(q[c])

    return scene_slots, pack


class RowPacker:
    """Packs fixed rows of a Simulation's state for sending (scene indices ``rows``): position,
    velocity, angular velocity and, with ``orientations``, the orientation (w, x, y, z) of each,
    as one (R, 9 or 13) float64 host array. Two small kernels a call (the sorted order may change
    at any rebuild) and one read-back of the packed rows only."""

    def __init__(self, sim, rows, orientations: bool = False):
        m = sim.model
        self.sim = sim
        self.kernels = make_pack_kernels(m.config.float_type, bool(orientations))
        self.width = 13 if orientations else 9
        dev = m.device
        self.rows = wp.array(np.asarray(rows, dtype=np.int32), dtype=wp.int32, device=dev)
        self.slot = wp.zeros(m.particle_count, dtype=wp.int32, device=dev)
        self.out = wp.zeros((len(rows), self.width), dtype=wp.float64, device=dev)
        self._cache = {}  # the recorded launches, per state buffer

    def __call__(self) -> np.ndarray:
        if self.out.shape[0] == 0:
            return np.zeros((0, self.width))
        for launch in self._launches():
            launch.launch()
        return self.out.numpy()

    def _launches(self) -> list:
        """The two launches, recorded once per state buffer of the solver's double buffering."""
        sim, (scene_slots, pack) = self.sim, self.kernels
        state, dev = sim.solver.state, sim.model.device
        cache, key = self._cache, id(state.position)
        if key not in cache:
            cache[key] = [
                wp.launch(scene_slots, sim.model.particle_count, inputs=[state.particle_id], outputs=[self.slot],
                          device=dev, record_cmd=True),
                wp.launch(pack, self.out.shape[0], inputs=[self.rows, self.slot, state.position, state.velocity,
                                                           state.angular_velocity, state.orientation],
                          outputs=[self.out], device=dev, record_cmd=True),
            ]
        return cache[key]


__all__ = ["GhostWriter", "RowPacker", "set_ghost_states"]
