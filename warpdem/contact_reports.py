"""The contacts of a Simulation read back on the host: the evaluate kernel (the forces the next
step applies, nothing committed), each contact once in a canonical order, and the sums over them
(per-particle forces, wall and mesh loads, the Love-Weber stress). A mixin of
:class:`warpdem.Simulation`; it uses the simulation's solver, model, scene and clock."""

from __future__ import annotations

import numpy as np
import warp as wp

from warpdem import readouts
from warpdem.engine import groups

# the evaluate kernel's outputs, in the order of the buffers (engine/groups.py: Reports)
REPORT_FIELDS = ("contact_overlap", "contact_normal", "contact_normal_force", "contact_tangential_force",
                 "contact_lever", "contact_evaluations", "wall_overlap", "wall_normal_force", "wall_tangential_force",
                 "wall_lever", "mesh_overlap", "mesh_normal", "mesh_normal_force", "mesh_tangential_force",
                 "mesh_lever", "mesh_torque")


class ContactReports:
    """Contact read-back for :class:`warpdem.Simulation` (see the module docstring)."""

    def _evaluate_contacts(self):
        """Launch the evaluate kernel; returns host arrays of per-entry, per-wall and per-mesh-candidate results."""
        if self.solver.rebuild_flag.numpy()[0]:
            # the last step moved a particle past skin/2: the next step would rebuild first, so the
            # list may miss a pair now; rebuilding here is that same rebuild, from the same state
            self.solver.rebuild_now(self.step_count)
        m, nl = self.model, self.solver.neighbors
        n, dev, ft, v3 = m.particle_count, m.device, m.config.float_type, m.vec3
        shape, wshape, mshape = (nl.capacity, n), (m.wall_count, n), tuple(nl.mesh_candidate.shape)
        if self._contact_buffers is None or self._contact_buffers[0].shape != shape or \
                self._contact_buffers[10].shape != mshape:
            kinds = [ft, v3, ft, v3, v3, wp.int32]
            self._contact_buffers = tuple(
                [wp.zeros(shape, dtype=k, device=dev) for k in kinds]
                + [wp.zeros(wshape, dtype=k, device=dev) for k in (ft, ft, v3, v3)]
                + [wp.zeros(mshape, dtype=k, device=dev) for k in (ft, v3, ft, v3, v3, v3)]
            )
        solver = self.solver
        named = solver.step_groups(solver.parity)
        # the step clock at this step, so that walls and meshes stand where the next step places them
        named["settings"].clock = wp.array([float(self.step_count)], dtype=wp.float64, device=dev)
        named["reports"] = groups.report_group(m, **dict(zip(REPORT_FIELDS, self._contact_buffers)))
        wp.launch(solver.evaluate_kernel, n, inputs=groups.by_name(solver.evaluate_kernel, named), device=dev)
        return [b.numpy().astype(np.float64) for b in self._contact_buffers]

    def _mesh_time(self) -> float:
        """The time the step kernel places the meshes at, step_count * dt with dt in the scene's precision
        (so reports see the same mesh as the step)."""
        dt = np.float32(self.dt) if self.scene.precision == "float32" else self.dt
        return float(np.float64(self.step_count) * np.float64(dt))

    def contacts(self) -> dict:
        """Current contacts (the forces the next step applies), each pair once.

        Returns a dict of NumPy arrays, one row per contact: ``i`` (particle id), ``j`` (particle id,
        -1 for a wall or mesh), ``wall`` (plane index, else -1), ``mesh`` (mesh index, else -1),
        ``normal`` (N, 3) unit vector from i to j or to the wall, ``overlap`` [m], ``normal_force``
        magnitude [N] (pushes i along -normal), ``tangential_force`` (N, 3) on i [N], ``point`` (N, 3)
        the contact point [m] (for a periodic pair, near i's image), ``solver_evaluations``
        (superquadric pairs: the contact solver's work, 0 otherwise) and ``solver_converged`` (False:
        it hit a cap and kept its best point; see docs/physics.md). Ordered by i, and for each i its
        mesh contacts, then its walls, then its partners by j (:func:`warpdem.readouts.sort_contacts`),
        whatever the device or the neighbour list's layout.
        """
        return self._contacts(self._evaluate_contacts())

    def _contacts(self, evaluated, ordered: bool = True) -> dict:
        # ordered=False: the neighbour list's order (for counts and maxima, without the reorder,
        # ~1.5 s at 2e6 contacts)
        ov, nrm, fn, ftan, lever, evals, w_ov, w_fn, w_ft, w_lever, m_ov, m_nrm, m_fn, m_ft, m_lever, unused = evaluated
        s, nl = self.solver.state, self.solver.neighbors
        ids = s.particle_id.numpy()
        x = s.position.numpy().astype(np.float64)
        count = nl.count.numpy()
        nbr = nl.neighbor.numpy()
        k_idx, i_idx = np.nonzero(np.arange(nbr.shape[0])[:, None] < count[None, :])
        j_idx = nbr[k_idx, i_idx]
        order = ids if self._global_ids is None else self._global_ids[ids]  # the side of the smaller id reports
        keep = (ov[k_idx, i_idx] > 0) & (order[i_idx] < order[j_idx])
        k_idx, i_idx, j_idx = k_idx[keep], i_idx[keep], j_idx[keep]
        w_idx, wi_idx = np.nonzero(w_ov > 0)
        wall_normal = -self.model.wall_normal.numpy().astype(np.float64)
        mk_idx, mi_idx = self._mesh_contact_entries(m_ov)
        mesh = self.model.triangle_mesh.numpy()[nl.mesh_candidate.numpy()[mk_idx, mi_idx]] if len(mk_idx) else mk_idx
        pairs, walls, meshes = len(i_idx), len(w_idx), len(mk_idx)
        contacts = {
            "i": np.concatenate([ids[i_idx], ids[wi_idx], ids[mi_idx]]).astype(np.int64),
            "j": np.concatenate([ids[j_idx], np.full(walls + meshes, -1)]).astype(np.int64),
            "wall": np.concatenate([np.full(pairs, -1), w_idx, np.full(meshes, -1)]).astype(np.int64),
            "mesh": np.concatenate([np.full(pairs + walls, -1), mesh]).astype(np.int64),
            "normal": np.concatenate([nrm[k_idx, i_idx], wall_normal[w_idx], m_nrm[mk_idx, mi_idx]]).reshape(-1, 3),
            "overlap": np.concatenate([ov[k_idx, i_idx], w_ov[w_idx, wi_idx], m_ov[mk_idx, mi_idx]]),
            "normal_force": np.concatenate([fn[k_idx, i_idx], w_fn[w_idx, wi_idx], m_fn[mk_idx, mi_idx]]),
            "tangential_force": np.concatenate([ftan[k_idx, i_idx], w_ft[w_idx, wi_idx],
                                                m_ft[mk_idx, mi_idx]]).reshape(-1, 3),
            "point": np.concatenate([x[i_idx] + lever[k_idx, i_idx], x[wi_idx] + w_lever[w_idx, wi_idx],
                                     x[mi_idx] + m_lever[mk_idx, mi_idx]]).reshape(-1, 3),
            "solver_evaluations": np.abs(np.concatenate([evals[k_idx, i_idx], np.zeros(walls + meshes)])).astype(np.int64),
            "solver_converged": np.concatenate([evals[k_idx, i_idx] >= 0, np.ones(walls + meshes, dtype=bool)]),
        }
        return readouts.sort_contacts(contacts) if ordered else contacts

    def _mesh_contact_entries(self, mesh_overlap: np.ndarray):
        """(k, i) of the candidate entries that touch (sorted slots)."""
        if not self.model.config.meshes:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        count = self.solver.neighbors.mesh_candidate_count.numpy()
        live = np.arange(mesh_overlap.shape[0])[:, None] < count[None, :]
        return np.nonzero(live & (mesh_overlap > 0))

    def mesh_loads(self) -> tuple[np.ndarray, np.ndarray]:
        """Total contact force [N] and torque [N m] about its current pivot (``MeshWall.pose``) on
        each mesh, shapes (M, 3), summed on the host in float64 from the contacts the next step
        applies (rolling-resistance couples included)."""
        return self._mesh_loads(self._evaluate_contacts())

    def _mesh_loads(self, evaluated) -> tuple[np.ndarray, np.ndarray]:
        count = len(self.scene.meshes)
        force, torque = np.zeros((count, 3)), np.zeros((count, 3))
        m_ov, m_nrm, m_fn, m_ft, m_lever, m_torque = evaluated[10:]
        k, i = self._mesh_contact_entries(m_ov)
        if not len(k):
            return force, torque
        nl = self.solver.neighbors
        mesh = self.model.triangle_mesh.numpy()[nl.mesh_candidate.numpy()[k, i]]
        on_particle = m_ft[k, i] - m_fn[k, i, None] * m_nrm[k, i]
        x = self.solver.state.position.numpy().astype(np.float64)[i]
        pivots = np.array([mw.pose(self._mesh_time())[1] for mw in self.scene.meshes])
        np.add.at(force, mesh, -on_particle)
        np.add.at(torque, mesh, -(np.cross(x - pivots[mesh], on_particle) + m_torque[k, i]))
        return force, torque

    def contact_forces(self, contacts: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Total contact force [N] and torque [N m] about the centre on each particle, shapes
        (N, 3), scene order.

        These are the contact forces the next step applies (gravity excluded), summed on the host
        in float64 from :meth:`contacts` (or the ``contacts`` dict given, from the same state).
        """
        c = self.contacts() if contacts is None else contacts
        return readouts.contact_force_sums(c, self.positions(), self._separation)

    def separation(self, xi: np.ndarray, xj: np.ndarray) -> np.ndarray:
        """x_j - x_i (N, 3) [m], the shortest periodic image (plain difference along non-periodic
        axes): the branch vectors of ``analysis.love_weber_stress(..., separation=sim.separation)``."""
        return readouts.periodic_separation(xi, xj, self.model.periodic, self.model.box_length)

    _separation = separation

    def stress_tensor(self, volume: float | None = None, particles=None, contacts: dict | None = None) -> np.ndarray:
        """The Love-Weber stress (3, 3) [Pa], compression positive, of the ``particles`` (a mask,
        default all) over ``volume`` [m^3] (default: the specimen box's or cell's volume, or the
        domain's when it is periodic along every axis), with periodic branch vectors; from the
        contacts now or the ``contacts`` dict given (:func:`warpdem.readouts.stress_tensor`)."""
        return readouts.stress_tensor(self, volume, particles, contacts)

    def wall_points(self) -> np.ndarray:
        """A point of each wall plane now, (W, 3) [m] (walls move at their velocity or under a
        specimen servo; the normals do not change)."""
        m = self.model
        return (m.wall_origin.numpy().astype(np.float64) + m.wall_velocity.numpy().astype(np.float64) * self.time
                ).reshape(-1, 3)

    def wall_forces(self) -> np.ndarray:
        """Total contact force the particles exert on each wall, shape (W, 3) [N]: minus the
        walls' force on the particles (a bed resting on a floor pushes it along -z)."""
        return self._wall_forces(self.contacts())

    def _wall_forces(self, c: dict) -> np.ndarray:
        return readouts.wall_force_sums(c, self.model.wall_count)
