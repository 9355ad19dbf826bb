"""The host facade: build a scene on a device, run it, watch it, read results back as NumPy."""

from __future__ import annotations

import signal
import threading
import time as _time
import warnings
from dataclasses import dataclass

import numpy as np
import warp as wp

from warpdem import readouts
from warpdem.budget import check_run_length, check_simulation_memory
from warpdem.contact.params import PAIR_FRICTION, pair_table
from warpdem.contact.timestep import time_step_limits
from warpdem.contact_reports import ContactReports
from warpdem.engine.capacity import ContactTableWatch
from warpdem.engine.ghosts import set_ghost_states
from warpdem.engine.model import build_model
from warpdem.engine.solver import Solver
from warpdem.errors import (NumericalSafetyWarning, SimulationError, check_choice, check_positive, check_range,
                            check_whole_count)
from warpdem.io.checkpoint import load_checkpoint, save_checkpoint
from warpdem.progress import ProgressBar
from warpdem.safety import EnergyWatch, SafetyReport, safety_report, warn_findings
from warpdem.scene.bodies import particle_masses, particle_sizes, principal_inertia
from warpdem.scene.scene import Scene
from warpdem.scene.toml import scene_from_dict, scene_to_dict
from warpdem.specimen.box import SpecimenBox
from warpdem.specimen.cell import PeriodicCell

DEFAULT_BLOCK_STEPS = 64  # steps per recorded block (one CUDA graph each)
OVERLAP_TOUCH_TOLERANCE = 1e-6  # initial overlaps below this fraction of the smaller radius are ignored


@dataclass
class Monitor:
    """Scalar health figures of the current state (host, float64)."""

    time: float  # [s]
    step: int
    kinetic_energy: float  # translational + rotational [J]
    coordination_number: float  # 2 x particle-particle contacts / N
    max_overlap_ratio: float  # max overlap / smaller radius (walls: / radius)
    contact_count: int  # particle-particle contacts
    wall_forces: np.ndarray  # (W, 3) force on each wall [N]
    nonconverged_contacts: int = 0  # superquadric contact solves that hit their cap since the start
    mesh_forces: np.ndarray = None  # (M, 3) contact force on each mesh [N]
    mesh_torques: np.ndarray = None  # (M, 3) its moment about the mesh's pivot [N m]


@dataclass
class RunSummary:
    steps: int
    wall_time: float  # [s]
    particle_count: int
    dt: float
    dt_critical: float
    rebuilds: int
    monitor: Monitor  # at the end of the run
    max_overlap_ratio: float  # the largest seen at the run's monitor checks

    @property
    def particle_steps_per_second(self) -> float:
        return self.steps * self.particle_count / max(self.wall_time, 1e-12)

    def __str__(self) -> str:
        m = self.monitor
        return "\n".join(
            [
                f"steps                 {self.steps} (to t = {m.time:.6g} s, {self.rebuilds} neighbour-list rebuilds)",
                f"wall time             {self.wall_time:.2f} s",
                f"particle-steps/s      {self.particle_steps_per_second:.3e}",
                f"dt                    {self.dt:.4e} s = {self.dt / self.dt_critical:.3f} x critical ({self.dt_critical:.4e} s)",
                f"max overlap ratio     {self.max_overlap_ratio:.4f} (largest at the monitor checks; "
                f"{m.max_overlap_ratio:.4f} at the end)",
                f"coordination number   {m.coordination_number:.3f}",
                f"kinetic energy        {m.kinetic_energy:.6e} J",
            ]
        )


@dataclass(frozen=True)
class RankPart:
    """What makes a Simulation one MPI rank's part of a whole scene (warpdem.parallel builds it).

    ghosts: the scene's last ``ghosts`` particles are ghosts, read-only copies of particles another
        rank integrates: the step neither moves them nor sums their contacts, but they are
        partners in the other particles' contacts; set them with :meth:`Simulation.set_ghost_states`
        after each step. Reports (energies, contacts, monitors) still count them.
    global_ids: the particles' ids in the whole scene (scene order): the order contact forces are
        summed in under the ``rows_by_id`` tuning (warpdem.engine.tuning), so that such a run
        equals one rank's bitwise; also which side of a pair ``contacts()`` reports (the smaller
        id's, as one rank does).
    couple_fluid: False: a scene with a fluid gets the held fluid force in its step but no fluid of
        its own (``fluid`` None); the caller couples one (every rank holds the whole fluid and
        attaches it to its local Simulation).
    """

    ghosts: int = 0
    global_ids: np.ndarray | None = None
    couple_fluid: bool = True


class Simulation(ContactReports):
    """A scene running on one device.

    Args (all but ``scene`` and ``device`` by keyword):
        scene: the Scene (validated here).
        device: Warp device, e.g. ``"cpu"`` or ``"cuda:0"`` (default: Warp's default device).
        dt: time step [s]; default ``dt_factor * dt_critical``. ``dt_critical`` is the stable step
            of a dense packing of the scene's particles (12 contacts each, at the overlap warning
            limit; :mod:`warpdem.timestep`): above it the safety report warns, above the limit of
            one isolated contact (``time_step_limits.single_contact``) is an error.
        dt_factor: fraction of the critical time step used when ``dt`` is None; default (None):
            0.8, but at most 0.2 x the Rayleigh time (linear law: 0.2 / w of the stiffest contact),
            so that a collision is still resolved in ~10 or more steps.
        skin: Verlet skin [m]; default half the smallest radius.
        allow_overlap: accept particles that overlap at the start.
        overlap_warning: overlap / radius above which monitors act (default 0.05).
        overlap_action: ``"warn"`` (a ``NumericalSafetyWarning``) or ``"error"`` (a SimulationError).
        block_steps: steps per block (one graph each).
        rebuild_every_step: rebuild the neighbour list before every step (testing aid; slow).
        neighbor_capacity: initial neighbours per particle; the list regrows by itself when full.
        graph: replay each block of steps as one captured graph (CUDA graph, or Warp's CPU graph).
        safety_warnings: issue the findings of :meth:`safety_report` as NumericalSafetyWarnings at
            construction (default True).
        part: a :class:`RankPart` when this Simulation is one MPI rank's part of a scene
            (warpdem.parallel builds it): its ghosts, the particles' ids in the whole scene, and
            whether it owns its fluid. None: a whole scene.
        load_units: the fixed-point units of the specimen's load sums, a box's walls' or a
            deformable cell's (default: from the scene's particles; the ranks of one run pass the
            whole scene's, so their sums add up; a checkpoint passes those the run started with).
    """

    def __init__(
        self,
        scene: Scene,
        device=None,
        *,
        dt: float | None = None,
        dt_factor: float | None = None,
        skin: float | None = None,
        allow_overlap: bool = False,
        overlap_warning: float = 0.05,
        overlap_action: str = "warn",
        block_steps: int = DEFAULT_BLOCK_STEPS,
        rebuild_every_step: bool = False,
        neighbor_capacity: int = 16,
        graph: bool = True,
        safety_warnings: bool = True,
        part: RankPart | None = None,
        load_units=None,
    ):
        self.scene = scene
        if scene.clumps:
            raise ValueError(f"the scene holds {scene.clump_count} clumps: this version describes clumps (templates, "
                             "placement, scene files) but does not simulate them yet (issue 26: the engine is to come)")
        self.memory_estimate = check_simulation_memory(scene, device, neighbor_capacity)  # [bytes], a lower bound
        part = RankPart() if part is None else part
        self.model, state = build_model(scene, device, part.ghosts, load_units)
        self.device = self.model.device
        self.overlap_warning = check_positive("overlap_warning", overlap_warning, "-")
        self.time_step_limits = time_step_limits(scene, overlap_ratio=self.overlap_warning)
        self.dt_critical = self.time_step_limits.critical
        self.dt_rayleigh = self.time_step_limits.rayleigh  # for reference (None for the linear law)
        dt = self.time_step_limits.time_step(dt, dt_factor)
        self.dt = dt
        self.skin = 0.5 * self.model.radius_min if skin is None else check_positive("skin", skin, "m")
        self.overlap_action = check_choice("overlap_action", overlap_action, ("warn", "error"))
        self.step_count = 0
        self.monitors: list[Monitor] = []  # one per monitor interval of run(), oldest first
        self.solver = Solver(self.model, state, self.dt, self.skin, block_steps=block_steps,
                             rebuild_every_step=rebuild_every_step, neighbor_capacity=neighbor_capacity,
                             use_graph=graph)
        self._global_ids = None if part.global_ids is None else np.asarray(part.global_ids, dtype=np.int64)
        if part.global_ids is not None:
            self.solver.neighbors.set_row_keys(part.global_ids)
        self.solver.rebuild_now()
        self._contact_buffers = None
        # the element-test controls of a specimen box (None without one)
        self.specimen = SpecimenBox(self) if self.model.config.wall_loads else None
        if self.model.config.deforming_cell:
            self.specimen = PeriodicCell(self)
        # the pore fluid of a coupled scene (None when dry: a dry scene never imports JAX)
        self.fluid = None
        if scene.fluid is not None and part.couple_fluid:
            from coupling.coupled import FluidCoupling

            self.fluid = FluidCoupling(self)
        # host constants of the particles (the monitors need them at every check)
        self._refresh_particle_constants()
        if not allow_overlap:
            self._check_initial_overlaps()
        self._energy_watch = EnergyWatch(self)
        self._contact_table = ContactTableWatch(self.model.config.friction)
        self._warned_escape = False
        if safety_warnings:
            warn_findings(self.safety_report())

    def safety_report(self) -> SafetyReport:
        """The numerical-safety report of the run as it stands (:mod:`warpdem.safety`): dt against
        the Rayleigh limit and the fastest collision, its overlap, float32 resolution, list use."""
        return safety_report(self)

    # ------------------------------------------------------------------ run-time parameters
    def set_friction(self, friction: float | None, materials=None) -> None:
        """Change the particle-particle Coulomb friction for the following steps (e.g. a low
        friction while a specimen is prepared, which densifies it); ``None`` restores the scene's.

        materials: names whose pairs with each other change (default: every material that has
        particles); pairs with walls keep theirs. The scene must have friction somewhere (a
        frictionless scene compiles no tangential history to switch on).
        """

        table = self.model.pair_params.numpy()
        scene_table = pair_table(self.scene)
        names = self.scene.material_names()
        if materials is None:
            chosen = sorted({names[k] for k in np.unique(self.scene.particles.material)})
        else:
            chosen = [materials] if isinstance(materials, str) else list(materials)
        index = [self.scene._material_index(n, "set_friction materials") for n in chosen]
        if friction is not None:
            friction = check_range("set_friction friction", friction, 0.0, np.inf, "-")
            if friction > 0 and not self.model.config.friction:
                raise ValueError("set_friction: this scene was built without friction (every pair mu = 0), so its "
                                 "kernels carry no tangential history; give a material friction > 0 in the scene")
        for a in index:
            for b in index:
                table[a, b, PAIR_FRICTION] = scene_table[a, b, PAIR_FRICTION] if friction is None else friction
        self.model.pair_params.assign(table)

    def _refresh_particle_constants(self) -> None:
        """The host copies of sizes, masses and inertias, from the scene's particles."""
        self._sizes = particle_sizes(self.scene)
        self._masses = particle_masses(self.scene)
        self._inertia = principal_inertia(self.scene)

    def save_checkpoint(self, path):
        """Write the complete state to ``path`` for an exact restart (see warpdem.checkpoint)."""

        return save_checkpoint(self, path)

    @classmethod
    def from_checkpoint(cls, path, device=None) -> "Simulation":
        """The simulation a checkpoint holds, ready to continue bitwise as if never stopped (on
        the device it was written on, or ``device``)."""

        return load_checkpoint(path, cls, device)

    def current_scene(self) -> Scene:
        """The scene as it stands now: particles at their current positions, velocities, angular
        velocities, radii and orientations; walls through their current positions (specimen walls
        at rest, the others keeping their velocity). Contact history is not part of a scene."""

        p = self.scene.particles
        saved = (p.position, p.velocity, p.angular_velocity, p.orientation)
        p.position, p.velocity, p.angular_velocity = self.positions(), self.velocities(), self.angular_velocities()
        if self.model.config.superquadrics:
            p.orientation = self.orientations()
        try:
            data = scene_to_dict(self.scene)
        finally:
            p.position, p.velocity, p.angular_velocity, p.orientation = saved
        points, velocity = self.wall_points(), self.model.wall_velocity.numpy().astype(np.float64).reshape(-1, 3)
        for w, plane in enumerate(data["planes"]):
            plane["point"] = points[w].tolist()
            plane["velocity"] = [0.0, 0.0, 0.0] if w in self.model.specimen_walls else velocity[w].tolist()
        for mw, block in zip(self.scene.meshes, data.get("meshes", [])):  # placed where they are now
            block.update(vertices=mw.vertices_at(self.time).tolist(), center=mw.pose(self.time)[1].tolist())
        if self.model.config.deforming_cell:  # the cell as it is now
            data["domain"]["hi"] = (np.asarray(data["domain"]["lo"]) + self.specimen.spans()).tolist()
        scene = scene_from_dict(data)
        scene.run_settings, scene.output_settings = dict(self.scene.run_settings), dict(self.scene.output_settings)
        scene.stages = list(self.scene.stages)
        return scene

    def set_ghost_states(self, positions, velocities, angular_velocities, orientations=None) -> None:
        """The ghosts' state now (arrays (G, 3) in scene order of the ghosts: [m], [m/s], [rad/s];
        ``RankPart.ghosts`` of the constructor; superquadric scenes also ``orientations`` (G, 4)). Raises
        the rebuild flag where a ghost moved more than skin / 2 since the last rebuild, as the
        step does for the others (on the device: warpdem/ghosts.py)."""

        set_ghost_states(self, positions, velocities, angular_velocities, orientations)

    def set_angular_momenta(self, angular_momenta) -> None:
        """Superquadric scenes: the space-frame angular momenta (N, 3) in scene order [kg m^2/s],
        as they are (a Simulation computes them from the scene's angular velocities, which loses
        the last bits of a running state's: an MPI rank's fresh part of a scene sets them)."""
        if not self.model.config.superquadrics:
            raise ValueError("set_angular_momenta: superquadric scenes only (spheres keep I w)")
        state = self.solver.state
        values = np.asarray(angular_momenta, dtype=np.float64).reshape(self.model.particle_count, 3)
        sorted_values = values[state.particle_id.numpy()].astype(np.dtype(self.scene.precision))
        state.angular_momentum.assign(wp.array(sorted_values, dtype=self.model.vec3, device=self.device))

    def scale_radii(self, factor: float) -> None:
        """Multiply every sphere's radius by ``factor`` (radius expansion: a specimen grown in
        place to a porosity or a stress; see element_tests.radius_expansion). Masses follow (same
        density); the scene's radii are updated to match, the grid and list are rebuilt, and the
        overlaps this creates push the particles apart in the following steps. Spheres only."""
        factor = self.scene.scale_radii(factor)
        # the device radii are the scene's (float64) in the run's precision, as a new Simulation of
        # the grown scene would have them: a scene, a checkpoint or an MPI rank's part built from it
        # holds the same bits
        p = self.scene.particles
        state = self.solver.state
        grown = p.radius[state.particle_id.numpy()].astype(np.dtype(self.scene.precision))
        state.radius.assign(grown)
        m = self.model
        m.radius_max, m.radius_min = float(grown.max()), float(grown.min())
        self._refresh_particle_constants()
        self._energy_watch.disable()  # the overlaps the growth makes are an energy source
        nl = self.solver.neighbors
        if 2.0 * m.radius_max + nl.skin > nl.grid.cell.min() or factor < 1.0:
            nl.regrid(m.radius_max * (1.1 if factor > 1.0 else 1.0))  # headroom: further growth without a new grid
        self.solver._invalidate()
        self.solver.rebuild_now(self.step_count)

    # ------------------------------------------------------------------ time
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.step_count * self.dt

    @property
    def particle_count(self) -> int:
        return self.model.particle_count

    @property
    def block_steps(self) -> int:
        """Steps per recorded block: stepping in whole blocks replays whole graphs."""
        return self.solver.block_steps

    def step(self, count: int = 1) -> None:
        """Advance ``count`` time steps (with a fluid: one fluid step at each multiple of the
        coupling interval, its force held over the interval)."""
        count = int(count)
        if count < 0:
            raise ValueError(f"step count = {count}: must be >= 0")
        while count > 0:
            n = count
            if self.fluid is not None:
                if self.step_count % self.fluid.interval == 0:
                    self.fluid.exchange()
                n = min(count, self.fluid.interval - self.step_count % self.fluid.interval)
            try:
                self.solver.advance(n, self.step_count)
            finally:
                self.step_count += self.solver.steps_done
            count -= n

    def run(self, duration: float | None = None, steps: int | None = None, progress: bool = False,
            output=None, output_interval: float | None = None, checkpoint=None,
            checkpoint_interval: float | None = None, allow_long: bool = False) -> RunSummary:
        """Run for ``duration`` [s] (or ``steps``), writing snapshots and monitors.

        Args:
            output: a :class:`warpdem.output.HDF5Writer` or None.
            output_interval: simulated time between monitor checks and snapshots [s] (default:
                20 per run). Each check computes a :class:`Monitor` (appended to ``monitors``),
                which warns or raises on large overlaps.
            progress: show a progress bar with ETA on stderr.
            checkpoint: a path: a checkpoint is written there every ``checkpoint_interval`` [s]
                of simulated time (default: only at the end), at the end, and on SIGINT/SIGTERM
                before the run stops with KeyboardInterrupt.
            allow_long: run even beyond ``budget.LONG_RUN_STEPS`` steps (refused otherwise, with
                what the run would take: a duration in the wrong unit or a tiny step).
        """
        if (duration is None) == (steps is None):
            raise ValueError("run: give exactly one of duration [s] or steps")
        if steps is not None:
            total = check_whole_count("run steps", steps, "steps")
        else:
            total = max(1, int(round(check_positive("run duration", duration, "s") / self.dt)))
        check_run_length(self.scene, self.dt, total, allow_long, option="allow_long=True")
        # monitors (and snapshots, with an output) every interval; 20 per run by default
        interval_time = output_interval if output_interval is not None else total * self.dt / 20
        interval = max(1, int(round(check_positive("output_interval", interval_time, "s") / self.dt)))
        chunk = max(self.solver.block_steps, min(interval, 4096))
        bar = ProgressBar(total, enabled=progress)
        rebuilds0 = self.solver.rebuild_count
        first_check = len(self.monitors)
        t0 = _time.perf_counter()
        done, next_check = 0, interval
        every = total if checkpoint_interval is None else max(
            1, int(round(check_positive("checkpoint_interval", checkpoint_interval, "s") / self.dt)))
        next_checkpoint = every
        if output is not None:
            output.write(self, self.monitor())
        stop = StopRequest() if checkpoint is not None else None
        try:
            while done < total:
                n = min(chunk, total - done, next_check - done, next_checkpoint - done if checkpoint else chunk)
                self.step(n)
                done += n
                bar.update(done, self.time)
                if checkpoint is not None and (done >= next_checkpoint or done == total or stop.requested):
                    self.save_checkpoint(checkpoint)
                    next_checkpoint += every
                    if stop.requested:
                        raise KeyboardInterrupt(f"{stop.requested} at step {self.step_count} (t = {self.time:.6g} s): "
                                                f"checkpoint written to {checkpoint}")
                if done >= next_check or done == total:
                    mon = self.monitor()  # warns (or raises) on large overlaps
                    self.monitors.append(mon)
                    if output is not None:
                        output.write(self, mon)  # every interval, and always the final state
                    next_check += interval
        except SimulationError:
            if output is not None:
                output.write(self)  # the last good state (a non-finite step is never committed)
            raise
        finally:
            bar.close()
            if stop is not None:
                stop.release()
        wp.synchronize_device(self.device)
        wall = _time.perf_counter() - t0
        checks = self.monitors[first_check:] or [self.monitor()]
        return RunSummary(
            steps=total, wall_time=wall, particle_count=self.particle_count, dt=self.dt,
            dt_critical=self.dt_critical, rebuilds=self.solver.rebuild_count - rebuilds0, monitor=checks[-1],
            max_overlap_ratio=max(m.max_overlap_ratio for m in checks),
        )

    # ------------------------------------------------------------------ results
    def _scene_order(self, array: wp.array, ids=None) -> np.ndarray:
        """``array`` (sorted order) in scene order; ``ids``: the state's particle_id, if read already."""
        ids = self.solver.state.particle_id.numpy() if ids is None else ids
        values = array.numpy().astype(np.float64)
        out = np.empty_like(values)
        out[ids] = values
        return out

    def positions(self) -> np.ndarray:
        """Particle centres, shape (N, 3) [m], in scene order."""
        return self._scene_order(self.solver.state.position)

    def velocities(self) -> np.ndarray:
        """Particle velocities, shape (N, 3) [m/s] (leapfrog: at t - dt/2)."""
        return self._scene_order(self.solver.state.velocity)

    def angular_velocities(self) -> np.ndarray:
        """Angular velocities, shape (N, 3) [rad/s] (at t - dt/2)."""
        return self._scene_order(self.solver.state.angular_velocity)

    def radii(self) -> np.ndarray:
        """Radii (N,) [m]; the bounding radius for a superquadric."""
        return self.scene.particles.radius.copy()

    def orientations(self) -> np.ndarray:
        """Unit quaternions (w, x, y, z), body to space, shape (N, 4); spheres: (1, 0, 0, 0)."""
        p = self.scene.particles
        if not self.model.config.superquadrics:
            return np.tile([1.0, 0.0, 0.0, 0.0], (p.count, 1))
        q = self._scene_order(self.solver.state.orientation)
        out = q[:, [3, 0, 1, 2]]  # Warp stores (x, y, z, w)
        out[~p.is_superquadric] = (1.0, 0.0, 0.0, 0.0)  # sphere orientations are not tracked
        return out

    def angular_momenta(self) -> np.ndarray:
        """Space-frame angular momenta about the centres (N, 3) [kg m^2/s] (at t - dt/2)."""
        if not self.model.config.superquadrics:
            return self._inertia * self.angular_velocities()
        return self._scene_order(self.solver.state.angular_momentum)

    def masses(self) -> np.ndarray:
        """Particle masses (N,) [kg]."""
        return self._masses.copy()

    def solid_volume(self) -> float:
        """Total volume of the particles [m^3] (spheres and superquadrics, overlaps not removed)."""
        return readouts.solid_volume(self.scene, self._masses)

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy [J] (float64 on the host).

        Superquadrics: 1/2 pi . I^-1 pi with the body-frame momentum pi = R^T L."""
        v = self.velocities()
        if self.model.config.superquadrics:
            return readouts.state_kinetic_energy(self._masses, self._inertia, v, orientations=self.orientations(),
                                                 angular_momenta=self.angular_momenta())
        return readouts.state_kinetic_energy(self._masses, self._inertia, v, self.angular_velocities())

    def particle_kinetic_energies(self) -> tuple[np.ndarray, np.ndarray]:
        """Each particle's translational and rotational kinetic energy, (N,) each [J], scene order
        (their sums are :meth:`kinetic_energy`)."""
        v = self.velocities()
        if self.model.config.superquadrics:
            return readouts.particle_kinetic_energies(self._masses, self._inertia, v, orientations=self.orientations(),
                                                      angular_momenta=self.angular_momenta())
        return readouts.particle_kinetic_energies(self._masses, self._inertia, v, self.angular_velocities())

    def monitor(self, warn: bool = True) -> Monitor:
        """Compute the health figures; warns (NumericalSafetyWarning) on large overlaps."""
        evaluated = self._evaluate_contacts()
        c = self._contacts(evaluated, ordered=False)  # monitors count and sum: no reorder
        mesh_forces, mesh_torques = self._mesh_loads(evaluated)
        n = self.particle_count
        pair = c["j"] >= 0
        ratio = self.max_overlap_ratio(c)
        mon = Monitor(
            time=self.time, step=self.step_count, kinetic_energy=self.kinetic_energy(),
            coordination_number=2.0 * int(pair.sum()) / n, max_overlap_ratio=ratio,
            contact_count=int(pair.sum()), wall_forces=self._wall_forces(c),
            nonconverged_contacts=self.solver.nonconverged_count if self.model.config.superquadrics else 0,
            mesh_forces=mesh_forces, mesh_torques=mesh_torques,
        )
        if warn:
            self.check_overlaps(ratio, stacklevel=3)
        if warn and self.fluid is not None:
            self.fluid.check_stability()
        if warn:
            x = self.positions()
            self._energy_watch.check(self, mon.kinetic_energy, x)
            self._contact_table.check(self, c)
            self._check_escapes(x)
        return mon

    def _check_escapes(self, x: np.ndarray) -> None:
        """Warn once when a particle is wholly behind a wall plane (it passed through: too fast for
        dt, or pushed through by an overlap) or outside a non-periodic domain."""
        if self._warned_escape:
            return
        r = self.scene.particles.radius
        where = ""
        for w, (point, normal) in enumerate(zip(self.wall_points(), self.model.wall_normal.numpy().astype(np.float64))):
            behind = np.flatnonzero((x - point) @ normal < -r)
            if len(behind):
                where = f"{len(behind)} particles (first {behind[0]}) are wholly behind wall {w}"
                break
        if not where and self.scene.domain is not None:
            lo, hi = np.asarray(self.model.domain_lo), np.asarray(self.model.domain_hi)
            open_axes = ~np.asarray(self.model.periodic)
            out = np.flatnonzero((((x < lo - r[:, None]) | (x > hi + r[:, None])) & open_axes).any(axis=1))
            if len(out):
                where = f"{len(out)} particles (first {out[0]}) have left the domain [{lo.tolist()}, {hi.tolist()}]"
        if where:
            self._warned_escape = True
            warnings.warn(
                f"step {self.step_count} (t = {self.time:.6g} s): {where}: they passed through it (a speed above "
                "r / dt, or an overlap pushed them) or flew out; lower dt_factor or the speeds, stiffen the walls, or "
                "enlarge the domain", NumericalSafetyWarning, stacklevel=3)

    def check_overlaps(self, max_overlap_ratio: float, stacklevel: int = 2) -> bool:
        """Warn (or raise, with ``overlap_action="error"``) when the largest overlap / radius exceeds
        ``overlap_warning``; returns whether it did. The monitors call it, and so do the element
        tests' equilibrium loops."""
        return readouts.check_overlap_ratio(max_overlap_ratio, self.overlap_warning, self.overlap_action,
                                            self.step_count, self.time, stacklevel=stacklevel + 1)

    def max_overlap_ratio(self, c: dict) -> float:
        """The largest overlap over the smaller size among the contacts ``c`` (0 without any)."""
        return readouts.max_overlap_ratio(c, self._sizes)

    def _overlap_ratios(self, c: dict) -> np.ndarray:
        """Overlap of each contact over the smaller size (the particle's, for a wall): the radius
        of a sphere, the smallest half-axis of a superquadric."""
        return readouts.overlap_ratios(c, self._sizes)

    def _check_initial_overlaps(self) -> None:
        c = self.contacts()
        ratio = self._overlap_ratios(c)
        bad = ratio > OVERLAP_TOUCH_TOLERANCE
        if bad.any():
            k = int(np.argmax(ratio))
            other = (f"particle {c['j'][k]}" if c["j"][k] >= 0 else f"wall {c['wall'][k]}" if c["wall"][k] >= 0
                     else f"mesh {c['mesh'][k]}")
            raise ValueError(
                f"initial overlaps: {int(bad.sum())} contacts overlap at the start; worst is particle {c['i'][k]} "
                f"with {other}, overlap {c['overlap'][k]:.4g} m = {ratio[k]:.4g} of the radius. Place particles "
                "apart (overlap must be 0 m) or pass allow_overlap=True"
            )


class StopRequest:
    """SIGINT/SIGTERM during a checkpointed run: remember it, so that the run writes a checkpoint
    at the next chunk boundary and then stops (the handlers are restored afterwards)."""

    def __init__(self):
        self.requested = None
        self._previous = {}
        if threading.current_thread() is threading.main_thread():  # signals reach the main thread only
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.requested = signal.Signals(signum).name

    def release(self):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
