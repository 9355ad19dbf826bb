"""The whole scene of a run over MPI ranks, read and controlled as one :class:`warpdem.Simulation`.

:class:`WholeScene` gives :class:`~warpdem.parallel.runner.DistributedSimulation` the read-outs
and run-time controls that the element-test procedures (:mod:`warpdem.element_tests`) and
multi-stage workflows (:mod:`warpdem.stages`) use: the contacts, per-particle state and
measures of the whole scene, radius growth, a friction change, the current scene and a
checkpoint. Every method is collective (call it on every rank alike) and every rank gets the
same answer, the one-rank Simulation's bit for bit: the contacts are gathered from every rank
into :func:`warpdem.readouts.sort_contacts` order, per-particle values into particle-id order,
and the sums of :mod:`warpdem.readouts` run over them as on one rank. A correctness layer: each
read-out gathers the whole scene's contacts or state on every rank.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warpdem import readouts
from warpdem.errors import check_positive
from warpdem.parallel.parts import write_checkpoint
from warpdem.progress import ProgressBar
from warpdem.scene.bodies import particle_masses, particle_sizes, principal_inertia
from warpdem.scene.toml import scene_from_dict, scene_to_dict
from warpdem.simulation import DEFAULT_BLOCK_STEPS


@dataclass(frozen=True)
class WholeSceneModel:
    """The figures of the whole scene's model that the read-outs use (a Simulation's ``model``
    has them among many others): which axes are periodic, the periodic box [m], the wall count."""

    periodic: tuple
    box_length: np.ndarray
    wall_count: int


class WholeScene:
    """Mixin of :class:`~warpdem.parallel.runner.DistributedSimulation`: Simulation's read-outs
    and controls over the whole scene (collective)."""

    block_steps = DEFAULT_BLOCK_STEPS  # the local Simulations' (element tests check every few blocks)
    overlap_warning = 0.05  # as Simulation's defaults
    overlap_action = "warn"

    def _whole_scene_setup(self) -> None:
        scene = self.scene
        domain = scene.domain
        length = np.zeros(3) if domain is None else np.asarray(domain.hi, float) - np.asarray(domain.lo, float)
        self.model = WholeSceneModel(self.periodic, length, len(scene.planes))
        self._friction = None  # a friction change (set_friction's arguments) the local Simulations take
        self._refresh_constants()

    def _refresh_constants(self) -> None:
        self._masses = particle_masses(self.scene)
        self._sizes = particle_sizes(self.scene)
        self._inertia = principal_inertia(self.scene)

    # ------------------------------------------------------------------ state, by particle id
    def positions(self) -> np.ndarray:
        return self.gather("position")

    def velocities(self) -> np.ndarray:
        return self.gather("velocity")

    def angular_velocities(self) -> np.ndarray:
        return self.gather("angular_velocity")

    def orientations(self) -> np.ndarray:
        if not self.superquadrics:
            return np.tile([1.0, 0.0, 0.0, 0.0], (self.particle_count, 1))
        return self.gather("orientation")

    def angular_momenta(self) -> np.ndarray:
        if not self.superquadrics:
            return self._inertia * self.angular_velocities()
        return self.gather("angular_momentum")

    def radii(self) -> np.ndarray:
        return self.scene.particles.radius.copy()

    def masses(self) -> np.ndarray:
        return self._masses.copy()

    def solid_volume(self) -> float:
        return readouts.solid_volume(self.scene, self._masses)

    def kinetic_energy(self) -> float:
        if self.superquadrics:
            return readouts.state_kinetic_energy(self._masses, self._inertia, self.velocities(),
                                                 orientations=self.orientations(),
                                                 angular_momenta=self.angular_momenta())
        return readouts.state_kinetic_energy(self._masses, self._inertia, self.velocities(),
                                             self.angular_velocities())

    def particle_kinetic_energies(self) -> tuple[np.ndarray, np.ndarray]:
        if self.superquadrics:
            return readouts.particle_kinetic_energies(self._masses, self._inertia, self.velocities(),
                                                      orientations=self.orientations(),
                                                      angular_momenta=self.angular_momenta())
        return readouts.particle_kinetic_energies(self._masses, self._inertia, self.velocities(),
                                                  self.angular_velocities())

    # ------------------------------------------------------------------ contacts
    def contacts(self) -> dict:
        """Every contact of the scene once (``Simulation.contacts`` fields and order)."""
        mine = self.owned_contacts()
        parts = [c for c in self.comm.allgather(mine) if c is not None]
        return readouts.sort_contacts({k: np.concatenate([c[k] for c in parts]) for k in parts[0]})

    def contact_forces(self, contacts: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
        c = self.contacts() if contacts is None else contacts
        return readouts.contact_force_sums(c, self.positions(), self._separation)

    def stress_tensor(self, volume: float | None = None, particles=None, contacts: dict | None = None) -> np.ndarray:
        return readouts.stress_tensor(self, volume, particles, contacts)

    def separation(self, xi: np.ndarray, xj: np.ndarray) -> np.ndarray:
        # a deforming cell's lengths now: as a rank's local Simulation has them (every rank's agree)
        box = self.sim.model.box_length if self.deforming else self.model.box_length
        return readouts.periodic_separation(xi, xj, self.model.periodic, box)

    _separation = separation

    def _wall_forces(self, c: dict) -> np.ndarray:
        return readouts.wall_force_sums(c, self.model.wall_count)

    def max_overlap_ratio(self, c: dict) -> float:
        return readouts.max_overlap_ratio(c, self._sizes)

    def check_overlaps(self, max_overlap_ratio: float, stacklevel: int = 2) -> bool:
        return readouts.check_overlap_ratio(max_overlap_ratio, self.overlap_warning, self.overlap_action,
                                            self.step_count, self.time, stacklevel=stacklevel + 1)

    # ------------------------------------------------------------------ controls
    def scale_radii(self, factor: float) -> None:
        """Multiply every sphere's radius by ``factor`` (as ``Simulation.scale_radii``); the halo
        grows with the largest radius, so the ranks re-decompose at once."""
        factor = self.scene.scale_radii(factor)
        p = self.scene.particles
        self._fixed["radius"] = self._fixed["radius"] * factor  # the same bits as the scene's
        self.halo = 2.0 * float(p.radius.max()) + self.skin
        self._refresh_constants()
        self._redecompose()

    def set_friction(self, friction: float | None, materials=None) -> None:
        """``Simulation.set_friction`` on every local Simulation, now and after re-decompositions."""
        self._friction = None if friction is None else (friction, materials)
        if self.sim is not None:
            self.sim.set_friction(friction, materials)

    def run(self, duration: float | None = None, steps: int | None = None, progress: bool = False) -> str:
        """Run for ``duration`` [s] (or ``steps``); returns a one-line report."""

        if (duration is None) == (steps is None):
            raise ValueError("run: give exactly one of duration [s] or steps")
        total = int(steps) if steps is not None else int(round(check_positive("duration", duration, "s") / self.dt))
        bar = ProgressBar(total, enabled=progress and self.comm.Get_rank() == 0)
        done = 0
        try:
            while done < total:
                n = min(4 * self.block_steps, total - done)
                self.step(n)
                done += n
                bar.update(done, self.time)
        finally:
            bar.close()
        contacts = self.contacts()
        self.check_overlaps(self.max_overlap_ratio(contacts))
        return (f"ran {total} steps to t = {self.time:.6g} s on {self.comm.Get_size()} ranks: kinetic energy "
                f"{self.kinetic_energy():.4e} J, {int((contacts['j'] >= 0).sum())} particle contacts")

    # ------------------------------------------------------------------ scene and restart
    def current_scene(self):
        """The whole scene as it stands now (``Simulation.current_scene``): the walls as a rank's
        local Simulation has them (every rank's are the same), the particles gathered."""

        particles = copy.deepcopy(self.scene.particles)
        particles.position, particles.velocity = self.positions(), self.velocities()
        particles.angular_velocity = self.angular_velocities()
        if self.superquadrics:
            particles.orientation = self.orientations()
        root = self.comm.allgather(self.sim is not None).index(True)
        data = None
        if self.comm.Get_rank() == root:
            local = self.sim.current_scene()
            local.particles = particles
            data = scene_to_dict(local)
        scene = scene_from_dict(self.comm.bcast(data, root=root))
        scene.run_settings, scene.output_settings = dict(self.scene.run_settings), dict(self.scene.output_settings)
        scene.stages = list(self.scene.stages)
        return scene

    def save_checkpoint(self, path) -> None:
        """A distributed checkpoint (one part per rank plus the index ``path``) of this moment."""

        write_checkpoint(self, Path(path), self.scene.source_text or "")


__all__ = ["WholeScene", "WholeSceneModel"]
