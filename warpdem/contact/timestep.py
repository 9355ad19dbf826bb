"""The critical time step: where the leapfrog scheme stops being stable for a scene's contacts
(host, float64). The derivation is in docs/physics.md ("Time step"); in short:

Linearised about a packing at rest, the particles obey M x'' = -K x - C x' with K and C the
assembled contact stiffness and damping matrices. Leapfrog evaluates the dashpot with the
half-step velocity v_{n-1/2}; that scheme is stable exactly when

    M - (dt/2) C - (dt^2/4) K  is positive definite,

i.e. per mode of frequency w and damping ratio zeta: w dt < 2 (sqrt(1 + zeta^2) - zeta). Damping
that is proportional to stiffness (a dashpot c = D sqrt(k m*) on every contact) gives the fastest
modes the most damping, so the stable step of a damped packing is well below 2/w. For a particle
with Z contacts and an isotropic fabric the bound on the largest eigenvalue (Anderson-Morley: the
sum over a contact's two ends) gives two families of fastest modes:

- **rotation** (the tangential springs, all grains turning the same way, as meshed gears):
  K = (2/3) sum_c k_t,c (r_i^2/I_i + r_j^2/I_j), C the same with c_t; for equal spheres in FCC
  (Z = 12) w^2 = 40 k_t / m, 20x the w^2 of one normal contact;
- **translation** (neighbours moving in antiphase): K = (1/3) sum_c (k_n + 2 k_t)(1/m_i + 1/m_j),
  C the same with c_n, c_t.

``critical_time_step`` is the smallest stable step of these over every material pair, with
``DENSE_COORDINATION`` = 12 contacts around the lightest particle of each material (at most
``WALL_CONTACTS`` = 3 of them on walls, a box corner), Hertz stiffnesses at the reference overlap
(the run's overlap warning limit, default 5 % of the smaller particle size): a dense packing that
the run does not warn about is stable. For FCC the bound is the exact largest eigenvalue (Bloch
analysis, tests/test_timestep.py). ``single_contact`` is the limit for one isolated contact, past
which even a collision of two particles is unstable.

Rolling resistance (constant torque) adds no stiffness; its low-speed limiter is a damper on the
relative rotation sized so that 12 contacts together can at most stop a rotation in a step
(``laws.ROLLING_STOP_SHARE``), which keeps it stable on its own; it acts on the difference of two
grains' rotations, the tangential springs' fastest mode on their sum, so it does not lower the
limit (FCC: exactly none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from warpdem.contact.law import law_of
from warpdem.contact.params import PAIR_DAMPING, PAIR_FRICTION, pair_table
from warpdem.errors import check_positive, check_range
from warpdem.scene.bodies import particle_masses, particle_sizes, principal_inertia
from warpdem.scene.scene import Scene

RAYLEIGH_COEFFS = (0.1631, 0.8766)  # dt_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766)
DENSE_COORDINATION = 12  # contacts of a particle in the densest monodisperse packings (FCC, HCP)
WALL_CONTACTS = 3  # of those at most on walls (a box corner)
REFERENCE_OVERLAP = 0.05  # overlap / smaller particle size the Hertz stiffness is taken at (the overlap warning)
DEFAULT_DT_FACTOR = 0.8  # default dt = 0.8 x the dense-packing limit (fabric anisotropy, Hertz non-linearity) ...
WALL_IMPACT_SHARE = 0.2  # a specimen wall's default top speed: its impact overlaps a fifth of the overlap warning
RESOLUTION_FACTOR = 0.2  # ... at most 0.2 x the Rayleigh time (linear: 0.2 / w of the stiffest contact)


def leapfrog_limit(stiffness: float, damping: float) -> float:
    """Largest stable leapfrog step [s] of a mode with mass-normalised stiffness w^2 [1/s^2] and
    damping 2 zeta w [1/s] (dashpot on the half-step velocity): the root of
    (dt/2) C + (dt^2/4) K = 1, i.e. 2 (sqrt(1 + zeta^2) - zeta) / w."""
    if stiffness <= 0.0:
        return math.inf
    return 2.0 * (math.sqrt(stiffness + 0.25 * damping * damping) - 0.5 * damping) / stiffness


@dataclass(frozen=True)
class ModeLimit:
    """One mode family's stable step for one set of contacts around a particle."""

    mode: str  # "rotation", "translation", "tangential (one contact)", "normal (one contact)"
    contacts: str  # which contacts, e.g. "12 x sand-sand" or "9 x sand-sand + 3 x sand-steel"
    omega: float  # undamped angular frequency [rad/s]
    damping_ratio: float  # zeta of the mode [-]
    dt: float  # largest stable step [s]


@dataclass
class TimeStepLimits:
    """What bounds a scene's time step (SI units)."""

    critical: float  # the dense-packing limit [s]: the smallest dt of ``modes``
    single_contact: float  # one isolated contact's limit [s]
    resolution: float  # the step that resolves a collision in ~10+ steps [s]: RESOLUTION_FACTOR x Rayleigh (linear: / w)
    rayleigh: float | None  # Hertz-Mindlin: the Rayleigh time of the smallest particle [s] (for reference)
    overlap_ratio: float  # the reference overlap of the Hertz stiffnesses [-]
    modes: list = field(default_factory=list)  # ModeLimit of every contact set, smallest dt first

    @property
    def default(self) -> float:
        """The default step [s]: DEFAULT_DT_FACTOR x ``critical``, at most ``resolution``."""
        return min(DEFAULT_DT_FACTOR * self.critical, self.resolution)

    def time_step(self, dt: float | None = None, dt_factor: float | None = None) -> float:
        """The step a run takes [s]: ``dt`` if given, else ``dt_factor`` x ``critical``, else
        :attr:`default`; refused above the limit of one contact."""

        if dt is None:
            if not (math.isfinite(self.critical) and self.critical > 0.0):
                raise ValueError(f"the materials give no finite time step (critical dt = {self.critical!r} s): a "
                                 "density, young or normal_stiffness far outside physical values (over- or "
                                 "underflow); check the [materials] tables")
            dt = self.default if dt_factor is None else (
                check_range("dt_factor", dt_factor, 0.0, 1.0, "-", lo_open=True) * self.critical)
        dt = check_positive("dt", dt, "s")
        if dt > self.single_contact:
            raise ValueError(
                f"dt = {dt:.6g} s: above the stable step of a single contact of this scene, {self.single_contact:.6g} s "
                f"(allowed (0, {self.single_contact:.6g}] s; a dense packing needs at most dt_critical = "
                f"{self.critical:.6g} s)")
        return dt

    @property
    def binding(self) -> ModeLimit:
        """The mode that sets ``critical``."""
        return self.modes[0]

    def describe(self) -> str:
        """One line: the binding mode, its frequency and damping."""
        m = self.binding
        return (f"{m.mode} mode of {m.contacts} contacts (w = {m.omega:.4g} rad/s, damping ratio "
                f"{m.damping_ratio:.3g})")


@dataclass(frozen=True)
class _Body:
    """The lightest particle of one material (and kind): what its contacts' modes need."""

    material: int
    count: int  # particles of this material and kind
    mass: float  # [kg]
    radius: float  # bounding radius [m] (the lever arm of contact forces)
    size: float  # radius, or a superquadric's smallest half-axis [m]
    inverse_translation: float  # 1/m, plus r^2/I_min for a superquadric (its normal force has a lever arm) [1/kg]
    inverse_rotation: float  # r^2 / I_min [1/kg]
    inverse_mass: float  # 1/m [1/kg]


def _bodies(scene: Scene) -> list[_Body]:
    p = scene.particles
    mass, size = particle_masses(scene), particle_sizes(scene)
    inertia = principal_inertia(scene).min(axis=1)
    bodies = []
    for k in sorted(set(p.material.tolist())):
        for superquadric in (False, True):
            rows = np.flatnonzero((p.material == k) & (p.is_superquadric == superquadric))
            if len(rows) == 0:
                continue
            j = rows[np.argmin(mass[rows])]
            rotation = float(p.radius[j] ** 2 / inertia[j])
            translation = 1.0 / float(mass[j]) + (rotation if superquadric else 0.0)
            bodies.append(_Body(int(k), len(rows), float(mass[j]), float(p.radius[j]), float(size[j]), translation, rotation,
                                1.0 / float(mass[j])))
    return bodies


def _contact(scene: Scene, row, a: _Body, b: _Body | None, overlap_ratio: float):
    """(k_n, k_t, c_n, c_t) [N/m, N s/m] of a contact of a with b (None: a wall) at the reference
    overlap; k_t = c_t = 0 without friction (no tangential spring)."""
    m_eff = a.mass if b is None else a.mass * b.mass / (a.mass + b.mass)
    r_eff = a.radius if b is None else a.radius * b.radius / (a.radius + b.radius)
    delta = overlap_ratio * (a.size if b is None else min(a.size, b.size))
    kn, kt = law_of(scene.contact).stiffness_at(row, r_eff, delta)
    if row[PAIR_FRICTION] <= 0.0:
        kt = 0.0
    damping = float(row[PAIR_DAMPING])
    kn, kt = float(kn), float(kt)
    return kn, kt, damping * math.sqrt(kn * m_eff), damping * math.sqrt(kt * m_eff)


def _inverse_masses(a: _Body, b: _Body | None) -> tuple[float, float, float]:
    """(translation, rotation, plain 1/m) inverse masses of a contact [1/kg]: both ends' (a
    wall's are zero)."""
    if b is None:
        return a.inverse_translation, a.inverse_rotation, a.inverse_mass
    return (a.inverse_translation + b.inverse_translation, a.inverse_rotation + b.inverse_rotation,
            a.inverse_mass + b.inverse_mass)


def _mode(name: str, label: str, stiffness: float, damping: float) -> ModeLimit:
    omega = math.sqrt(stiffness) if stiffness > 0 else 0.0
    zeta = damping / (2.0 * omega) if omega > 0 else 0.0
    return ModeLimit(name, label, omega, zeta, leapfrog_limit(stiffness, damping))


def _dense_modes(label: str, contacts: list) -> list[ModeLimit]:
    """The rotation and translation modes of a particle whose contacts are ``contacts``, a list of
    (count, (k_n, k_t, c_n, c_t), (translation, rotation) inverse masses), isotropic fabric."""
    rot_k = sum(z * 2.0 / 3.0 * kt * inv_r for z, (kn, kt, cn, ct), (inv_t, inv_r, inv_m) in contacts)
    rot_c = sum(z * 2.0 / 3.0 * ct * inv_r for z, (kn, kt, cn, ct), (inv_t, inv_r, inv_m) in contacts)
    tr_k = sum(z / 3.0 * (kn + 2.0 * kt) * inv_t for z, (kn, kt, cn, ct), (inv_t, inv_r, inv_m) in contacts)
    tr_c = sum(z / 3.0 * (cn + 2.0 * ct) * inv_t for z, (kn, kt, cn, ct), (inv_t, inv_r, inv_m) in contacts)
    return [_mode("rotation", label, rot_k, rot_c), _mode("translation", label, tr_k, tr_c)]


def time_step_limits(scene: Scene, overlap_ratio: float = REFERENCE_OVERLAP, table: np.ndarray | None = None,
                     coordination: int = DENSE_COORDINATION) -> TimeStepLimits:
    """The scene's time-step limits (see the module docstring); ``table``: a pair table to use
    instead of the scene's (e.g. with another restitution, for advice)."""
    table = pair_table(scene) if table is None else table
    names = scene.material_names()
    bodies = _bodies(scene)
    walls = sorted({names.index(w.material) for w in [*scene.planes, *scene.meshes]})
    dense, single = [], []
    for a in bodies:
        # particles a can touch: another one of its material needs two of them (or a periodic image)
        partners = [b for b in bodies if b is not a or a.count > 1]
        if not partners and not walls:  # a lone particle: only a periodic image of itself can touch it
            partners = [a]
        wall_contacts = [(names[w], _contact(scene, table[a.material, w], a, None, overlap_ratio),
                          _inverse_masses(a, None)) for w in walls]
        for b in partners:
            label = f"{names[a.material]}-{names[b.material]}"
            pair = (_contact(scene, table[a.material, b.material], a, b, overlap_ratio), _inverse_masses(a, b))
            dense += _dense_modes(f"{coordination} x {label}", [(coordination, *pair)])
            for wall_name, *wall in wall_contacts:
                dense += _dense_modes(f"{coordination - WALL_CONTACTS} x {label} + {WALL_CONTACTS} x "
                                      f"{names[a.material]}-{wall_name}",
                                      [(coordination - WALL_CONTACTS, *pair), (WALL_CONTACTS, *wall)])
            single += _single_modes(label, *pair)
        for wall_name, *wall in wall_contacts:
            single += _single_modes(f"{names[a.material]}-{wall_name}", *wall)
            if not partners:  # a lone particle in a corner
                dense += _dense_modes(f"{WALL_CONTACTS} x {names[a.material]}-{wall_name}", [(WALL_CONTACTS, *wall)])
    dense.sort(key=lambda m: m.dt)
    rayleigh = rayleigh_time_step(scene)
    # Hertz: a fraction of the Rayleigh time; linear: of the period / 2 pi of the stiffest contact
    resolution = RESOLUTION_FACTOR * (rayleigh if rayleigh is not None else 1.0 / max(m.omega for m in single))
    return TimeStepLimits(critical=dense[0].dt, single_contact=min(m.dt for m in single), resolution=resolution,
                          rayleigh=rayleigh, overlap_ratio=overlap_ratio, modes=dense)


def _single_modes(label: str, constants, inverse) -> list[ModeLimit]:
    """One isolated contact: its normal mode (a superquadric's normal force turns it too) and its
    tangential mode (translation and rotation of both ends together)."""
    (kn, kt, cn, ct), (inv_t, inv_r, inv_m) = constants, inverse
    return [_mode("normal (one contact)", label, kn * inv_t, cn * inv_t),
            _mode("tangential (one contact)", label, kt * (inv_m + inv_r), ct * (inv_m + inv_r))]


def critical_time_step(scene: Scene, overlap_ratio: float = REFERENCE_OVERLAP) -> float:
    """The dense-packing limit of :func:`time_step_limits` [s]."""
    return time_step_limits(scene, overlap_ratio).critical


def wall_speed_limit(scene: Scene, overlap_ratio: float = REFERENCE_OVERLAP) -> float:
    """The approach speed [m/s] at which a specimen wall striking the lightest particle of each
    material at rest overlaps it by ``WALL_IMPACT_SHARE`` of ``overlap_ratio`` (x its size); in a
    deformable cell (no walls) two particles closing at that speed do. An undamped impact, Hertz
    delta = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), linear delta = v sqrt(m*/k), inverted for v; the
    smallest over the materials. The servo's default top speed: fast enough to close a loose
    cloud, slow enough that its impacts stay well inside the overlap warning (the struck grain
    then meets others at up to twice that speed)."""
    names = scene.material_names()
    table = pair_table(scene)
    walls = scene.specimen_walls if scene.specimen_walls is not None else range(len(scene.planes))
    wall_materials = sorted({names.index(scene.planes[w].material) for w in walls})
    bodies = _bodies(scene)
    speed = math.inf
    for a in bodies:
        delta = WALL_IMPACT_SHARE * overlap_ratio * a.size
        struck = [(table[a.material, w], a.mass, a.radius) for w in wall_materials] or [
            (table[a.material, b.material], a.mass * b.mass / (a.mass + b.mass), a.radius * b.radius / (a.radius + b.radius))
            for b in bodies]
        for row, m_eff, r_eff in struck:
            speed = min(speed, law_of(scene.contact).impact_speed_for(row, m_eff, r_eff, delta))
    return speed


def rayleigh_time_step(scene: Scene) -> float | None:
    """Hertz-Mindlin: the Rayleigh time pi R sqrt(rho/G) / (0.1631 nu + 0.8766) of the smallest
    particle of each material [s] (R: radius, or a superquadric's smallest half-axis); None for
    the linear law. The usual reference of DEM codes (which take 0.1-0.4 of it); a wave-speed
    estimate, not the stability limit of a damped packing."""
    if not law_of(scene.contact).rayleigh_time:
        return None

    p = scene.particles
    mats = list(scene.materials.values())
    size = particle_sizes(scene)
    dt = math.inf
    for k in sorted(set(p.material.tolist())):
        m = mats[k]
        r_min = float(size[p.material == k].min())
        shear = m.young / (2.0 * (1.0 + m.poisson))
        dt = min(dt, math.pi * r_min * math.sqrt(m.density / shear) / (RAYLEIGH_COEFFS[0] * m.poisson + RAYLEIGH_COEFFS[1]))
    return dt
