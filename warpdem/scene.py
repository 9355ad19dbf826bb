"""The scene: everything a run needs, described on the host in SI units.

A :class:`Scene` holds materials, particles, walls, the domain and the physics options. It is plain
Python and NumPy (nothing touches a device) and is validated as it is built: each error names the
field, the value, the allowed range and the unit. :class:`warpdem.Simulation` turns it into device
arrays. The same schema is read from TOML by :meth:`Scene.from_toml` (see ``docs/scene.md``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .errors import check_choice, check_positive, check_range, check_vector3, check_vectors

CONTACT_LAWS = ("hertz_mindlin", "linear")
ROLLING_MODELS = ("none", "constant_torque")
PRECISIONS = ("float32", "float64")


@dataclass
class Material:
    """Bulk and surface properties of one material.

    ``young`` [Pa] and ``poisson`` [-] serve the Hertz-Mindlin law; ``normal_stiffness`` [N/m] and
    ``stiffness_ratio`` (kt/kn) serve the linear law. ``density`` [kg/m^3] is needed only for
    particle materials. ``friction``, ``rolling_friction`` [-] and ``restitution`` [-] are
    mixed between two materials by the rule in :func:`warpdem.contact_params.mix` unless
    :meth:`Scene.set_pair` overrides them.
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
class Domain:
    """Axis-aligned box [lo, hi] [m]; ``periodic`` axes wrap particles and contacts."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    periodic: tuple[bool, bool, bool] = (False, False, False)


@dataclass
class Particles:
    """All spheres of a scene, in the order they were added (this order is the particle id)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) [m]
    velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) [m/s]
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) [rad/s]
    radius: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (N,) [m]
    material: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))  # (N,) index

    @property
    def count(self) -> int:
        return int(self.radius.shape[0])


class Scene:
    """A DEM scene: materials, spheres, planes, domain and physics options.

    Args:
        gravity: acceleration of gravity [m/s^2], 3-vector.
        contact: ``"hertz_mindlin"`` (Hertz normal, Mindlin no-slip tangential, Tsuji-type damping)
            or ``"linear"`` (spring-dashpot with stiffnesses from the materials).
        precision: ``"float32"`` (default) or ``"float64"`` for every device quantity.
        rolling: ``"none"`` or ``"constant_torque"`` (torque mu_r R* Fn opposing relative rolling).
        local_damping: Cundall local (non-viscous) damping coefficient in [0, 1); 0 is physical.
        clip_normal_force: clip the total normal force at zero (no attraction at the end of a
            damped contact). The physical default; it makes the effective restitution somewhat
            higher than the requested one for strong damping (see ``docs/physics.md``).
    """

    def __init__(
        self,
        gravity=(0.0, 0.0, -9.81),
        contact: str = "hertz_mindlin",
        precision: str = "float32",
        rolling: str = "none",
        local_damping: float = 0.0,
        clip_normal_force: bool = True,
    ):
        self.gravity = check_vector3("gravity", gravity, "m/s^2")
        self.contact = check_choice("contact", contact, CONTACT_LAWS)
        self.precision = check_choice("precision", precision, PRECISIONS)
        self.rolling = check_choice("rolling", rolling, ROLLING_MODELS)
        self.local_damping = check_range("local_damping", local_damping, 0.0, 1.0, "-", hi_open=True)
        self.clip_normal_force = bool(clip_normal_force)
        self.materials: dict[str, Material] = {}
        self.pairs: dict[tuple[str, str], PairOverride] = {}
        self.particles = Particles()
        self.planes: list[Plane] = []
        self.domain: Domain | None = None
        self.source_text: str | None = None  # the TOML text, when read from a file
        self.run_settings: dict = {}  # [run] table of a scene file (used by the CLI)
        self.output_settings: dict = {}  # [output] table of a scene file

    # ------------------------------------------------------------------ materials
    def add_material(
        self,
        name: str,
        density: float | None = None,
        young: float | None = None,
        poisson: float | None = None,
        friction: float = 0.5,
        restitution: float = 0.5,
        rolling_friction: float = 0.0,
        normal_stiffness: float | None = None,
        stiffness_ratio: float = 2.0 / 3.0,
    ) -> Material:
        """Add a material; see :class:`Material` for the meaning and unit of each field."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"material name = {name!r}: must be a non-empty string")
        if name in self.materials:
            raise ValueError(f"material name = {name!r}: already defined")
        f = f"material {name!r}"
        mat = Material(
            name=name,
            density=None if density is None else check_positive(f"{f} density", density, "kg/m^3"),
            young=None if young is None else check_positive(f"{f} young", young, "Pa"),
            poisson=None if poisson is None else check_range(f"{f} poisson", poisson, -1.0, 0.5, "-", True, True),
            friction=_check_friction(f"{f} friction", friction),
            restitution=check_range(f"{f} restitution", restitution, 0.0, 1.0, "-", lo_open=True),
            rolling_friction=_check_friction(f"{f} rolling_friction", rolling_friction),
            normal_stiffness=None
            if normal_stiffness is None
            else check_positive(f"{f} normal_stiffness", normal_stiffness, "N/m"),
            stiffness_ratio=check_positive(f"{f} stiffness_ratio", stiffness_ratio, "-"),
        )
        if not 0.66 <= mat.stiffness_ratio <= 1.0:
            warnings.warn(
                f"{f} stiffness_ratio = {mat.stiffness_ratio}: outside 0.66-1.0, the kt/kn range "
                "recommended for soils",
                stacklevel=2,
            )
        self.materials[name] = mat
        return mat

    def set_pair(
        self,
        material_a: str,
        material_b: str,
        friction: float | None = None,
        restitution: float | None = None,
        rolling_friction: float | None = None,
        normal_stiffness: float | None = None,
    ) -> None:
        """Override the mixed contact parameters between two materials (order does not matter)."""
        for m in (material_a, material_b):
            self._material_index(m, "set_pair material")
        f = f"pair ({material_a!r}, {material_b!r})"
        self.pairs[_pair_key(material_a, material_b)] = PairOverride(
            friction=None if friction is None else _check_friction(f"{f} friction", friction),
            restitution=None
            if restitution is None
            else check_range(f"{f} restitution", restitution, 0.0, 1.0, "-", lo_open=True),
            rolling_friction=None
            if rolling_friction is None
            else _check_friction(f"{f} rolling_friction", rolling_friction),
            normal_stiffness=None
            if normal_stiffness is None
            else check_positive(f"{f} normal_stiffness", normal_stiffness, "N/m"),
        )

    # ------------------------------------------------------------------ particles
    def add_spheres(self, positions, radii, material: str, velocities=None, angular_velocities=None) -> np.ndarray:
        """Add spheres; returns their particle ids.

        Args:
            positions: centres, shape (N, 3) [m].
            radii: one radius or shape (N,) [m].
            material: name of a material added before, with a density.
            velocities, angular_velocities: shape (N, 3) [m/s], [rad/s]; default zero.
        """
        mat_index = self._material_index(material, "add_spheres material")
        if self.materials[material].density is None:
            raise ValueError(f"material {material!r} density = None: particles need a density > 0 [kg/m^3]")
        pos = check_vectors("add_spheres positions", positions, None, "m")
        n = pos.shape[0]
        r = np.asarray(radii, dtype=np.float64)
        if r.ndim == 0:
            r = np.full(n, float(r))
        if r.shape != (n,):
            raise ValueError(f"add_spheres radii: expected a number or shape ({n},) [m], got shape {r.shape}")
        bad = ~(np.isfinite(r) & (r > 0))
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(f"add_spheres radii[{k}] = {r[k]}: must be a finite number > 0 [m]")
        vel = np.zeros((n, 3)) if velocities is None else check_vectors("add_spheres velocities", velocities, n, "m/s")
        ang = (
            np.zeros((n, 3))
            if angular_velocities is None
            else check_vectors("add_spheres angular_velocities", angular_velocities, n, "rad/s")
        )
        p = self.particles
        first = p.count
        p.position = np.concatenate([p.position, pos])
        p.velocity = np.concatenate([p.velocity, vel])
        p.angular_velocity = np.concatenate([p.angular_velocity, ang])
        p.radius = np.concatenate([p.radius, r])
        p.material = np.concatenate([p.material, np.full(n, mat_index, dtype=np.int32)])
        return np.arange(first, first + n)

    # ------------------------------------------------------------------ walls and domain
    def add_plane(self, point, normal, material: str, velocity=(0.0, 0.0, 0.0)) -> int:
        """Add a rigid plane through ``point`` [m]; particles stay on the side ``normal`` points to.

        ``velocity`` [m/s] moves the plane at a constant rate. Returns the wall index.
        """
        self._material_index(material, "add_plane material")
        n = np.asarray(check_vector3("add_plane normal", normal, "-"))
        length = float(np.linalg.norm(n))
        if length < 1e-12:
            raise ValueError(f"add_plane normal = {tuple(n)}: must be a non-zero vector")
        self.planes.append(
            Plane(
                point=check_vector3("add_plane point", point, "m"),
                normal=tuple(float(c) for c in n / length),
                material=material,
                velocity=check_vector3("add_plane velocity", velocity, "m/s"),
            )
        )
        return len(self.planes) - 1

    def add_box(self, lo, hi, material: str) -> list[int]:
        """Add the six inward-facing planes of the box [lo, hi] [m]; returns their wall indices
        in the order -x, +x, -y, +y, -z, +z."""
        lo_v, hi_v = _check_box("add_box", lo, hi)
        walls = []
        for axis in range(3):
            n = [0.0, 0.0, 0.0]
            n[axis] = 1.0
            walls.append(self.add_plane(lo_v, n, material))
            n[axis] = -1.0
            walls.append(self.add_plane(hi_v, n, material))
        return walls

    def set_domain(self, lo, hi, periodic=(False, False, False)) -> None:
        """Set the simulation box [lo, hi] [m]; ``periodic`` axes wrap around."""
        lo_v, hi_v = _check_box("set_domain", lo, hi)
        per = tuple(bool(p) for p in periodic)
        if len(per) != 3:
            raise ValueError(f"set_domain periodic = {periodic!r}: expected three booleans")
        self.domain = Domain(lo=lo_v, hi=hi_v, periodic=per)

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Checks that need the whole scene: materials complete for the law, particles inside."""
        if self.particles.count == 0:
            raise ValueError("scene has no particles: add some with add_spheres")
        used = set(self.particles.material.tolist()) | {self._material_index(w.material, "") for w in self.planes}
        names = list(self.materials)
        for k in sorted(used):
            m = self.materials[names[k]]
            if self.contact == "hertz_mindlin":
                for fld, unit in (("young", "Pa"), ("poisson", "-")):
                    if getattr(m, fld) is None:
                        raise ValueError(
                            f"material {m.name!r} {fld} = None: contact='hertz_mindlin' needs it [{unit}]"
                        )
            elif m.normal_stiffness is None:
                raise ValueError(f"material {m.name!r} normal_stiffness = None: contact='linear' needs it [N/m]")
        x = self.particles.position
        for w, plane in enumerate(self.planes):
            dist = (x - np.asarray(plane.point)) @ np.asarray(plane.normal)
            if (dist <= 0).any():
                k = int(np.argmin(dist))
                raise ValueError(
                    f"particle {k} at {x[k].tolist()} [m] lies outside wall {w} "
                    f"(point {plane.point}, normal {plane.normal}): {int((dist <= 0).sum())} particles "
                    "are on the wrong side; walls keep particles on the side their normal points to"
                )
        if self.domain is not None:
            lo, hi = np.asarray(self.domain.lo), np.asarray(self.domain.hi)
            out = ((x < lo) | (x > hi)).any(axis=1)
            if out.any():
                k = int(np.argmax(out))
                raise ValueError(
                    f"particle {k} at {x[k].tolist()} [m] lies outside the domain [{self.domain.lo}, "
                    f"{self.domain.hi}] [m] ({int(out.sum())} particles outside)"
                )

    def material_names(self) -> list[str]:
        return list(self.materials)

    def _material_index(self, name: str, field_name: str) -> int:
        if name not in self.materials:
            known = ", ".join(repr(m) for m in self.materials) or "none defined yet"
            raise ValueError(f"{field_name} = {name!r}: unknown material (known: {known})")
        return list(self.materials).index(name)

    # ------------------------------------------------------------------ TOML
    @classmethod
    def from_toml(cls, path) -> "Scene":
        """Read a scene file; the schema mirrors this API (``docs/scene.md``)."""
        from .scene_toml import scene_from_toml

        return scene_from_toml(path)

    def to_dict(self) -> dict:
        """The scene as plain data (the TOML schema; arrays as nested lists)."""
        from .scene_toml import scene_to_dict

        return scene_to_dict(self)

    def summary(self) -> str:
        p = self.particles
        return (
            f"{p.count} spheres (radius {p.radius.min():.4g}-{p.radius.max():.4g} m), "
            f"{len(self.planes)} planes, {len(self.materials)} materials, contact={self.contact}, "
            f"rolling={self.rolling}, precision={self.precision}"
        )


def _pair_key(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def _check_friction(field_name: str, value) -> float:
    return check_range(field_name, value, 0.0, math.inf, "-", hi_open=True)


def _check_box(where: str, lo, hi):
    lo_v = check_vector3(f"{where} lo", lo, "m")
    hi_v = check_vector3(f"{where} hi", hi, "m")
    if any(h <= l for l, h in zip(lo_v, hi_v)):
        raise ValueError(f"{where} lo = {lo_v}, hi = {hi_v}: need hi > lo on every axis [m]")
    return lo_v, hi_v


__all__ = ["Scene", "Material", "Plane", "Domain", "Particles"]
