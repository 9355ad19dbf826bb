"""The numerical-safety report: what a scene's time step, speeds, stiffness and precision imply
before it runs (host, float64), and the checks repeated during a run.

``safety_report(sim)`` estimates, from the scene alone:

- dt against the critical step ``sim.dt_critical``, the stable step of a dense packing of the
  scene's particles (:mod:`warpdem.timestep`; above it a packing at rest spins itself up), and
  against the duration of the fastest collision the scene can produce: Hertz t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5),
  linear t_c = pi sqrt(m*/k); fewer than ``MIN_STEPS_PER_CONTACT`` steps per contact resolve a
  collision badly (energy errors of several percent);
- the largest overlap of such a collision: Hertz delta = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
  linear delta = v sqrt(m*/k), over the smaller radius;
- the impact speed it assumes: twice the fastest particle plus the fastest wall, or (dry scenes)
  the free fall of the highest particle onto the highest floor below all particles (an upward
  plane, a mesh's lowest point or the domain's bottom), whichever is larger (v = sqrt(2 g H));
- the float32 position resolution at the largest coordinate against the overlap of a particle
  resting under its own weight on a wall (a resting contact resolved to fewer than 30 steps of
  the last place is off by more than 10 %) and against the smallest radius;
- the neighbour list's capacity and use;
- with mesh walls, the distance the fastest particle moves in a step against half the smallest
  radius (a mesh is a surface: a particle that steps across a triangle passes through it);
- with the normal force clipped at zero (the default), the restitution each material pair really
  gives (:func:`effective_restitution`: the clipped dashpot cannot pull at the end of a contact,
  so strong damping restitutes more than requested, never less than ~0.137), and the value to
  request instead, with the time step that value needs (its stronger damping lowers the stable
  step of a dense packing): the report never advises a setting that is unstable at its dt.

Each finding beyond its limit becomes a line with the remedy, and :func:`warn_findings` issues
them as :class:`NumericalSafetyWarning`. During a run :class:`EnergyWatch` warns when a closed scene
gains kinetic plus gravitational energy (an instability).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from warpdem.contact.law import law_of
from warpdem.contact.params import PAIR_DAMPING, PAIR_RESTITUTION, PAIR_STIFFNESS_NORMAL, damping_ratio, pair_table
from warpdem.contact.timestep import time_step_limits
from warpdem.errors import NumericalSafetyWarning
from warpdem.scene.bodies import particle_masses, particle_sizes

MIN_STEPS_PER_CONTACT = 10  # a collision resolved in fewer steps loses or gains energy by %
OVERLAP_LIMIT = 0.05  # of the smaller radius: the usual DEM bound for a "small overlap"
# a resting overlap spanning fewer float32 spacings may be off by > 10 % (measured: errors of 0.7
# to 2.7 spacings; examples/studies/precision.py, tests/test_safety.py, docs/accuracy.md)
RESOLUTION_STEPS = 30
RADIUS_RESOLUTION = 1.0e-4  # ... and the smallest radius at least 1e4 of them
FLOAT32_EPS = float(np.finfo(np.float32).eps)
# a clipped restitution above the requested one by more than max(0.02, 15 %) is a finding
# (the default e = 0.5 gives 0.550: +10 %, reported in the report's table, not warned)
RESTITUTION_TOLERANCE = (0.02, 0.15)


def effective_restitution(law: str, restitution: float, clip: bool = True, steps: int = 8000) -> float:
    """The restitution an impact really gives for the requested ``restitution`` [-]: the
    dimensionless contact (m* = 1, stiffness 1; Hertz F = x^1.5 + c sqrt(1.5 sqrt x) x', linear
    F = x + c x', with the damping of contact_params) integrated through one collision. Both laws
    are speed independent, so one integration serves every impact. Unclipped it returns the
    request (to the integration's 1e-4); clipped, more where damping is strong."""
    beta = damping_ratio(restitution)
    contact_law = law_of(law)
    c = contact_law.damping_factor * beta
    dt = contact_law.restitution_time_span / steps
    x, v = 0.0, 1.0
    for _ in range(4 * steps):
        f = contact_law.restitution_force(x, v, c)
        if clip and f <= 0.0 and v < 0.0:
            return -v  # released: it leaves at its present speed
        v -= max(f, 0.0) * dt if clip else f * dt
        x += v * dt
        if x <= 0.0:
            return -v
    return float("nan")


def restitution_to_request(law: str, target: float) -> float | None:
    """The restitution to request so that the clipped law gives ``target`` (None below its floor)."""
    if effective_restitution(law, 1e-9) > target:
        return None
    lo, hi = 1e-9, target
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if effective_restitution(law, mid) > target:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@dataclass
class SafetyReport:
    """The figures of :func:`safety_report` (SI units) and the findings, one line each."""

    dt: float
    dt_critical: float
    impact_speed: float  # the speed the collision estimates assume [m/s]
    contact_duration: float  # of a collision at that speed [s]
    expected_overlap_ratio: float  # its largest overlap / the smaller radius
    resting_overlap: float  # of the smallest particle on a wall under gravity [m] (0 without gravity)
    position_resolution: float  # float32 (or float64) spacing at the largest coordinate [m]
    neighbor_capacity: int
    neighbor_max: int
    precision: str
    critical_mode: str = ""  # the mode that sets dt_critical (TimeStepLimits.describe)
    dt_rayleigh: float | None = None  # Hertz-Mindlin: the Rayleigh time, for reference [s]
    findings: list = field(default_factory=list)
    restitution: list = field(default_factory=list)  # (material, material, requested, effective) with clipping

    @property
    def steps_per_contact(self) -> float:
        return self.contact_duration / self.dt

    def __str__(self) -> str:
        lines = [
            "numerical safety",
            f"  dt                  {self.dt:.4e} s = {self.dt / self.dt_critical:.3f} x critical "
            f"({self.dt_critical:.4e} s: the {self.critical_mode})"
            + (f"; {self.dt / self.dt_rayleigh:.3f} x Rayleigh" if self.dt_rayleigh else ""),
            f"  fastest collision   {self.impact_speed:.3g} m/s: lasts {self.contact_duration:.3e} s = "
            f"{self.steps_per_contact:.1f} steps, overlap up to {self.expected_overlap_ratio:.3g} of the radius",
            f"  {self.precision} positions  resolved to {self.position_resolution:.3e} m"
            + (f" ({self.resting_overlap / self.position_resolution:.3g} steps of a resting overlap "
               f"{self.resting_overlap:.3e} m)" if self.resting_overlap > 0 else ""),
            f"  neighbour list      {self.neighbor_max} of {self.neighbor_capacity} entries per particle used "
            "(grows by itself)",
        ]
        lines += [f"  restitution {a}-{b}   {e:g} requested, {e_eff:.3f} with the force clipped at zero"
                  for a, b, e, e_eff in self.restitution]
        lines += [f"  WARNING: {f}" for f in self.findings] or ["  no findings"]
        return "\n".join(lines)


def _pair_constants(sim):
    """Per used material: (density, mass of its smallest particle, its radius) and the pair table."""
    scene = sim.scene
    p = scene.particles

    mass, size = particle_masses(scene), particle_sizes(scene)
    used = sorted(set(p.material.tolist()))
    smallest = {}
    for k in used:
        rows = np.flatnonzero(p.material == k)
        j = rows[np.argmin(size[rows])]
        smallest[k] = (float(mass[j]), float(size[j]))
    return smallest, pair_table(scene)


def _collision(law: str, stiffness: float, m_eff: float, r_eff: float, v: float) -> tuple[float, float]:
    """(duration [s], largest overlap [m]) of an undamped collision at approach speed v."""
    if v <= 0:
        return math.inf, 0.0
    return law_of(law).collision(stiffness, m_eff, r_eff, v)


def _resting_overlap(law: str, stiffness: float, mass: float, radius: float, g: float) -> float:
    """Overlap of a particle resting on a wall under its weight m g [m]."""
    if g <= 0:
        return 0.0
    return law_of(law).overlap_under(mass * g, stiffness, radius)


def impact_speed(sim) -> float:
    """The approach speed the estimates assume [m/s] (see the module docstring)."""
    scene = sim.scene
    speeds = np.linalg.norm(sim.velocities(), axis=1)
    walls = [np.linalg.norm(w.velocity) for w in scene.planes] + [m.surface_speed for m in scene.meshes]
    g = np.asarray(scene.gravity, float)
    g_norm = float(np.linalg.norm(g))
    fall = 0.0
    if g_norm > 0 and scene.fluid is None:  # in a fluid the particles settle at their terminal speed
        up = -g / g_norm
        heights = sim.positions() @ up
        floors = [float(np.dot(w.point, up)) for w in scene.planes if np.dot(w.normal, up) > 0.5]
        floors += [float((m.vertices @ up).min()) for m in scene.meshes]
        if scene.domain is not None:
            floors.append(float(np.minimum(np.asarray(scene.domain.lo) @ up, np.asarray(scene.domain.hi) @ up)))
        below = [f for f in floors if f <= heights.min() + 1e-12]
        bottom = max(below) if below else float(heights.min())  # the highest floor below every particle
        fall = math.sqrt(2.0 * g_norm * max(float(heights.max()) - bottom, 0.0))
    return max(2.0 * float(speeds.max(initial=0.0)) + max(walls, default=0.0), fall)


def safety_report(sim) -> SafetyReport:
    """The report for a simulation as it stands (see the module docstring)."""
    scene = sim.scene
    law = scene.contact
    smallest, table = _pair_constants(sim)
    v = impact_speed(sim)
    g = float(np.linalg.norm(scene.gravity))
    duration, ratio, resting = math.inf, 0.0, 0.0
    for a, (mass_a, r_a) in smallest.items():
        # the pair of the two smallest particles of materials a and b, and a on a wall of each material
        partners = [(b, smallest[b][0], smallest[b][1]) for b in smallest]
        partners += [(w, math.inf, math.inf) for w in {scene.material_names().index(p.material)
                                                         for p in [*scene.planes, *scene.meshes]}]
        for b, mass_b, r_b in partners:
            stiffness = float(table[a, b, PAIR_STIFFNESS_NORMAL])
            if stiffness <= 0:
                continue
            m_eff = mass_a if math.isinf(mass_b) else mass_a * mass_b / (mass_a + mass_b)
            r_eff = r_a if math.isinf(r_b) else r_a * r_b / (r_a + r_b)
            t_c, overlap = _collision(law, stiffness, m_eff, r_eff, v)
            duration = min(duration, t_c)
            ratio = max(ratio, overlap / min(r_a, r_b))
            if math.isinf(mass_b):
                rest = _resting_overlap(law, stiffness, mass_a, r_a, g)
                resting = rest if resting == 0.0 else min(resting, rest)
    x = float((np.abs(sim.positions()) + sim.scene.particles.radius[:, None]).max(initial=0.0))  # where contacts are
    eps = FLOAT32_EPS if scene.precision == "float32" else float(np.finfo(np.float64).eps)
    resolution = x * eps if x > 0 else eps
    nl = sim.solver.neighbors
    report = SafetyReport(
        dt=sim.dt, dt_critical=sim.dt_critical, impact_speed=v, contact_duration=duration,
        expected_overlap_ratio=ratio, resting_overlap=resting, position_resolution=resolution,
        neighbor_capacity=nl.capacity, neighbor_max=int(nl.count.numpy().max(initial=0)),
        precision=scene.precision, critical_mode=sim.time_step_limits.describe(), dt_rayleigh=sim.dt_rayleigh,
    )
    if sim.dt > sim.dt_critical * (1.0 + 1e-12):
        report.findings.append(
            f"dt = {sim.dt:.4e} s is above the stable step of a dense packing, {sim.dt_critical:.4e} s (the "
            f"{sim.time_step_limits.describe()}, overlaps up to {sim.overlap_warning:g} of the radius): grains at "
            f"rest in a packing would spin themselves up; lower dt to {sim.time_step_limits.default:.4e} s "
            "(the default), or keep it only for a dilute flow (one or two contacts a particle)")
    if duration / sim.dt < MIN_STEPS_PER_CONTACT:
        largest = duration / MIN_STEPS_PER_CONTACT
        report.findings.append(
            f"a collision at {v:.3g} m/s lasts {duration:.3e} s = {duration / sim.dt:.1f} steps (fewer than "
            f"{MIN_STEPS_PER_CONTACT}): lower dt to {largest:.3e} s (dt_factor {largest / sim.dt_critical:.3g}), "
            "or stiffen less")
    r_min = float(sim.scene.particles.radius.min())
    # against a mesh: the fastest particle plus the fastest mesh surface, or the dry free fall
    crossing = max(v / 2.0, float(np.linalg.norm(sim.velocities(), axis=1).max(initial=0.0))
                   + max((m.surface_speed for m in scene.meshes), default=0.0))
    if scene.meshes and crossing * sim.dt > 0.5 * r_min:
        report.findings.append(
            f"at {crossing:.3g} m/s a particle moves {crossing * sim.dt:.3g} m per step relative to a mesh, more than "
            f"half the smallest radius ({r_min:.3g} m): it can pass through a mesh wall's triangles (a mesh is a "
            f"surface, not a half-space like a plane); lower dt to {0.5 * r_min / crossing:.3e} s or the speeds")
    if ratio > OVERLAP_LIMIT:
        report.findings.append(
            f"a collision at {v:.3g} m/s would overlap {ratio:.3g} of the radius (limit {OVERLAP_LIMIT}): use a "
            "stiffer material (the overlap scales as E^-0.4 for Hertz), lower the speeds, or accept larger overlaps")
    if scene.precision == "float32":
        if resting > 0 and resolution * RESOLUTION_STEPS > resting:
            report.findings.append(
                f"float32 resolves positions to {resolution:.3e} m at |x| = {x:.3g} m, only "
                f"{resting / resolution:.3g} steps of the overlap of a particle resting under its own weight "
                f"({resting:.3e} m): contacts that lightly loaded are off by up to a few steps (measured 0.7-2.7); use "
                "precision='float64' or a smaller domain (coordinates nearer the origin)")
        r_min = float(sim.scene.particles.radius.min())
        if resolution > RADIUS_RESOLUTION * r_min:
            report.findings.append(
                f"float32 resolves positions to {resolution:.3e} m at |x| = {x:.3g} m, {resolution / r_min:.2e} of "
                "the smallest radius: use precision='float64' or a smaller domain")
    if scene.clip_normal_force:
        names = scene.material_names()
        walls = {names.index(w.material) for w in [*scene.planes, *scene.meshes]}
        seen = set()
        for a in smallest:
            for b in sorted(set(smallest) | walls):
                e = float(table[a, b, PAIR_RESTITUTION])
                if (law, e) in seen or not 0.0 < e < 1.0:
                    continue
                seen.add((law, e))
                e_eff = effective_restitution(law, e)
                report.restitution.append((names[a], names[b], e, e_eff))
                if e_eff - e > max(RESTITUTION_TOLERANCE[0], RESTITUTION_TOLERANCE[1] * e):
                    ask = restitution_to_request(law, e)
                    remedy = (f"request restitution = {ask:.4g} for {e:g}{_step_for_restitution(sim, table, e, ask)}"
                              if ask is not None else
                              f"the clipped law cannot restitute less than {effective_restitution(law, 1e-9):.3f}")
                    report.findings.append(
                        f"materials {names[a]!r}-{names[b]!r}: restitution {e:g} restitutes {e_eff:.3f} with the normal "
                        f"force clipped at zero (the dashpot cannot pull): {remedy}, or Scene(clip_normal_force=False) "
                        "(exact e, a slight attraction at the end of a contact)")
    return report


def _step_for_restitution(sim, table: np.ndarray, restitution: float, ask: float) -> str:
    """What the advice to request ``ask`` instead of ``restitution`` must add about the time step:
    the stronger damping lowers the stable step of a dense packing (nothing if dt stays below it)."""
    rows = np.isclose(table[..., PAIR_RESTITUTION], restitution, rtol=0.0, atol=1e-15)
    changed = table.copy()
    changed[rows, PAIR_DAMPING] *= damping_ratio(ask) / damping_ratio(restitution)
    changed[rows, PAIR_RESTITUTION] = ask
    limits = time_step_limits(sim.scene, sim.overlap_warning, table=changed)
    if sim.dt <= limits.critical:
        return ""
    return (f" with dt <= {limits.critical:.4e} s (its stronger damping lowers the stable step of a dense packing "
            f"from {sim.dt_critical:.4e} s: the present dt = {sim.dt:.4e} s would be unstable; the default step "
            f"follows by itself: {limits.default:.4e} s)")


def warn_findings(report: SafetyReport, stacklevel: int = 3) -> None:
    """Each finding of ``report`` as a NumericalSafetyWarning."""
    for finding in report.findings:
        warnings.warn(finding, NumericalSafetyWarning, stacklevel=stacklevel)


class EnergyWatch:
    """Warns once when a scene without energy sources (no moving or servo walls, no moving meshes,
    no fluid, no radius growth) gains mechanical energy: kinetic plus gravitational (-m g.x)
    above its start by more than ``factor`` times the larger of the starting kinetic energy and
    the work of gravity over one mean diameter. The elastic energy of the contacts is left out: a
    dissipative closed scene can only lose what is counted, plus what its initial overlaps held.
    Energy from nowhere is an instability (a time step too large for the stiffness, a contact law
    outside its range). Off where gravity has a component along a periodic axis (the wrapped
    height has no potential)."""

    def __init__(self, sim, factor: float = 1.0):
        scene = sim.scene
        g = np.asarray(scene.gravity, float)
        sources = (any(any(w.velocity) for w in scene.planes) or any(m.moving for m in scene.meshes)
                   or scene.fluid is not None or sim.specimen is not None
                   or any(p and g[a] != 0.0 for a, p in enumerate(sim.model.periodic)))
        self.enabled = not sources
        self.factor = factor
        self.warned = False
        if self.enabled:
            self.gravity = g
            self.masses = sim.masses()
            kinetic = sim.kinetic_energy()
            self.start = kinetic + self.potential(sim.positions())
            diameter = 2.0 * float(np.mean(sim.scene.particles.radius))
            self.scale = max(kinetic, float(self.masses.sum()) * float(np.linalg.norm(g)) * diameter, 1e-300)

    def potential(self, positions: np.ndarray) -> float:
        """-sum m g.x [J] of particle positions (N, 3) [m] in scene order."""
        return -float(self.masses @ (positions @ self.gravity))

    def disable(self) -> None:
        """An energy source was switched on (e.g. radii grown in place)."""
        self.enabled = False

    def check(self, sim, kinetic_energy: float, positions: np.ndarray) -> None:
        if not self.enabled or self.warned:
            return
        gain = kinetic_energy + self.potential(positions) - self.start
        if not gain > self.factor * self.scale and np.isfinite(gain):
            return
        self.warned = True
        warnings.warn(
            f"step {sim.step_count} (t = {sim.time:.6g} s): the scene gained {gain:.4e} J of kinetic plus potential "
            f"energy without a source (more than {self.factor:g} x {self.scale:.4e} J): an instability; lower "
            "dt_factor, check the stiffness and the initial overlaps",
            NumericalSafetyWarning, stacklevel=4)
