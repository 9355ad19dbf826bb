"""Element-test procedures on a specimen box, one call each (quasi-static, compression positive).

- :func:`run_to_equilibrium`: run until the packing is at rest (unbalanced force ratio, the
  load-bearing particles' translational energy and the rotation their contacts resist, against
  thresholds; rattlers reported apart); reports what it reached and what held it back.
- :func:`isotropic_compression`: servo all three axes to p0, then to equilibrium.
- :func:`radius_expansion`: grow the spheres in place to a porosity or a mean stress.
- :func:`shear`: drained triaxial compression (axial strain rate > 0) or extension (< 0) at
  constant lateral stress sigma_3, or constant-volume shear (the undrained-equivalent test), to a
  given axial strain, recording :func:`specimen_state` along the way.

The inertial number I = eps_dot d50 sqrt(rho / p) is recorded; above 1e-3 the test is no longer
quasi-static (inertia shows in the stress) and a warning says so, with the rate that would do.
"""

from __future__ import annotations

import time as _time
import warnings
from dataclasses import dataclass

import numpy as np

from warpdem import analysis, readouts
from warpdem.contact.law import law_of
from warpdem.contact.params import PAIR_STIFFNESS_NORMAL, pair_table
from warpdem.errors import NumericalSafetyWarning, check_positive

AXES = "xyz"
QUASI_STATIC_INERTIAL_NUMBER = 1e-3
KINETIC_RATIO = 1e-5  # equilibrium: the skeleton's kinetic energy (each of translation, rotation) / elastic energy
MAX_STEPS = 1_000_000  # run_to_equilibrium's default step budget


@dataclass
class EquilibriumReport:
    """Where a run-to-equilibrium stopped, and what held it back.

    The kinetic ratios are over the elastic energy of the contacts: ``translational_ratio`` the
    load-bearing particles' translational kinetic energy, ``rotational_ratio`` the kinetic energy
    of the rotations the contacts resist: sum_c 1/2 m*_c |s_c|^2 over the frictional contacts
    (those carrying a tangential force), s_c the tangential slip rate their rotations give at the
    contact point. A grain spinning freely (about the line through its two contacts, or against a
    frictionless wall: no model resists it) is reported in ``max_spin`` but does not hold the
    packing's equilibrium back; grains turning against each other (a packing spinning itself up)
    do. Rattlers (fewer than two contacts, walls included) are counted and reported apart: they
    carry no load, and a rattler spinning in its cage says nothing about the skeleton's balance."""

    reached: bool
    time: float  # [s], simulated time at the end
    steps: int  # taken by this call
    unbalanced_force_ratio: float
    kinetic_energy: float  # [J], every particle
    translational_ratio: float = 0.0  # load-bearing particles' translational kinetic / elastic energy [-]
    rotational_ratio: float = 0.0  # the contacts' rotational slip energy / elastic energy [-]
    elastic_energy: float = 0.0  # [J] of the contacts' normal springs
    max_spin: float = 0.0  # the fastest load-bearing particle's angular speed [rad/s]
    rattlers: int = 0
    rattler_kinetic_energy: float = 0.0  # [J]
    max_rattler_spin: float = 0.0  # [rad/s]
    held_back: tuple = ()  # the criteria not met at the end ("unbalanced force", "translation", "rotation", ...)
    stopped_by: str = ""  # "equilibrium", "max_time", "max_steps" or "max_wall_time"

    def __str__(self):
        state = "reached" if self.reached else f"NOT reached (stopped by {self.stopped_by})"
        line = (f"equilibrium {state} at t = {self.time:.6g} s after {self.steps} steps: unbalanced force ratio "
                f"{self.unbalanced_force_ratio:.3g}, kinetic / elastic energy {self.translational_ratio:.3g} "
                f"(translation) and {self.rotational_ratio:.3g} (rotation, fastest {self.max_spin:.3g} rad/s), "
                f"kinetic energy {self.kinetic_energy:.3g} J; {self.rattlers} rattlers "
                f"({self.rattler_kinetic_energy:.3g} J, fastest {self.max_rattler_spin:.3g} rad/s)")
        if self.held_back:
            line += "; held back by: " + ", ".join(self.held_back)
        return line


def unbalanced_force_ratio(sim, contacts: dict | None = None) -> float:
    """Mean |net force| / mean |contact force|, net force = contacts + gravity (host, float64),
    from the contacts now (or the ``contacts`` dict given)."""
    c = sim.contacts() if contacts is None else contacts
    contact_force, _ = sim.contact_forces(c)
    net = contact_force + sim.masses()[:, None] * np.asarray(sim.scene.gravity)
    net[sim.scene.fixed_particles()] = 0.0  # held still: whatever load they carry is balanced by their fixing
    return analysis.unbalanced_force_ratio(net, c)


def equilibrium_state(sim, contacts: dict | None = None) -> EquilibriumReport:
    """The measures of :func:`run_to_equilibrium` now (``reached`` False, no criteria applied)."""
    c = sim.contacts() if contacts is None else contacts
    n = sim.particle_count
    touching = np.bincount(c["i"], minlength=n) + np.bincount(c["j"][c["j"] >= 0], minlength=n)
    rattler = touching < 2
    skeleton = ~rattler if (~rattler).any() else np.ones(n, bool)  # nothing load-bearing: judge them all
    translational, rotational = sim.particle_kinetic_energies()
    w = sim.angular_velocities()
    spin = np.linalg.norm(w, axis=1)
    elastic = readouts.elastic_energy(c, sim.scene.contact)
    slip = readouts.rotational_slip_energy(c, sim.positions(), w, sim.masses(), sim.separation)

    def over_elastic(energy):  # without contacts: any motion is infinitely far from rest
        return energy / elastic if elastic > 0 else (np.inf if energy > 0 else 0.0)

    return EquilibriumReport(
        reached=False, time=sim.time, steps=0, unbalanced_force_ratio=unbalanced_force_ratio(sim, c),
        kinetic_energy=float(translational.sum() + rotational.sum()),
        translational_ratio=over_elastic(float(translational[skeleton].sum())),
        rotational_ratio=over_elastic(slip), elastic_energy=elastic,
        max_spin=float(spin[skeleton].max(initial=0.0)), rattlers=int((rattler & ~skeleton).sum()),
        rattler_kinetic_energy=float((translational + rotational)[rattler & ~skeleton].sum()),
        max_rattler_spin=float(spin[rattler & ~skeleton].max(initial=0.0)))


def run_to_equilibrium(sim, unbalanced: float = 0.01, kinetic_energy: float | None = None, max_time: float = 1.0,
                       check_every: int | None = None, condition=None, *, kinetic_ratio: float = KINETIC_RATIO,
                       max_steps: int = MAX_STEPS, max_wall_time: float | None = None, progress: bool = False,
                       warn: bool = True) -> EquilibriumReport:
    """Run until the packing is at rest, checked every ``check_every`` steps (default: 4 blocks;
    each check evaluates the contacts on the host):

    - the unbalanced force ratio < ``unbalanced`` (forces, gravity included), and
    - the load-bearing particles' translational and rotational kinetic energy each <
      ``kinetic_ratio`` x the elastic energy of the contacts (rattlers apart: see
      :class:`EquilibriumReport`; None: forces only, the criterion of earlier versions), and
    - the kinetic energy of all particles < ``kinetic_energy`` [J] if given, and
      ``condition(sim)`` if given;

    for at most ``max_time`` [s] of simulated time, ``max_steps`` steps and ``max_wall_time``
    [s] of wall time (whichever ends first; not reaching equilibrium is warned, ``warn``, naming
    what held it back). ``progress``: a line per check on stdout. Overlaps above
    ``sim.overlap_warning`` are warned (once per call) as in the monitors."""
    check_every = int(check_every or 4 * sim.block_steps)
    start = sim.step_count
    limit = start + min(int(np.ceil(check_positive("max_time", max_time, "s") / sim.dt)),
                        int(check_positive("max_steps", max_steps, "steps")))
    deadline = None if max_wall_time is None else _time.perf_counter() + check_positive("max_wall_time",
                                                                                          max_wall_time, "s")
    if kinetic_ratio is not None:
        kinetic_ratio = check_positive("kinetic_ratio", kinetic_ratio, "-")
    warned = False
    while True:
        sim.step(min(check_every, max(limit - sim.step_count, 1)))
        contacts = sim.contacts()
        if not warned:  # the overlap check of the monitors, once per call
            warned = sim.check_overlaps(sim.max_overlap_ratio(contacts), stacklevel=2)
        report = equilibrium_state(sim, contacts)
        report.steps = sim.step_count - start
        held = [name for name, ok in (
            ("unbalanced force", report.unbalanced_force_ratio < unbalanced),
            ("translation", kinetic_ratio is None or report.translational_ratio < kinetic_ratio),
            ("rotation", kinetic_ratio is None or report.rotational_ratio < kinetic_ratio),
            ("kinetic energy", kinetic_energy is None or report.kinetic_energy < kinetic_energy),
            ("condition", condition is None or condition(sim))) if not ok]
        report.held_back = tuple(held)
        report.reached = not held
        if progress:
            print(f"equilibrium: t = {sim.time:.6g} s, step {sim.step_count}: unbalanced {report.unbalanced_force_ratio:.3g} "
                  f"(< {unbalanced:g}), kinetic / elastic {report.translational_ratio:.3g} / "
                  f"{report.rotational_ratio:.3g} (< {kinetic_ratio})", flush=True)
        stop = None
        if report.reached:
            stop = "equilibrium"
        elif sim.step_count >= limit:
            stop = "max_steps" if report.steps >= max_steps else "max_time"
        elif deadline is not None and _time.perf_counter() > deadline:
            stop = "max_wall_time"
        if stop is not None:
            report.stopped_by = stop
            if warn and not report.reached:
                hint = ""
                report_of = getattr(sim, "safety_report", None)  # (the ranks' whole scene has none)
                if report_of is not None and any(f.startswith("float32 resolves") for f in report_of().findings):
                    hint = ("; float32 resolves this packing's contacts to few position spacings (see the safety "
                            "report), which keeps it agitated: precision='float64' lets it settle")
                warnings.warn(f"run_to_equilibrium: {report}{hint}", NumericalSafetyWarning, stacklevel=2)
            return report


def expected_overlap_ratio(sim, stress: float) -> tuple[float, float]:
    """(mean, largest) overlap / radius [-] a packing of the scene's particles carries at the mean
    stress ``stress`` [Pa], estimated before it is compressed: the mean contact force
    f = pi d^2 p / (Z phi) (from p = Z phi f / (pi d^2) for spheres of the mean diameter d, Z phi
    = 3: a frictional random packing, Z ~ 5, phi ~ 0.6), its Hertz (or linear) overlap for the
    particle-particle pair of the first material, and the largest as 4x the mean (force chains:
    3.9x measured in examples/triaxial.py's specimen at 50 kPa)."""

    p = sim.scene.particles
    k = int(np.bincount(p.material).argmax())  # the material most particles have
    row = pair_table(sim.scene)[k, k]
    d = float(np.mean(2.0 * p.radius))
    force = np.pi * d * d * stress / 3.0
    overlap = law_of(sim.scene.contact).overlap_under(force, row[PAIR_STIFFNESS_NORMAL], d / 4.0)
    mean = overlap / (0.5 * d)
    return mean, 4.0 * mean


def _warn_soft_for(sim, stress: float, where: str) -> None:
    """Warn before a stress target whose expected largest overlap exceeds the overlap warning."""
    mean, largest = expected_overlap_ratio(sim, stress)
    if largest > sim.overlap_warning:
        warnings.warn(f"{where}: at {stress:g} Pa the particles overlap by about {mean:.3g} of the radius on average "
                      f"and up to ~{largest:.2g} in force chains, beyond the overlap warning {sim.overlap_warning:g}: "
                      "stiffen the material (overlap ~ E^-2/3 for Hertz) or lower the stress",
                      NumericalSafetyWarning, stacklevel=3)


def isotropic_compression(sim, p0: float, tolerance: float = 0.01, unbalanced: float = 0.01,
                          max_time: float = 1.0, max_steps: int = MAX_STEPS, progress: bool = False) -> EquilibriumReport:
    """Servo every axis of the specimen box to ``p0`` [Pa] and run until each axis is within
    ``tolerance`` of it and the packing is at rest (:func:`run_to_equilibrium`'s criteria, with
    ``unbalanced``; ``max_time``, ``max_steps`` and ``progress`` as there). Warns first if ``p0``
    would overlap the particles beyond the overlap warning (:func:`expected_overlap_ratio`)."""
    box = _specimen(sim)
    p0 = check_positive("p0", p0, "Pa")
    _warn_soft_for(sim, p0, "isotropic_compression")
    box.control(stress={a: p0 for a in AXES})

    def on_target(s):
        return bool(np.all(np.abs(s.specimen.stress() / p0 - 1.0) < tolerance))

    report = run_to_equilibrium(sim, unbalanced=unbalanced, max_time=max_time, max_steps=max_steps,
                                condition=on_target, progress=progress, warn=False)
    if not report.reached:
        warnings.warn(f"isotropic_compression to {p0:g} Pa: {report}; stresses {box.stress()} Pa",
                      NumericalSafetyWarning, stacklevel=2)
    return report


def _volume_and_mean_stress(sim) -> tuple[float, float]:
    """The specimen's volume [m^3] and mean stress [Pa]: from the specimen box, or over a fully
    periodic cell (Love-Weber with periodic branch vectors)."""
    if sim.specimen is not None:
        return sim.specimen.volume(), float(sim.specimen.stress().mean())
    if all(sim.model.periodic):
        volume = float(np.prod(sim.model.box_length))
        return volume, float(np.trace(sim.stress_tensor(volume)) / 3.0)
    raise ValueError("radius expansion needs a specimen box (add_box(..., specimen=True)) or a fully periodic domain")


def radius_expansion(sim, porosity: float | None = None, mean_stress: float | None = None,
                     growth_per_step: float = 1e-5, check_every: int = 256, stress_tolerance: float = 0.05,
                     unbalanced: float = 0.01, max_time: float = 1.0, max_steps: int = MAX_STEPS) -> EquilibriumReport:
    """Grow every sphere's radius in place until the specimen's porosity is down to ``porosity``
    or its mean stress is up to ``mean_stress`` [Pa] (one of the two), then run to equilibrium
    (the stress relaxes somewhat as the packing settles: the report and specimen_state say where
    it ended). Radii grow by the factor (1 + growth_per_step) per step, applied every
    ``check_every`` steps; slow growth keeps the packing near equilibrium (a denser, more
    isotropic specimen than fast growth). A porosity target is met exactly (the last growth is
    cut to it); for a stress target the growth slows as the stress rises, so that the last
    interval lands near it. Works in a specimen box (its walls as set, e.g. fixed)
    or a fully periodic cell."""
    if (porosity is None) == (mean_stress is None):
        raise ValueError("radius_expansion: give exactly one of porosity and mean_stress")
    if mean_stress is not None:
        _warn_soft_for(sim, check_positive("mean_stress", mean_stress, "Pa"), "radius_expansion")
    growth = check_positive("growth_per_step", growth_per_step, "-")
    check_every = int(check_positive("check_every", check_every, "steps"))
    start = sim.step_count
    limit = start + min(int(np.ceil(check_positive("max_time", max_time, "s") / sim.dt)),
                        int(check_positive("max_steps", max_steps, "steps")))

    volume, p = _volume_and_mean_stress(sim)
    scale = 1.0  # radii now / radii at the start
    below, above = (1.0, p), None  # (scale, mean stress) bracketing a stress target

    def done():
        if porosity is not None:
            return 1.0 - sim.solid_volume() / volume <= porosity + 1e-12
        return abs(p / mean_stress - 1.0) <= stress_tolerance

    while not done():
        if sim.step_count >= limit:
            report = EquilibriumReport(False, sim.time, sim.step_count - start, unbalanced_force_ratio(sim),
                                       sim.kinetic_energy())
            warnings.warn(f"radius_expansion: target not reached within max_time = {max_time:g} s or max_steps = "
                          f"{max_steps}; {report}",
                          NumericalSafetyWarning, stacklevel=2)
            return report
        target_scale = scale * (1.0 + growth) ** check_every
        if porosity is not None:  # the last interval grows exactly to the target
            target_scale = min(target_scale, scale * ((1.0 - porosity) * volume / sim.solid_volume()) ** (1.0 / 3.0))
        elif above is not None:
            # the packing jammed past the target within one interval: regula falsi on the scale,
            # kept inside the bracket, shrinking the radii where it overshot
            (s_lo, p_lo), (s_hi, p_hi) = below, above
            if s_hi - s_lo < 0.01 * s_lo * ((1.0 + growth) ** check_every - 1.0):
                # the bracket closed on no target: the stress seen at its top was the growth's dynamic
                # overshoot (grains still moving), which the relaxed packing does not keep; grow on
                # from here at half the rate
                above, growth = None, 0.5 * growth
                target_scale = scale * (1.0 + growth) ** check_every
            else:
                guess = s_lo + (s_hi - s_lo) * (mean_stress - p_lo) / (p_hi - p_lo)
                target_scale = min(max(guess, s_lo + 0.1 * (s_hi - s_lo)), s_hi - 0.1 * (s_hi - s_lo))
        sim.scale_radii(target_scale / scale)
        scale = target_scale
        sim.step(check_every)
        volume, p = _volume_and_mean_stress(sim)
        if mean_stress is not None:
            if p < mean_stress:
                below = (scale, p)
            else:
                above = (scale, p)
    report = run_to_equilibrium(sim, unbalanced=unbalanced, max_time=max_time, max_steps=max_steps)
    report.steps = sim.step_count - start
    return report


def specimen_state(sim) -> dict:
    """Macro and micro measures of the specimen now (floats and small arrays, compression positive).

    Boundary stresses and strains from the specimen box; void ratio from its volume and the
    particles' solid volume; coordination, fabric and force network from the contacts."""
    box = _specimen(sim)
    c = sim.contacts()  # evaluated once for every measure below
    n = sim.particle_count
    stress = box.stress(c)
    sigma = np.diag(stress)
    inv = analysis.stress_invariants(sigma)
    solid = float(sim.solid_volume())
    phi_all = analysis.fabric_tensor(c)
    phi_strong = analysis.fabric_tensor(c, strong_only=True)
    network = analysis.force_network(c)
    strain = box.strain()
    return {
        "time": sim.time,
        "stress": stress,
        "strain": strain,
        "volumetric_strain": box.volumetric_strain(),
        "p": inv["p"], "q": inv["q"], "stress_ratio": inv["stress_ratio"],
        "void_ratio": box.volume() / solid - 1.0,
        "coordination_number": analysis.coordination_number(c, n),
        "mechanical_coordination_number": analysis.mechanical_coordination_number(c, n),
        "fabric": phi_all, "fabric_anisotropy": analysis.fabric_anisotropy(phi_all),
        "strong_fabric_anisotropy": analysis.fabric_anisotropy(phi_strong),
        "strong_fraction": network["strong_fraction"],
        "unbalanced_force_ratio": unbalanced_force_ratio(sim, c),
    }


def shear(sim, sigma3: float, axial_strain_rate: float, axial_strain: float, axis: str = "z",
          constant_volume: bool = False, records: int = 50, progress: bool = False) -> dict:
    """Shear the specimen along ``axis`` to ``axial_strain`` (engineering, from the start of this
    call; its sign follows the rate: > 0 compression, < 0 extension).

    Drained (default): the two lateral axes servo at ``sigma3`` [Pa]. ``constant_volume``: the
    lateral walls move so that the box volume stays at its start value (the undrained-equivalent
    test of dry DEM; sigma3 is then only the start state). Returns a dict of arrays over
    ``records`` + 1 samples: every :func:`specimen_state` field plus ``axial_strain``,
    ``deviator`` (sigma_axial - sigma_lateral, signed) and ``inertial_number``.
    """
    box = _specimen(sim)
    if axis not in AXES:
        raise ValueError(f"shear axis {axis!r}: must be one of 'x', 'y', 'z'")
    rate = float(axial_strain_rate)
    if rate == 0 or not np.isfinite(rate):
        raise ValueError(f"shear axial_strain_rate = {axial_strain_rate!r}: must be finite and non-zero [1/s]")
    target = float(axial_strain)
    if target == 0 or np.sign(target) != np.sign(rate):
        raise ValueError(f"shear axial_strain = {axial_strain!r}: must be non-zero with the sign of the rate "
                         f"({rate:+g} /s)")
    sigma3 = check_positive("sigma3", sigma3, "Pa")
    k = AXES.index(axis)
    lateral = [a for a in AXES if a != axis]
    box.reset_strain()
    volume0 = box.volume()
    duration = target / rate
    steps_total = int(np.ceil(duration / sim.dt))
    records = int(check_positive("records", records, "-"))
    # records + 1 samples: the start and the ends of ``records`` near-equal intervals (fewer when
    # the test has fewer steps than records)
    ends = np.unique(np.round(np.linspace(0, steps_total, records + 1)).astype(np.int64))[1:]
    d50 = float(np.median(2.0 * sim.radii()))
    density = float(sim.masses().sum() / sim.solid_volume())
    out: dict[str, list] = {}
    warned = False

    def record():
        nonlocal warned
        s = specimen_state(sim)
        s["axial_strain"] = float(s["strain"][k])
        s["deviator"] = float(s["stress"][k] - 0.5 * sum(s["stress"][AXES.index(a)] for a in lateral))
        s["inertial_number"] = abs(rate) * d50 * np.sqrt(density / max(s["p"], 1e-30))
        if s["inertial_number"] > QUASI_STATIC_INERTIAL_NUMBER and not warned and s["p"] > 0:
            quasi = QUASI_STATIC_INERTIAL_NUMBER / (d50 * np.sqrt(density / s["p"]))
            warnings.warn(f"shear: inertial number {s['inertial_number']:.2g} > {QUASI_STATIC_INERTIAL_NUMBER:g} "
                          f"at t = {sim.time:.4g} s: not quasi-static; an axial strain rate below {quasi:.3g} /s "
                          "would be", NumericalSafetyWarning, stacklevel=3)
            warned = True
        for key, value in s.items():
            out.setdefault(key, []).append(value)

    def set_constant_volume_control():
        # both lateral spans scaled by the same factor so that the volume is back at its start value
        # at the end of the next interval, the walls moving at a constant speed over it
        spans = box.spans()
        t_next = (next_end - done) * sim.dt
        axial_next = spans[k] - rate * box.reference_spans[k] * t_next
        others = [AXES.index(a) for a in lateral]
        scale = np.sqrt(volume0 / (axial_next * spans[others].prod()))
        rates = {AXES[j]: (1.0 - scale) * spans[j] / (t_next * box.reference_spans[j]) for j in others}
        box.control(strain_rate={axis: rate, **rates})

    done = 0
    record()
    if not constant_volume:  # set once: re-setting it would also restart the servo's integral term
        box.control(stress={a: sigma3 for a in lateral}, strain_rate={axis: rate})
    for next_end in ends:
        if constant_volume:
            set_constant_volume_control()
        sim.step(int(next_end) - done)
        done = int(next_end)
        record()
        if progress:
            print(f"shear: axial strain {out['axial_strain'][-1]:+.4f} of {target:+.4f}, q = {out['q'][-1]:.4g} Pa",
                  flush=True)
    if constant_volume:
        box.control()
    else:
        box.control(stress={a: sigma3 for a in lateral})
    return {key: np.array(v) for key, v in out.items()}


def write_record(path, record: dict, group: str = "shear") -> None:
    """Write a :func:`shear` record to an HDF5 file (one dataset per field, float64)."""
    import h5py

    with h5py.File(path, "a") as f:
        if group in f:
            del f[group]
        g = f.create_group(group)
        for key, value in record.items():
            g.create_dataset(key, data=np.asarray(value, dtype=np.float64))


def _specimen(sim):
    if sim.specimen is None:
        raise ValueError("element test: the scene has no specimen box; add one with add_box(..., specimen=True)")
    return sim.specimen
