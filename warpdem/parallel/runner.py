"""A scene run over several MPI ranks on a grid of sub-domains (spheres and superquadrics, plane
and mesh walls, a specimen box, a pore fluid).

Every rank builds the same global Scene; rank r integrates the particles of its box (a local
:class:`warpdem.Simulation` whose last particles are ghosts, see ``Simulation(part=RankPart(ghosts=...))``).
Each step:

1. every rank steps its local Simulation once (with a fluid, at each coupling step first the
   fluid exchange, collective: :mod:`warpdem.parallel.fluid`; with a specimen box, then the wall
   loads summed over the ranks and the walls moved: :mod:`warpdem.parallel.specimen`);
2. the owners send the new states of the particles other ranks hold as ghosts (the send lists
   fixed at the last decomposition) and each rank writes what it receives
   (``set_ghost_states``);
3. if any rank's list would now be rebuilt (a particle, owned or ghost, moved past skin / 2),
   all ranks re-decompose: the cuts of the grid of boxes are recomputed from the particles'
   positions (load balance), particles migrate to their new owners with their contact history
   (:mod:`warpdem.parallel.history`), the ghosts are selected anew (halo 2 r_max + skin), and
   each rank builds a fresh local Simulation at the global step count.

Between two rebuilds no particle moves more than skin / 2, so the ghosts chosen within
2 r_max + skin of a box hold every partner its particles can touch before the next one: the
result is the single-rank run's to round-off (each particle's force sum sees the same partners
in another order), and bitwise with rows sorted by particle id (``rows_by_id`` in
:mod:`warpdem.engine.tuning`). Host transfers every step: a correctness layer, not yet a fast one.
"""

import copy
import dataclasses
import time

import numpy as np

import warpdem as wd
from warpdem.contact.timestep import time_step_limits
from warpdem.engine.ghosts import RowPacker
from warpdem.engine.model import load_units_of
from warpdem.parallel.decomposition import GridDecomposition, grid_shape, slabs
from warpdem.parallel.exchange import GhostRefresh, RankReducer, exchange_ghosts, migrate, send_lists
from warpdem.parallel.fluid import replicated_fluid
from warpdem.parallel.history import contact_history, empty_history, rows_of, set_contact_history
from warpdem.parallel.parts import read_checkpoint
from warpdem.parallel.specimen import DistributedSpecimen, cell_lengths, set_specimen_state, specimen_state
from warpdem.parallel.whole_scene import WholeScene
from warpdem.scene.scene import Particles
from warpdem.simulation import RankPart
from warpdem.specimen.box import default_max_speed

FIELDS = ("position", "velocity", "angular_velocity")  # the motion every particle has
ROTATION = ("orientation", "angular_momentum")  # and a superquadric scene's
ATTRIBUTES = ("radius", "material", "shape")  # fixed between decompositions
# where a rank's wall time goes (DistributedSimulation.seconds): the fluid exchange, its local
# step, the ghost refresh, the vote on a rebuild (where a rank waits for the slowest), re-decompositions
TIMED = ("fluid", "local step", "ghost refresh", "rebuild vote", "re-decomposition")


class DistributedSimulation(WholeScene):
    """``scene`` run on the ranks of ``comm`` (mpi4py), on a grid of ``grid`` = (k_x, k_y, k_z)
    boxes (their product the rank count), or slabs along ``axis``; neither: the grid that cuts
    the least area (:func:`~warpdem.parallel.decomposition.grid_shape`).

    ``dt`` / ``dt_factor`` / ``skin`` as for :class:`warpdem.Simulation` (the same on every
    rank); spheres and superquadrics, plane walls and mesh walls, a specimen box (``specimen``:
    its walls controlled over the ranks), a pore fluid (``fluid``: the whole fluid, on every
    rank), a deformable periodic cell (its control over the ranks as the box's; the cuts follow
    the cell at each re-decomposition). A restart passes the contact
    ``history`` (:mod:`warpdem.parallel.history`, by particle id: each rank keeps the rows of its
    particles), the ``step_count`` the scene's state is at, with superquadrics their
    ``angular_momenta`` (N, 3) (recomputed from the angular velocities they would lose bits) and
    with a fluid the ``external_force`` (N, 3) it held on each particle [N] (then restore the
    fluid's state: ``fluid.restore_state_arrays``), with a specimen box or cell its
    ``specimen_state`` (:func:`warpdem.parallel.specimen.specimen_state`) and the ``load_units``.

    The whole scene reads and is controlled as one Simulation (:class:`.whole_scene.WholeScene`:
    contacts, positions, kinetic energy, ``scale_radii``, ``set_friction``, ``current_scene``,
    ``save_checkpoint``, ...), collectively, so the element-test procedures and ``[[stages]]``
    run on it as on a Simulation."""

    def __init__(self, comm, scene, grid=None, axis=None, device="cpu", dt=None, dt_factor: float | None = None, skin=None,
                 history=None, step_count: int = 0, angular_momenta=None, external_force=None,
                 specimen_state=None, load_units=None):
        p = scene.particles
        self.superquadrics = bool(p.is_superquadric.any())
        self.motion = FIELDS + (ROTATION if self.superquadrics else ())
        self.comm, self.scene, self.device = comm, scene, device
        limits = time_step_limits(scene)
        self.dt_critical = limits.critical
        self.dt = limits.time_step(dt, dt_factor)
        self.particle_count = p.count
        self.skin = 0.5 * float(p.radius.min()) if skin is None else float(skin)
        self.halo = 2.0 * float(p.radius.max()) + self.skin
        domain = scene.domain
        self.periodic = tuple(bool(domain is not None and domain.periodic[a]) for a in range(3))
        lo = p.position.min(axis=0) - self.halo if domain is None else np.asarray(domain.lo, dtype=np.float64)
        hi = p.position.max(axis=0) + self.halo if domain is None else np.asarray(domain.hi, dtype=np.float64)
        self.bounds = (lo.astype(np.float64), hi.astype(np.float64))  # a deforming cell's follow it
        self.deforming = bool(domain is not None and domain.deformable)
        self._whole_scene_setup()
        size = comm.Get_size()
        if grid is None:
            grid = slabs(size, axis) if axis is not None else grid_shape(size, hi - lo, self.halo)
        self.grid = tuple(int(k) for k in grid)
        if int(np.prod(self.grid)) != size:
            raise ValueError(f"grid {self.grid}: {int(np.prod(self.grid))} boxes for {size} MPI ranks")
        self.step_count = int(step_count)
        self.seconds = dict.fromkeys(TIMED, 0.0)  # this rank's wall time in each part of a step [s]
        self.decompositions = 0
        self.arrivals = 0  # particles this rank took over from another at re-decompositions
        everything = {"id": np.arange(p.count, dtype=np.int64), "position": p.position.astype(np.float64),
                      "velocity": p.velocity.astype(np.float64),
                      "angular_velocity": p.angular_velocity.astype(np.float64),
                      "radius": p.radius.astype(np.float64), "material": p.material.astype(np.int64),
                      "shape": p.shape.astype(np.int64)}
        if self.superquadrics:
            # at the start the local Simulations compute the angular momenta from the angular
            # velocities as one rank's does; a restart gives them as they were
            everything["orientation"] = p.orientation.astype(np.float64)
            if angular_momenta is not None:
                everything["angular_momentum"] = np.asarray(angular_momenta, dtype=np.float64).reshape(-1, 3)

        # the wall loads' fixed point: the same on every rank, kept as the run started (a restart
        # after scale_radii passes them: the grown scene would give others)
        self.load_units = load_units_of(scene) if load_units is None else tuple(load_units)
        self.reducer = RankReducer(comm)  # sums of the fluid's and the walls' fixed-point deposits
        self.specimen = None  # the specimen box or cell, controlled over the ranks (parallel/specimen.py)
        # the specimen's state for the next local Simulations (None: the scene's)
        self._specimen_state = specimen_state
        self._bounds_follow_cell()
        if scene.specimen_walls is not None or self.deforming:
            self.specimen = DistributedSpecimen(self)
        self.fluid = None
        if scene.fluid is not None:
            self.fluid = replicated_fluid(self.reducer, scene, self.dt, device)
            everything["external_force"] = (np.zeros((p.count, 3)) if external_force is None
                                             else np.asarray(external_force, dtype=np.float64).reshape(-1, 3))
        decomposition = self._balanced(everything["position"])
        mine = decomposition.owner(everything["position"]) == comm.Get_rank()
        self._build({k: v[mine] for k, v in everything.items()}, decomposition, history=history)
        if self.fluid is not None:
            self.fluid.start()

    @classmethod
    def from_checkpoint(cls, comm, scene, path, grid=None, device="cpu") -> "DistributedSimulation":
        """The run a distributed checkpoint (``path``, its index) holds, on this run's ranks
        (any number: a fresh decomposition) and ``grid``; ``scene`` is the checkpoint's scene
        (its particles' state is overwritten with the checkpoint's)."""

        saved = read_checkpoint(path)
        for name in ("position", "velocity", "angular_velocity", "orientation", "radius"):
            if name in saved["state"]:
                getattr(scene.particles, name)[:] = saved["state"][name]
        run = cls(comm, scene, grid=grid, device=device, dt=saved["dt"], skin=saved["skin"],
                  history=saved["history"], step_count=saved["step"],
                  angular_momenta=saved["state"].get("angular_momentum"),
                  external_force=saved["state"].get("external_force"), specimen_state=saved["specimen"],
                  load_units=saved["load_units"])
        if run.fluid is not None:
            run.fluid.restore_state_arrays(saved["fluid"])
        return run

    # ------------------------------------------------------------------ decomposition
    def _balanced(self, owned_positions) -> GridDecomposition:
        cloud = np.concatenate(self.comm.allgather(owned_positions))
        return GridDecomposition.balanced(cloud, self.grid, *self.bounds, self.halo, periodic=self.periodic)

    def _build(self, owned: dict, decomposition: GridDecomposition, history) -> None:
        """A fresh local Simulation of ``owned`` plus the ghosts ``decomposition`` gives them."""

        rank = self.comm.Get_rank()
        self.decomposition = decomposition
        self.decompositions += 1
        # the send lists stay fixed until the next decomposition: the per-step refresh then
        # delivers the same ghosts in the same (id, image) order as this first exchange
        self._send = send_lists(decomposition, rank, owned["position"])
        ghosts = self._exchange(owned)
        local = {k: np.concatenate([owned[k], ghosts[k]]) for k in owned if k in ghosts}
        self.owned_count, self.ghost_count = len(owned["id"]), len(ghosts["id"])
        self.ids = local["id"]
        self._fixed = {k: owned[k] for k in ATTRIBUTES}  # the owned particles' attributes
        self._empty = {k: v[:0] for k, v in owned.items()}  # a rank without particles
        self.sim = None  # a rank whose box holds no particle (nor ghost) still takes part in the exchanges
        if len(self.ids):
            self.sim = wd.Simulation(self._local_scene(local), device=self.device, dt=self.dt, skin=self.skin,
                                     allow_overlap=True, safety_warnings=False, load_units=self.load_units,
                                     part=RankPart(ghosts=self.ghost_count, global_ids=self.ids, couple_fluid=False))
            if "external_force" in owned:  # the fluid's force, held until the next coupling step (scene order)
                held = np.zeros((len(self.ids), 3))
                held[:self.owned_count] = owned["external_force"]
                self.sim.solver.external_force.assign(held.astype(np.dtype(self.scene.precision)))
            self.sim.step_count = self.step_count
            if "angular_momentum" in local:
                self.sim.set_angular_momenta(local["angular_momentum"])
            if self.sim.model.config.moving_meshes and self.step_count:
                self.sim.solver.rebuild_now(self.step_count)  # mesh candidates where the meshes are now
            if history is not None:
                set_contact_history(self.sim, history, ids=self.ids)
            if self._friction is not None:  # a friction change for the time being (set_friction)
                self.sim.set_friction(*self._friction)
            if self.specimen is not None:
                self._start_specimen()
        if self.specimen is not None and self.sim is None:
            raise ValueError(f"a specimen {'cell' if self.deforming else 'box'} over MPI ranks: rank {rank} holds no "
                             "particle (every rank must, since each controls the specimen; use fewer ranks or slabs)")
        if self.fluid is not None:
            self.fluid.attach(self.sim)

    def _local_scene(self, local: dict):
        """The scene with ``local``'s particles (owned, then ghosts), their values as they are (and
        a deforming cell as the bounds have it now)."""

        scene = copy.deepcopy(self.scene)
        if self.deforming:
            scene.domain = dataclasses.replace(scene.domain, hi=tuple(float(h) for h in self.bounds[1]))
        n = len(local["id"])
        orientation = local.get("orientation", np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
        scene.particles = Particles()
        scene.particles.append(local["position"], local["velocity"], local["angular_velocity"], local["radius"],
                               local["material"], local["shape"], orientation)
        return scene

    def _bounds_follow_cell(self) -> None:
        """A deforming cell's cuts span the cell as the specimen's state has it (none yet: as the
        scene's domain)."""
        if self.deforming and self._specimen_state is not None:
            self.bounds = (self.bounds[0], self.bounds[0] + cell_lengths(self._specimen_state))

    def _start_specimen(self) -> None:
        """The local Simulation's specimen, controlled over the ranks (``step`` sums the loads
        first): as the last local Simulation left it, or at the start with the whole scene's servo
        limit (the local scene's smallest particle and critical time step differ)."""

        self.sim.solver.specimen_controlled_outside = True
        self.sim.solver._invalidate()
        if self._specimen_state is not None:
            set_specimen_state(self.sim, self._specimen_state)
            return
        if self.deforming:
            self.sim.specimen.set_servo(max_strain_rate=self.sim.specimen.default_max_strain_rate(
                self.scene, self.sim.overlap_warning))
        else:
            self.sim.specimen.set_servo(max_speed=default_max_speed(self.scene, self.sim.overlap_warning))

    # ------------------------------------------------------------------ stepping
    def step(self, count: int) -> None:
        clock, spent = time.perf_counter, self.seconds
        for _ in range(count):
            t0 = clock()
            if self.fluid is not None and self.step_count % self.fluid.interval == 0:
                self.fluid.exchange(self.time)  # collective (as Simulation.step does it on one rank)
            t1 = clock()
            regrids = 0
            if self.sim is not None:
                solver = self.sim.solver
                regrids = solver.regrids
                self.sim.step(1)
                if self.specimen is not None:  # the walls move, the cell strains, on every rank's particles' loads
                    self.reducer.sum_int64([solver.specimen_load_sums])
                    solver.control_specimen_now(self.sim.step_count)
                solver.rebuild_flag.numpy()  # (the step done: its time is the step's)
            self.step_count += 1
            t2 = clock()
            self._refresh_ghosts()
            t3 = clock()
            # a new grid (a deforming cell's) rebuilt the local list: every rank re-decomposes, as
            # the ghosts' halo holds from one decomposition to the next rebuild only
            rebuild = self.sim is not None and (bool(solver.rebuild_flag.numpy()[0]) or solver.regrids != regrids)
            rebuild = self.comm.allreduce(rebuild, op=_lor())
            t4 = clock()
            if rebuild:
                self._redecompose()
            t5 = clock()
            for name, seconds in zip(TIMED, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
                spent[name] += seconds

    def _owned_state(self, attributes: bool = True, fields=None) -> dict:
        """The owned particles' ids and motion (host copies; ``fields``: only these of
        ``self.motion``), with radius, material and shape if ``attributes`` (they do not change
        between decompositions) and then, with a fluid, its held force on them."""
        fields = self.motion if fields is None else tuple(fields)
        if attributes and self.fluid is not None:
            fields += ("external_force",)
        if self.sim is None:
            owned = {k: self._empty[k] if k in self._empty else np.zeros((0, 4 if k == "orientation" else 3))
                     for k in ("id", *fields)}
        else:
            n, state = self.owned_count, self.sim.solver.state
            ids = state.particle_id.numpy()
            owned = {"id": self.ids[:n]}
            for k in fields:
                if k == "orientation":
                    owned[k] = self.sim.orientations()[:n]
                elif k == "angular_momentum":
                    owned[k] = self.sim.angular_momenta()[:n]
                elif k == "external_force":  # scene order already
                    owned[k] = self.sim.solver.external_force.numpy()[:n].astype(np.float64)
                else:
                    owned[k] = self.sim._scene_order(getattr(state, k), ids)[:n]
        return {**owned, **self._fixed} if attributes else owned

    def _exchange(self, owned: dict) -> dict:
        """The ghosts as the local Simulation holds them, and the per-step refresh that delivers
        them again (``self._refresh``). Along a periodic axis the local domain is periodic too,
        so its minimum image finds the nearest copy: the ghosts come unshifted (the owner's
        wrapped coordinates, bit for bit), an id sent as several images is kept once, and images
        of this rank's own particles are dropped."""
        ghosts, received, order = exchange_ghosts(self.comm, self.decomposition, owned, self._send,
                                                  shift=False, details=True)
        ghosts.pop("image")
        keep = np.arange(len(order))
        if any(self.periodic):
            _, keep = np.unique(ghosts["id"], return_index=True)  # sorted by (id, image): deterministic
            keep = keep[~np.isin(ghosts["id"][keep], owned["id"])]
        fields = GhostRefresh.FIELDS + ((("orientation", 4),) if self.superquadrics else ())
        self._refresh = GhostRefresh(self.comm, self._send, received, order[keep], fields=fields)
        self._packer = None  # the device-side pack of what this rank sends (made with the local Simulation)
        return {k: v[keep] for k, v in ghosts.items()}

    def _refresh_ghosts(self) -> None:
        # the rows the neighbours hold, gathered on the device (owned particles are the local
        # Simulation's first ones in scene order, so the send lists index its scene order too)
        if self.sim is None:
            ghosts = self._refresh.exchange(np.zeros((0, self._refresh.width)))
        else:
            if self._packer is None:
                self._packer = RowPacker(self.sim, self._refresh.send_rows, orientations=self.superquadrics)
            ghosts = self._refresh.exchange(self._packer())
        if self.ghost_count:
            self.sim.set_ghost_states(ghosts["position"], ghosts["velocity"], ghosts["angular_velocity"],
                                      ghosts.get("orientation"))

    def owned_history(self, owned_ids) -> dict:
        """The contact history of this rank's own particles ``owned_ids`` (a ghost's rows are
        stale), by particle id."""
        if self.sim is None:
            return empty_history()
        return rows_of(contact_history(self.sim, ids=self.ids), owned_ids)

    def _redecompose(self) -> None:
        if self.specimen is not None:
            self._specimen_state = specimen_state(self.sim)
            self._bounds_follow_cell()
        state = self._owned_state()
        history = self.owned_history(state["id"])
        decomposition = self._balanced(state["position"])
        owned = migrate(self.comm, decomposition, state)
        self.arrivals += int(np.count_nonzero(~np.isin(owned["id"], state["id"])))
        # every rank's history rows go to every rank (small); each keeps what concerns its particles
        pieces = self.comm.allgather(history)
        merged = {k: np.concatenate([piece[k] for piece in pieces]) for k in history}
        self._build(owned, decomposition, merged)

    # ------------------------------------------------------------------ reports
    @property
    def time(self) -> float:
        return self.step_count * self.dt

    def _owned_contacts_local(self) -> dict:
        # the local Simulation's contacts (local indices) this rank answers for: the local
        # Simulation reports a pair from the side of its smaller global id (as one rank does),
        # so the pairs whose first particle this rank owns, and its particles' wall contacts
        c = self.sim.contacts()
        keep = c["i"] < self.owned_count
        return {k: v[keep] for k, v in c.items()}

    def owned_contacts(self) -> dict | None:
        """This rank's share of the contacts (``Simulation.contacts`` fields, global ids; None on
        a rank without particles): the pairs whose smaller id it owns and its particles' wall
        contacts, so that every contact of the scene is on exactly one rank."""
        if self.sim is None:
            return None
        c = self._owned_contacts_local()
        c["i"], c["j"] = self.ids[c["i"]], np.where(c["j"] >= 0, self.ids[np.maximum(c["j"], 0)], -1)
        return c

    def local_monitor(self) -> dict:
        """This rank's part of a snapshot's monitors: the count of its contacts
        (``owned_contacts``) with particles, their largest overlap ratio, their forces on the
        walls [N] (W, 3), and on the meshes with the moments about each mesh's pivot [N], [N m]
        (M, 3); sums (max for the ratio) over the ranks give the scene's."""
        meshes = len(self.scene.meshes)
        if self.sim is None:
            zero = np.zeros((meshes, 3))
            return {"contact_count": 0, "max_overlap_ratio": 0.0, "wall_force": np.zeros((len(self.scene.planes), 3)),
                    "mesh_force": zero, "mesh_torque": zero}
        c = self._owned_contacts_local()
        force, torque = np.zeros((meshes, 3)), np.zeros((meshes, 3))
        on_mesh = c["mesh"] >= 0
        if on_mesh.any():
            # the force on each mesh and its moment about the mesh's pivot now (sphere contacts)
            f = c["normal_force"][on_mesh, None] * c["normal"][on_mesh] - c["tangential_force"][on_mesh]
            pivot = np.array([mw.pose(self.time)[1] for mw in self.scene.meshes])[c["mesh"][on_mesh]]
            np.add.at(force, c["mesh"][on_mesh], f)
            np.add.at(torque, c["mesh"][on_mesh], np.cross(c["point"][on_mesh] - pivot, f))
        return {"contact_count": int((c["j"] >= 0).sum()), "max_overlap_ratio": self.sim.max_overlap_ratio(c),
                "wall_force": self.sim._wall_forces(c), "mesh_force": force, "mesh_torque": torque}

    def imbalance(self) -> float:
        """Load imbalance now: max / mean - 1 of the particles each rank owns (0: balanced)."""
        counts = np.array(self.comm.allgather(self.owned_count), dtype=np.float64)
        return float(counts.max() / counts.mean() - 1.0) if counts.sum() else 0.0

    def gather(self, name: str) -> np.ndarray:
        """A per-particle quantity of the whole scene, ordered by particle id, on every rank
        (``"position"``, ``"velocity"``, ``"angular_velocity"``; superquadric scenes also
        ``"orientation"`` and ``"angular_momentum"``)."""
        state = self._owned_state()
        parts = self.comm.allgather((state["id"], state[name]))
        ids = np.concatenate([i for i, _ in parts])
        values = np.concatenate([v for _, v in parts])
        out = np.empty_like(values)
        out[ids] = values
        return out


def _lor():
    from mpi4py import MPI

    return MPI.LOR


__all__ = ["DistributedSimulation"]
