"""The entities a Scene holds, as plain host data: materials, pair overrides, planes, mesh walls,
the domain, superquadric shapes and the particle arrays (SI units)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Material:
    """Bulk and surface properties of one material.

    ``young`` [Pa] and ``poisson`` [-] serve the Hertz-Mindlin law; ``normal_stiffness`` [N/m] and
    ``stiffness_ratio`` (kt/kn) serve the linear law. ``density`` [kg/m^3] is needed only for
    particle materials. ``friction``, ``rolling_friction`` [-] and ``restitution`` [-] are
    mixed between two materials by the rule in :func:`warpdem.contact.params.mix` unless
    :meth:`Scene.set_pair` overrides them. ``fixed``: particles of this material never move (a
    fixed bed, an obstacle); contacts and fluid forces still act on them and are reported, and
    their own mass enters the contact's effective mass as a free particle's would.
    """

    name: str
    density: float | None = None
    young: float | None = None
    poisson: float | None = None
    friction: float = 0.5
    restitution: float = 0.5
    rolling_friction: float = 0.0
    normal_stiffness: float | None = None
    stiffness_ratio: float = 2.0 / 3.0
    fixed: bool = False


@dataclass
class PairOverride:
    """Explicit contact parameters for one pair of materials (None: use the mixing rule)."""

    friction: float | None = None
    restitution: float | None = None
    rolling_friction: float | None = None
    normal_stiffness: float | None = None


@dataclass
class Plane:
    """A rigid infinite plane; particles live on the side ``normal`` points to."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]  # unit, pointing into the particle region
    material: str
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class MeshWall:
    """A rigid triangle-mesh wall (both sides of each triangle are solid to particles).

    ``vertices`` are its corners at t = 0 [m]; it moves rigidly: its pivot ``center`` [m] at
    ``velocity`` [m/s], the mesh turning about the pivot at ``angular_velocity`` [rad/s] (both
    constant): x(t) = c + v t + R(w t) (X - c)."""

    name: str
    vertices: np.ndarray  # (V, 3) [m]
    triangles: np.ndarray  # (T, 3) vertex indices
    material: str
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def moving(self) -> bool:
        return any(self.velocity) or any(self.angular_velocity)

    @property
    def reach(self) -> float:
        """The largest corner distance from the pivot [m]."""
        return float(np.linalg.norm(self.vertices - np.asarray(self.center), axis=1).max())

    @property
    def surface_speed(self) -> float:
        """An upper bound of any surface point's speed [m/s]: |v| + |w| reach."""
        return float(np.linalg.norm(self.velocity) + np.linalg.norm(self.angular_velocity) * self.reach)

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(rotation matrix R (3, 3), pivot c + v t [m]) at time t [s]."""
        w = np.asarray(self.angular_velocity, np.float64)
        rate = float(np.linalg.norm(w))
        rot = np.eye(3)
        if rate > 0.0:
            k = w / rate
            cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
            angle = rate * t
            rot = np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * cross @ cross
        return rot, np.asarray(self.center, np.float64) + np.asarray(self.velocity, np.float64) * t

    def vertices_at(self, t: float) -> np.ndarray:
        """The corners (V, 3) [m] at time t [s]."""
        rot, pivot = self.pose(t)
        return pivot + (self.vertices - np.asarray(self.center)) @ rot.T


@dataclass
class Domain:
    """Axis-aligned box [lo, hi] [m]; ``periodic`` axes wrap particles and contacts."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    periodic: tuple[bool, bool, bool] = (False, False, False)
    deformable: bool = False  # a periodic cell that can be stress- or strain-controlled (element tests)


@dataclass(frozen=True)
class SuperquadricShape:
    """One superquadric shape: half-axes (a, b, c) [m] and exponents (eps1, eps2) [-]
    (see :mod:`warpdem.superquadric` for the convention)."""

    half_axes: tuple[float, float, float]
    exponents: tuple[float, float]

    @property
    def blockiness(self) -> tuple[float, float]:
        """(n1, n2) = (2/eps1, 2/eps2)."""
        return 2.0 / self.exponents[0], 2.0 / self.exponents[1]


@dataclass
class Particles:
    """All particles of a scene, in the order they were added (this order is the particle id).

    A sphere has ``shape`` -1; a superquadric has the index of its entry in ``Scene.shapes``, and
    its ``radius`` is the bounding radius (the broad phase treats every particle as its bounding
    sphere). Orientations are unit quaternions (w, x, y, z), body to space; spheres keep (1, 0, 0, 0).
    """

    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) [m]
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) [m/s]
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) [rad/s]
    radius: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (N,) [m]
    material: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))  # (N,) index
    shape: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))  # (N,) -1: sphere
    orientation: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (N, 4) (w, x, y, z)

    @property
    def count(self) -> int:
        return int(self.radius.shape[0])

    @property
    def is_superquadric(self) -> np.ndarray:
        return self.shape >= 0

    def append(self, position, velocity, angular_velocity, radius, material, shape, orientation) -> np.ndarray:
        """Append particles (arrays of one length); returns their ids."""
        first = self.count
        self.position = np.concatenate([self.position, position])
        self.velocity = np.concatenate([self.velocity, velocity])
        self.angular_velocity = np.concatenate([self.angular_velocity, angular_velocity])
        self.radius = np.concatenate([self.radius, radius])
        self.material = np.concatenate([self.material, material]).astype(np.int32)
        self.shape = np.concatenate([self.shape, shape]).astype(np.int32)
        self.orientation = np.concatenate([self.orientation, orientation])
        return np.arange(first, self.count)


@dataclass
class ClumpSet:
    """Rigid clumps of one template and material, added together (``Scene.add_clumps``): their
    centres of mass (N, 3) [m], orientations (N, 4) unit quaternions (w, x, y, z) body to space,
    velocities (N, 3) [m/s] and angular velocities (N, 3) [rad/s]."""

    template: str
    material: str
    positions: np.ndarray
    orientations: np.ndarray
    velocities: np.ndarray
    angular_velocities: np.ndarray

    @property
    def count(self) -> int:
        return len(self.positions)
