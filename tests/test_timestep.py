"""Critical time step and the default fraction of it; Cundall local damping."""

import math
import warnings

import pytest

import warpdem as wd
from helpers import single_sphere_on_plane


def test_rayleigh_time_step_glass():
    """VALIDATION.md: the glass sphere of T1 (R 10 mm, E 48 GPa, nu 0.2, rho 2800): 12.93 us."""
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("glass", density=2800.0, young=48e9, poisson=0.2)
    scene.add_spheres([[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]], [0.01, 0.02, 0.03], "glass")
    sim = wd.Simulation(scene, device="cpu")
    assert sim.dt_critical == pytest.approx(12.93e-6, rel=5e-4)  # the smallest particle governs
    assert sim.dt == pytest.approx(0.2 * sim.dt_critical)


def test_linear_critical_time_step():
    """sqrt(m*/k) with k = max(kn, 3.5 kt): particle pairs (m* = m/2) and the wall (m* = m)."""
    m, k, r = 1e-3, 1e4, 0.005
    rho = m / (4 / 3 * math.pi * r**3)
    for ratio, n_particles in ((0.2, 1), (0.8, 1), (0.8, 2)):
        scene = wd.Scene(contact="linear", gravity=(0, 0, 0))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # 0.2 is outside the soil range on purpose
            scene.add_material("ball", density=rho, normal_stiffness=k, stiffness_ratio=ratio)
        scene.add_spheres([[0.1 * i, 0, r] for i in range(n_particles)], r, "ball")
        if n_particles == 1:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                scene.add_material("wall", normal_stiffness=k, stiffness_ratio=ratio)  # pair: kn = k
            scene.add_plane((0, 0, 0), (0, 0, 1), "wall")
        k_max = max(k, 3.5 * ratio * k)
        m_eff = m if n_particles == 1 else m / 2
        sim = wd.Simulation(scene, device="cpu")
        assert sim.dt_critical == pytest.approx(math.sqrt(m_eff / k_max), rel=1e-12)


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
