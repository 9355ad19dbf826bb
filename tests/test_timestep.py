"""The critical time step (the damped leapfrog limit of a dense packing) and the default fraction
of it; Cundall local damping."""

import itertools
import math

import numpy as np
import pytest
from helpers import single_sphere_on_plane

import warpdem as wd
from warpdem.contact.timestep import DEFAULT_DT_FACTOR, REFERENCE_OVERLAP, leapfrog_limit, time_step_limits


def test_rayleigh_time_step_glass():
    """VALIDATION.md: the glass sphere of T1 (R 10 mm, E 48 GPa, nu 0.2, rho 2800): 12.93 us,
    reported beside the critical step (the smallest particle governs)."""
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("glass", density=2800.0, young=48e9, poisson=0.2)
    scene.add_spheres([[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]], [0.01, 0.02, 0.03], "glass")
    sim = wd.Simulation(scene, device="cpu")
    assert sim.dt_rayleigh == pytest.approx(12.93e-6, rel=5e-4)
    # default: 0.8 of the dense-packing limit, at most 0.2 of the Rayleigh time
    assert sim.dt == pytest.approx(min(DEFAULT_DT_FACTOR * sim.dt_critical, 0.2 * sim.dt_rayleigh), rel=1e-12)
    assert sim.dt_critical < sim.time_step_limits.single_contact < sim.dt_rayleigh


# FCC nearest-neighbour vectors (cube edge 1) and their unit normals
_FCC = np.array([v for s1 in (-1, 1) for s2 in (-1, 1)
                 for v in ((s1 * .5, s2 * .5, 0), (s1 * .5, 0, s2 * .5), (0, s1 * .5, s2 * .5))])


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _fcc_stable_step(kn, kt, cn, ct, mass, samples=7):
    """The largest stable leapfrog step [s] of an FCC lattice of equal spheres linearised at rest,
    by a Bloch analysis independent of warpdem.timestep: per wave vector q the 6x6 stiffness and
    damping matrices of (translation, r x rotation), the step from M - dt/2 C - dt^2/4 K > 0,
    the smallest over a grid of q covering the reciprocal cell."""
    inv_sqrt_mass = np.diag([mass ** -0.5] * 3 + [(0.4 * mass) ** -0.5] * 3)
    best = np.inf
    qs = np.linspace(0.0, 4.0 * np.pi, samples)
    for q in itertools.product(qs, qs, qs):
        k_q = np.zeros((6, 6), complex)
        c_q = np.zeros((6, 6), complex)
        for d in _FCC:
            n = d / np.linalg.norm(d)
            phase = np.exp(1j * np.dot(q, d))
            slip = np.hstack([(1 - phase) * (np.eye(3) - np.outer(n, n)), -(1 + phase) * _skew(n)])
            normal = np.hstack([(1 - phase) * np.outer(n, n), np.zeros((3, 3))])
            # each pair is seen from both ends: half of each
            k_q += 0.5 * (kt * slip.conj().T @ slip + kn * normal.conj().T @ normal)
            c_q += 0.5 * (ct * slip.conj().T @ slip + cn * normal.conj().T @ normal)
        k_q, c_q = inv_sqrt_mass @ k_q @ inv_sqrt_mass, inv_sqrt_mass @ c_q @ inv_sqrt_mass
        lo, hi = 0.0, min(best, 10.0 / np.sqrt(np.linalg.eigvalsh(k_q).max() + 1e-300))
        if np.linalg.eigvalsh(hi / 2 * c_q + hi * hi / 4 * k_q).max() < 1.0:
            continue
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.linalg.eigvalsh(mid / 2 * c_q + mid * mid / 4 * k_q).max() < 1.0 else (lo, mid)
        best = lo
    return best


@pytest.mark.parametrize("law", ["hertz_mindlin", "linear"])
@pytest.mark.parametrize("restitution", [0.1, 0.5, 0.9])
def test_critical_step_is_the_fcc_lattice_limit(law, restitution):
    """The dense-packing limit equals the exact stable step of an FCC lattice (Z = 12, isotropic
    fabric) with the scene's contacts at the reference overlap: a Bloch analysis of the damped
    leapfrog scheme, whose fastest mode is every grain turning the same way."""
    r, rho, overlap = 0.004, 2650.0, REFERENCE_OVERLAP
    scene = wd.Scene(gravity=(0, 0, 0), contact=law)
    scene.add_material("m", density=rho, young=7e10, poisson=0.3, normal_stiffness=2e6, stiffness_ratio=0.8,
                       friction=0.5, restitution=restitution)
    scene.add_spheres([[0, 0, 0], [0.1, 0, 0]], r, "m")
    mass = rho * 4 / 3 * math.pi * r**3
    m_eff = mass / 2
    log_e = math.log(restitution)
    beta = -log_e / math.sqrt(log_e**2 + math.pi**2)
    if law == "hertz_mindlin":
        e_star = 7e10 / (2 * (1 - 0.3**2))
        g_star = 7e10 / (4 * (2 - 0.3) * (1 + 0.3))
        root = math.sqrt(r / 2 * overlap * r)
        kn, kt, damping = 2 * e_star * root, 8 * g_star * root, 2 * math.sqrt(5 / 6) * beta
    else:
        kn, kt, damping = 2e6, 0.8 * 2e6, 2 * beta
    cn, ct = damping * math.sqrt(kn * m_eff), damping * math.sqrt(kt * m_eff)
    exact = _fcc_stable_step(kn, kt, cn, ct, mass)
    limits = time_step_limits(scene)
    assert limits.critical == pytest.approx(exact, rel=1e-6)
    assert limits.binding.mode == "rotation"
    # one isolated contact: its tangential mode (1/m* = 7/m with both rotations) in closed form
    omega = math.sqrt(kt * 7 / mass)
    zeta = ct * 7 / mass / (2 * omega)
    assert limits.single_contact == pytest.approx(2 / omega * (math.sqrt(1 + zeta**2) - zeta), rel=1e-12)


def test_leapfrog_limit_of_a_damped_oscillator():
    """The stable step of x'' = -w^2 x - 2 zeta w x' with the damping on the lagged velocity:
    the amplification matrix of the scheme has spectral radius 1 exactly at the limit."""
    omega = 3.0
    for zeta in (0.0, 0.3, 1.0, 3.0):
        dt = leapfrog_limit(omega**2, 2 * zeta * omega)
        assert dt == pytest.approx(2 / omega * (math.sqrt(1 + zeta**2) - zeta), rel=1e-12)
        for factor, stable in ((0.999, True), (1.001, False)):
            h = factor * dt
            # state (x_n, v_{n-1/2}) -> (x_{n+1}, v_{n+1/2})
            a = np.array([[1 - h * h * omega**2, h * (1 - 2 * h * zeta * omega)],
                          [-h * omega**2, 1 - 2 * h * zeta * omega]])
            assert (np.abs(np.linalg.eigvals(a)).max() <= 1 + 1e-12) == stable


def test_dt_above_one_contact_limit_is_refused():
    """Above the stable step of one isolated contact even a collision of two particles blows up:
    an error naming the limit; between the dense-packing limit and it, the safety report warns."""
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("m", density=2650.0, young=7e10, poisson=0.3, restitution=0.5)
    scene.add_spheres([[0, 0, 0], [0.01, 0, 0]], 0.004, "m")
    limits = time_step_limits(scene)
    with pytest.raises(ValueError, match="single contact"):
        wd.Simulation(scene, device="cpu", dt=1.01 * limits.single_contact)
    with pytest.warns(wd.NumericalSafetyWarning, match="dense packing"):
        wd.Simulation(scene, device="cpu", dt=1.2 * limits.critical)


def test_local_damping_free_fall():
    """Cundall damping alpha reduces a falling particle's acceleration to g (1 - alpha)."""
    alpha, g = 0.3, 9.81
    scene = single_sphere_on_plane({"density": 2500.0, "young": 1e7, "poisson": 0.25}, 0.005, 1.0, 0.0,
                                   gravity=(0, 0, -g), local_damping=alpha)
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.05)
    v1, t1 = sim.velocities()[0, 2], sim.time
    sim.run(duration=0.1)
    assert (sim.velocities()[0, 2] - v1) / (sim.time - t1) == pytest.approx(-g * (1 - alpha), rel=1e-9)
