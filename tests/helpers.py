"""Small shared pieces of the tests: reference formulas and collision drivers (float64)."""

import math

import numpy as np

import warpdem as wd

RIGID = 1e30  # Young's modulus / stiffness of a "rigid" wall [Pa or N/m]: E* = E/(1-nu^2) to 1e-19


def legacy_dt(scene, fraction: float = 0.2) -> float:
    """``fraction`` of the reference step that ``dt_factor`` scaled before the critical step became
    the dense-packing limit [s]: the Rayleigh time (Hertz) or 1 / w of the stiffest single contact
    (linear). For tests whose subject is not a dense packing at rest (a collision, an incline,
    bitwise identities), so that they keep the step, and the steps per contact, they were derived
    for; the default step is at most 0.2 of it (docs/physics.md, "Time step")."""
    from warpdem.contact.timestep import rayleigh_time_step

    if scene.contact == "hertz_mindlin":
        return fraction * rayleigh_time_step(scene)
    return fraction * _linear_reference_step(scene)


def _linear_reference_step(scene) -> float:
    """The linear law's reference step of earlier versions [s]: sqrt(m*/k) over the pairs that can
    touch (the lightest particles, and particle-wall), k = k_n for the normal mode (m*) and k_t
    for the tangential one (m*/3.5 for spheres: 1 + m r^2 / I; superquadrics 1/(1/m + r^2/I_min)
    for both), whether or not the pair has friction."""
    from warpdem.contact.params import PAIR_STIFFNESS_NORMAL, PAIR_STIFFNESS_TANGENTIAL, pair_table
    from warpdem.scene.bodies import particle_masses, principal_inertia

    p = scene.particles
    table = pair_table(scene)
    mass = particle_masses(scene)
    rotational = 1.0 / (1.0 / mass + p.radius**2 / principal_inertia(scene).min(axis=1))
    mode_n = np.where(p.is_superquadric, rotational, mass)
    mode_t = np.where(p.is_superquadric, rotational, mass / 3.5)
    used = sorted(set(p.material.tolist()))
    lightest = {k: (float(mode_n[p.material == k].min()), float(mode_t[p.material == k].min())) for k in used}
    counts = {k: int((p.material == k).sum()) for k in used}
    names = list(scene.materials)
    step = math.inf
    for a in used:
        partners = [(b, lightest[a][0] * lightest[b][0] / (lightest[a][0] + lightest[b][0]),
                     lightest[a][1] * lightest[b][1] / (lightest[a][1] + lightest[b][1]))
                    for b in used if b != a or counts[a] > 1]
        partners += [(names.index(w.material), *lightest[a]) for w in scene.planes]
        for b, m_n, m_t in partners:
            step = min(step, math.sqrt(m_n / table[a, b, PAIR_STIFFNESS_NORMAL]),
                       math.sqrt(m_t / table[a, b, PAIR_STIFFNESS_TANGENTIAL]))
    return step


def hertz_impact(e_star, r_star, m_star, v):
    """Chung & Ooi closed forms for an elastic Hertz impact at approach speed v:
    (max overlap [m], max force [N], contact time [s])."""
    dmax = (15 * m_star * v * v / (16 * e_star * math.sqrt(r_star))) ** 0.4
    fmax = 4.0 / 3.0 * e_star * math.sqrt(r_star) * dmax**1.5
    return dmax, fmax, 2.943274 * dmax / v


def e_star_pair(e1, nu1, e2, nu2):
    return 1.0 / ((1 - nu1**2) / e1 + (1 - nu2**2) / e2)


def track_contact(sim, max_steps, separation):
    """Step ``sim`` one step at a time through one contact.

    ``separation(sim)`` returns the signed gap [m] (negative = overlap) from the positions.
    Returns (max overlap, max normal force, contact time) with the contact start and end found
    by linear interpolation of the gap between steps.
    """
    gaps, times, dmax, fmax = [separation(sim)], [sim.time], 0.0, 0.0
    started = False
    for _ in range(max_steps):
        sim.step(1)
        g = separation(sim)
        gaps.append(g)
        times.append(sim.time)
        if g < 0:
            started = True
            c = sim.contacts()
            dmax = max(dmax, float(c["overlap"].max()))
            fmax = max(fmax, float(c["normal_force"].max()))
        elif started:
            break
    gaps, times = np.array(gaps), np.array(times)
    inside = np.flatnonzero(gaps < 0)
    a, b = inside[0], inside[-1]
    t_in = times[a - 1] + (times[a] - times[a - 1]) * gaps[a - 1] / (gaps[a - 1] - gaps[a])
    t_out = times[b] + (times[b + 1] - times[b]) * (-gaps[b]) / (gaps[b + 1] - gaps[b])
    return dmax, fmax, t_out - t_in


def single_sphere_on_plane(material: dict, radius, z0, vz, contact="hertz_mindlin", gravity=(0, 0, 0),
                           wall=None, precision="float64", pair=None, wall_velocity=(0.0, 0.0, 0.0), **scene_kw):
    """A scene with one sphere above the plane z = 0."""
    scene = wd.Scene(gravity=gravity, contact=contact, precision=precision, **scene_kw)
    scene.add_material("ball", **material)
    scene.add_material("wall", **(wall or {"young": RIGID, "poisson": 0.3, "normal_stiffness": RIGID,
                                          "friction": material.get("friction", 0.5), "restitution": 1.0}))
    if pair:
        scene.set_pair("ball", "wall", **pair)
    scene.add_spheres([[0.0, 0.0, z0]], radius, "ball", velocities=[[0.0, 0.0, vz]])
    scene.add_plane((0, 0, 0), (0, 0, 1), "wall", velocity=wall_velocity)
    return scene


def periodic_gas(precision="float64", count_per_axis=7, length=0.04, radius=0.002, speed=0.3, seed=3,
                 friction=0.0, restitution=1.0, law="hertz_mindlin"):
    """Spheres with random velocities (zero total momentum) in a fully periodic cube."""
    from warpdem.scene.packing import lattice_positions

    scene = wd.Scene(gravity=(0, 0, 0), contact=law, precision=precision)
    scene.add_material("g", density=2500.0, young=1e8, poisson=0.25, friction=friction, restitution=restitution,
                       normal_stiffness=1e5)
    spacing = length / count_per_axis
    pos = lattice_positions((0, 0, 0), (length, length, length), spacing, jitter=spacing - 2.05 * radius, seed=seed)
    rng = np.random.default_rng(seed + 1)
    v = rng.normal(0.0, speed, pos.shape)
    v -= v.mean(axis=0)
    scene.add_spheres(pos, radius, "g", velocities=v, angular_velocities=rng.normal(0, speed / radius, pos.shape))
    scene.set_domain((0, 0, 0), (length, length, length), (True, True, True))
    return scene


def brute_force_pairs(x, r, cutoff_extra=0.0, box=None):
    """All pairs (i < j) with |x_i - x_j| < r_i + r_j + cutoff_extra, minimum image in ``box``."""
    d = x[None, :, :] - x[:, None, :]
    if box is not None:
        d -= box * np.round(d / box)
    dist = np.linalg.norm(d, axis=-1)
    i, j = np.nonzero(np.triu(dist < (r[:, None] + r[None, :] + cutoff_extra), k=1))
    return set(zip(i.tolist(), j.tolist()))


def seepage_column():
    """Spheres of 0.6-1.2 mm settling through water in a laterally periodic column with upward seepage
    (two-way coupled: every rank holds the whole fluid; drag and porosity deposited by each rank,
    summed over the ranks), onto a floor."""
    from warpdem.scene.packing import lattice_positions

    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0.0, 0.0, 0.0), (0.012, 0.006, 0.024), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    pos = lattice_positions((0.0005, 0.0005, 0.002), (0.0115, 0.0055, 0.018), 1.25e-3, jitter=1e-4, seed=5)
    rng = np.random.default_rng(5)
    radii = rng.uniform(3e-4, 6e-4, len(pos))
    scene.add_spheres(pos, radii, "sand", velocities=rng.normal(0.0, 0.05, (len(pos), 3)))
    lateral = {side: "periodic" for side in ("x-", "x+", "y-", "y+")}
    scene.add_fluid(density=1000.0, viscosity=1e-3, lo=(0, 0, 0), hi=(0.012, 0.006, 0.024), cells=(6, 3, 12),
                    coupling_interval=10, boundaries={**lateral, "z-": {"kind": "velocity", "value": 2e-3},
                                                      "z+": "pressure"})
    return scene


def run_cli(*args, cwd, timeout: float = 600):
    """``warpdem ARGS`` in a fresh process (``python -m warpdem``) in ``cwd``: the CompletedProcess."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "warpdem", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)
