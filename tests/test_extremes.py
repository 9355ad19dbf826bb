"""Stability at the extremes: each case either runs accurately or is warned about before it goes
wrong (accuracy-versus-speed issue). Impacts are judged against Hertz theory and the restitution
the safety report predicts; the safety report's findings are the warnings."""

import math
import warnings

import numpy as np
import pytest
from helpers import legacy_dt

import warpdem as wd
from warpdem.safety import _collision, effective_restitution


def _impact(radius, speed, young, restitution=0.5, precision="float64", dt_factor=0.2):
    """A sphere of ``radius`` flying at ``speed`` onto a wall of the same material, no gravity.
    Returns (the simulation, the warnings its construction issued)."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision=precision)
    scene.add_material("m", density=2500.0, young=young, poisson=0.3, friction=0.0, restitution=restitution)
    scene.add_spheres([[0.0, 0.0, radius * 1.001]], radius, "m", velocities=[[0.0, 0.0, -speed]])
    scene.add_plane((0, 0, 0), (0, 0, 1), "m")
    scene.set_domain((-10 * radius,) * 3, (10 * radius,) * 3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", wd.NumericalSafetyWarning)
        sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, dt_factor))
    return sim, [str(w.message) for w in caught if issubclass(w.category, wd.NumericalSafetyWarning)]


def _bounce(sim):
    """(rebound speed / impact speed, largest overlap [m]) of the first collision."""
    v0 = -sim.velocities()[0, 2]
    touched, deepest = False, 0.0
    for _ in range(100000):
        sim.step(1)
        c = sim.contacts()
        if len(c["i"]):
            touched = True
            deepest = max(deepest, float(c["overlap"][0]))
        elif touched:
            return sim.velocities()[0, 2] / v0, deepest
    raise AssertionError("no rebound")


def _hertz_overlap(radius, speed, young):
    e_star = young / (2 * (1 - 0.3**2))
    mass = 2500 * 4 / 3 * math.pi * radius**3
    return _collision("hertz_mindlin", e_star, mass, radius, speed)[1]


@pytest.mark.parametrize("young", [1e5, 1e7, 1e9, 1e11])
def test_stiffness_from_1e5_to_1e11_pa(young):
    """The same 1 mm sphere at 1 m/s: the time step follows the stiffness (0.2 x Rayleigh). Where
    Hertz's overlap stays small the rebound is the requested one and the overlap Hertz's (e = 0.99,
    nearly undamped); at 1e7 Pa the overlap is 0.13 of the radius and at 1e5 Pa several radii, outside
    small-strain theory, and the report says so before the run."""
    sim, warned = _impact(0.001, 1.0, young, restitution=0.99)
    expected = _hertz_overlap(0.001, 1.0, young)
    e, deepest = _bounce(sim)
    if expected / 0.001 > 0.05:  # 1e5 and 1e7 Pa: warned; the run itself stays stable
        assert any("would overlap" in w for w in warned) and 0.0 < e <= 1.0
        return
    assert not warned
    assert e == pytest.approx(0.99, abs=5e-3)
    assert deepest / expected == pytest.approx(1.0, abs=0.01)  # the peak between two of ~15 steps


def test_impacts_up_to_50_m_s():
    """Glass at 50 m/s: at the default dt (0.2 x Rayleigh) a collision still spans 11 steps and
    the rebound is the clipped law's; at dt = 0.5 x Rayleigh it spans 4.5, the report says so
    (with the dt to use), and the rebound is indeed off."""
    expected = effective_restitution("hertz_mindlin", 0.5)
    sim, warned = _impact(0.001, 50.0, 6e10)
    assert not any("fewer than 10" in w for w in warned)
    e, deepest = _bounce(sim)
    assert e == pytest.approx(expected, abs=0.01)
    assert deepest < _hertz_overlap(0.001, 50.0, 6e10)  # the damped peak stays below the undamped one
    sim, warned = _impact(0.001, 50.0, 6e10, dt_factor=0.5)
    assert any("fewer than 10" in w and "lower dt" in w for w in warned)
    assert abs(_bounce(sim)[0] - expected) > 0.02


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_particles_from_10_um_to_1_m_behave_alike(precision):
    """The same impact at every scale: restitution and overlap / radius do not depend on the size
    (Hertz with Tsuji damping is scale-free at equal speed and modulus), in either precision."""
    results = []
    for radius in (1e-5, 1e-3, 1.0):
        sim, warned = _impact(radius, 0.5, 1e8, precision=precision)
        e, deepest = _bounce(sim)
        results.append((e, deepest / radius))
    results = np.array(results)
    tolerance = 2e-3 if precision == "float32" else 1e-6
    np.testing.assert_allclose(results, np.broadcast_to(results[1], results.shape), rtol=tolerance)


def _slider(friction, v0=1.0):
    scene = wd.Scene(gravity=(0.0, 0.0, -9.81), precision="float64")
    scene.add_material("m", density=2500.0, young=1e8, poisson=0.3, friction=friction, restitution=0.5)
    r = 0.005
    weight_overlap = (3 * 2500 * 4 / 3 * math.pi * r**3 * 9.81 / (4 * 1e8 / (2 * (1 - 0.09)) * math.sqrt(r))) ** (2 / 3)
    scene.add_spheres([[0.0, 0.0, r - weight_overlap]], r, "m", velocities=[[v0, 0.0, 0.0]])
    scene.add_plane((0, 0, 0), (0, 0, 1), "m")
    return wd.Simulation(scene, device="cpu", allow_overlap=True)


@pytest.mark.parametrize("friction", [1e-6, 0.01, 10.0])
def test_friction_from_nearly_none_to_very_high(friction):
    """A sphere launched sliding without spin: Coulomb friction slows it at mu g while it slides,
    then it rolls at 5/7 of the launch speed whatever mu is (mu = 10: at once; mu = 1e-6: it is
    still sliding, at v0 - mu g t)."""
    sim = _slider(friction)
    sim.step(int(0.2 / sim.dt))
    v = sim.velocities()[0, 0]
    slide_time = 2.0 / 7.0 / (friction * 9.81)  # v0 (1 - 5/7) / (mu g)
    if sim.time < slide_time:
        assert v == pytest.approx(1.0 - friction * 9.81 * sim.time, rel=1e-6)
    else:
        assert v == pytest.approx(5.0 / 7.0, rel=2e-3)
        assert sim.angular_velocities()[0, 1] * 0.005 == pytest.approx(v, rel=5e-3)


def test_a_long_elastic_run_keeps_its_energy():
    """1e6 steps of elastic, frictionless spheres bouncing in a closed box (float64): the kinetic
    energy between collisions stays bounded (no drift beyond the collisions' own error)."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision="float64", clip_normal_force=False)
    scene.add_material("m", density=2500.0, young=1e7, poisson=0.3, friction=0.0, restitution=1.0)
    rng = np.random.default_rng(4)
    pos = wd.packing.lattice_positions((0, 0, 0), (0.04, 0.04, 0.04), 0.02)
    scene.add_spheres(pos, 0.004, "m", velocities=rng.normal(0, 0.3, (len(pos), 3)))
    scene.add_box((-0.005,) * 3, (0.045,) * 3, "m")
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.1), block_steps=256, safety_warnings=False)
    start = sim.kinetic_energy()
    energies = []
    for _ in range(40):
        sim.step(25000)
        if not len(sim.contacts()["i"]):
            energies.append(sim.kinetic_energy())
    assert sim.step_count == 1_000_000 and len(energies) > 10
    assert np.abs(np.array(energies) / start - 1).max() < 2e-3


def test_a_particle_leaving_the_domain_is_reported():
    """A sphere flying out of its domain (no wall to stop it) is reported by the monitor, once."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0))
    scene.add_material("m", density=2500.0, young=1e7, poisson=0.3, friction=0.0, restitution=0.5)
    scene.add_spheres([[0.0, 0.0, 0.0], [0.005, 0.005, 0.005]], 0.001, "m", velocities=[[1.0, 0.0, 0.0], [0, 0, 0]])
    scene.set_domain((-0.01,) * 3, (0.01,) * 3)
    sim = wd.Simulation(scene, device="cpu", safety_warnings=False)
    sim.step(int(0.005 / sim.dt))
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)
        sim.monitor()  # still inside
    sim.step(int(0.01 / sim.dt))
    with pytest.warns(wd.NumericalSafetyWarning, match="left the domain"):
        sim.monitor()


def test_a_particle_through_a_wall_is_reported():
    """A sphere fast enough to cross a wall in one step (5 mm a step at the largest allowed dt,
    one contact's stable step, against its 1 mm radius) ends wholly behind it; the monitor says so
    (and was quiet before)."""
    def scene(speed):
        s = wd.Scene(gravity=(0.0, 0.0, 0.0))
        s.add_material("m", density=2500.0, young=1e7, poisson=0.3, friction=0.0, restitution=0.5)
        s.add_spheres([[0.0, 0.0, 0.003]], 0.001, "m", velocities=[[0.0, 0.0, -speed]])
        s.add_plane((0, 0, 0), (0, 0, 1), "m")
        return s
    dt = wd.timestep.time_step_limits(scene(1.0)).single_contact
    sim = wd.Simulation(scene(0.005 / dt), device="cpu", dt=dt, safety_warnings=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)
        sim.monitor()
    sim.step(1)
    assert sim.positions()[0, 2] < -0.001
    with pytest.warns(wd.NumericalSafetyWarning, match="wholly behind wall 0"):
        sim.monitor()


def test_a_soft_packing_under_10_mpa_is_warned():
    """A sand specimen (E = 300 MPa grains) compressed from 50 kPa towards 10 MPa: Hertz overlaps
    at that stress are ~10 % of the radius, beyond small-strain contact theory, and the monitors
    say so while the servo drives it there."""
    from test_element_tests import _specimen_scene

    from warpdem.specimen import procedures as et

    sim = wd.Simulation(_specimen_scene(), device="cpu", safety_warnings=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        et.isotropic_compression(sim, 5e4, max_time=0.05)
    with pytest.warns(wd.NumericalSafetyWarning, match="overlap"):
        et.isotropic_compression(sim, 1e7, max_time=0.05)
    assert sim.specimen.stress().mean() > 1e6  # it did get there, or far along
