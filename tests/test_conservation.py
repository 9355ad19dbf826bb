"""Energy and momentum conservation of elastic frictionless collisions, float32 and float64."""


import numpy as np
import pytest
from helpers import legacy_dt, periodic_gas

import warpdem as wd


def _pair_collision_energy_error(precision, dt_factor):
    """Oblique elastic frictionless collision of two unequal spheres: relative KE change."""
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision)
    scene.add_material("g", density=2500.0, young=1e8, poisson=0.25, friction=0.0, restitution=1.0)
    scene.add_spheres([[0.0, 0.0, 0.0], [0.02, 0.003, 0.0]], [0.004, 0.006], "g",
                      velocities=[[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]])
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, dt_factor))
    ke0 = sim.kinetic_energy()
    sim.run(duration=0.03)  # the contact lasts ~ 0.1 ms and ends well before
    assert len(sim.contacts()["i"]) == 0
    return sim.kinetic_energy() / ke0 - 1.0


def test_pair_collision_conserves_energy():
    """VALIDATION.md: 1e-4 relative in float32 over a contact, better in float64.

    dt = 0.1 of the Rayleigh step is ~1/34 of this contact. The leftover float64 error (6e-7)
    comes from the step on which the contact starts: its first overlap falls anywhere in
    (0, v dt), so the error does not fall smoothly with dt (4e-7 at dt/2) and is not asserted to."""
    assert abs(_pair_collision_energy_error("float32", 0.1)) < 1e-4
    assert abs(_pair_collision_energy_error("float64", 0.1)) < 1e-5


def _synchronised_energy(sim):
    """Kinetic (at integer time: v_n = v_{n-1/2} + dt/2 F/m) plus Hertz elastic energy [J]."""
    c = sim.contacts()
    f, t = sim.contact_forces()
    m = sim.masses()
    r = sim.radii()
    inertia = 0.4 * m * r**2
    v = sim.velocities() + 0.5 * sim.dt * f / m[:, None]
    w = sim.angular_velocities() + 0.5 * sim.dt * t / inertia[:, None]
    mat = next(iter(sim.scene.materials.values()))
    e_star = mat.young / (2 * (1 - mat.poisson**2))
    r_star = r[c["i"]] * r[c["j"]] / (r[c["i"]] + r[c["j"]])
    elastic = (8 / 15 * e_star * np.sqrt(r_star) * c["overlap"] ** 2.5).sum()
    return 0.5 * (m * (v * v).sum(1)).sum() + 0.5 * (inertia * (w * w).sum(1)).sum() + elastic


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_gas_energy_bounded_and_momentum_exact(precision):
    """343 spheres, ~5 collisions each over 4000 steps: total energy stays within 1e-4 (no drift),
    and total momentum stays zero to round-off (pair forces are exactly equal and opposite)."""
    scene = periodic_gas(precision)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.05))
    e0 = _synchronised_energy(sim)
    m = sim.masses()[:, None]
    scale = float((m * np.abs(sim.velocities())).sum())
    deviations = []
    for _ in range(20):
        sim.step(200)
        deviations.append(_synchronised_energy(sim) / e0 - 1.0)
    assert sim.solver.rebuild_count > 10
    assert np.abs(deviations).max() < 1e-4
    momentum = np.abs((m * sim.velocities()).sum(axis=0)).max()
    eps = np.finfo(np.float32 if precision == "float32" else np.float64).eps
    assert momentum < 100 * eps * scale
