"""The element tests' read-outs and guards: public stress tensors (box, cell, plain periodic
domain), shear records as documented, the step guard of run_to_equilibrium with its warning,
the servo's default speed from the overlap budget, the overlap estimate of a stress target."""

import math
import warnings

import numpy as np
import pytest

import warpdem as wd
from warpdem import analysis
from warpdem.contact.timestep import WALL_IMPACT_SHARE, wall_speed_limit
from warpdem.scene.packing import lattice_positions, uniform_radii
from warpdem.specimen import procedures as et


def _lattice_box(young=3e8, specimen=True, speed=0.0):
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("sand", density=2650.0, young=young, poisson=0.25, friction=0.3, restitution=0.3)
    scene.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
    pos = lattice_positions((0, 0, 0), (0.008,) * 3, 0.0012, jitter=0.0001, seed=1, count=120)
    velocities = np.random.default_rng(3).normal(0.0, speed, pos.shape)
    scene.add_spheres(pos, uniform_radii(len(pos), 0.0004, 0.0005, seed=2), "sand", velocities=velocities)
    scene.add_box((-0.0006,) * 3, (0.0074,) * 3, "platen", specimen=specimen)
    return scene


def _quiet(scene, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        return wd.Simulation(scene, device="cpu", **kw)


def test_stress_tensors_of_a_box_a_cell_and_a_periodic_domain():
    """sim.stress_tensor() is the Love-Weber stress over the specimen's (or a fully periodic
    domain's) volume with periodic branch vectors; the box's own stress_tensor is the same
    tensor; a scene without either needs the volume."""
    sim = _quiet(_lattice_box())
    sim.specimen.control(stress={a: 5e4 for a in "xyz"})
    sim.step(3000)
    c = sim.contacts()
    box = analysis.love_weber_stress(c, sim.positions(), sim.specimen.volume())
    np.testing.assert_array_equal(sim.specimen.stress_tensor(c), box)
    np.testing.assert_array_equal(sim.stress_tensor(contacts=c), box)
    assert np.all(np.diag(box) > 0)

    # spheres overlapping across the seams of a periodic domain: the branch vectors are the images'
    a = 0.002
    g = np.arange(3) * a + 0.5 * a
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("m", density=2500.0, young=1e8, poisson=0.25)
    scene.add_spheres(pos, 0.5 * a / (1 - 0.005), "m")
    scene.set_domain((0, 0, 0), (3 * a,) * 3, periodic=(True, True, True))
    sim = _quiet(scene, allow_overlap=True)
    c = sim.contacts()
    sigma = sim.stress_tensor(contacts=c)
    d = np.linalg.norm(sim.separation(sim.positions()[c["i"]], sim.positions()[c["j"]]), axis=1)
    assert np.trace(sigma) / 3 == pytest.approx((c["normal_force"] * d).sum() / (3 * (3 * a) ** 3), rel=1e-12)
    inside = analysis.particles_in_box(sim.positions(), (0, 0, 0), (a, 3 * a, 3 * a))
    np.testing.assert_allclose(sim.stress_tensor(volume=9 * a**3, particles=inside, contacts=c), sigma, rtol=1e-12)

    plain = wd.Scene(gravity=(0, 0, 0))
    plain.add_material("m", density=2500.0, young=1e8, poisson=0.25)
    plain.add_spheres([[0, 0, 0]], 0.001, "m")
    with pytest.raises(ValueError, match="give the volume"):
        _quiet(plain).stress_tensor()


def test_shear_returns_records_plus_one_samples_when_the_steps_do_not_divide():
    sim = _quiet(_lattice_box())
    sim.specimen.control(stress={a: 5e4 for a in "xyz"})
    sim.step(2000)
    steps = int(np.ceil(0.001 / (2.0 * sim.dt)))
    assert steps % 10 != 0
    rec = et.shear(sim, 5e4, axial_strain_rate=2.0, axial_strain=0.001, records=10)
    assert len(rec["time"]) == 11
    np.testing.assert_allclose(np.diff(rec["time"]), steps * sim.dt / 10, rtol=0.2)


def test_run_to_equilibrium_stops_at_its_step_budget_and_says_what_held_it_back():
    """A loose cloud of grains flying about under a servo does not settle in 300 steps: the run
    stops at max_steps (not at 1 s of simulated time, ~1e6 steps for stiff grains) and warns,
    naming the criteria (no contacts yet: any motion is infinitely far from rest)."""
    sim = _quiet(_lattice_box(speed=0.1))
    sim.specimen.control(stress={a: 5e4 for a in "xyz"})
    with pytest.warns(wd.NumericalSafetyWarning, match="stopped by max_steps.*held back by: .*translation"):
        report = et.run_to_equilibrium(sim, max_steps=300, check_every=100)
    assert not report.reached and report.steps == 300 and report.stopped_by == "max_steps"
    with pytest.raises(ValueError, match="max_steps"):
        et.run_to_equilibrium(sim, max_steps=0)


def test_the_servo_default_speed_overlaps_a_struck_grain_by_a_fifth_of_the_warning():
    """A wall moving at the servo's default top speed strikes a grain at rest: the simulated
    impact's largest overlap is WALL_IMPACT_SHARE x the overlap warning of the grain's radius
    (Hertz, undamped; to the collision's resolution)."""
    r = 0.0005

    def scene(specimen):
        s = wd.Scene(gravity=(0, 0, 0), precision="float64", clip_normal_force=False)
        s.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=0.0, restitution=1.0)
        s.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=1.0)
        s.add_spheres([[0.004, 0.004, 0.004]], r, "sand")
        if specimen:
            s.add_box((0, 0, 0), (0.008,) * 3, "platen", specimen=True)
        return s

    speed = wall_speed_limit(scene(True), 0.05)
    assert _quiet(scene(True)).specimen.max_speed == pytest.approx(speed, rel=1e-12)
    struck = scene(False)
    struck.add_plane((0, 0, 0.004 - r - 2e-6), (0, 0, 1), "platen", velocity=(0, 0, speed))
    sim = _quiet(struck, dt=0.01 * wd.timestep.rayleigh_time_step(struck))
    deepest = 0.0
    while True:
        sim.step(10)
        c = sim.contacts()
        if len(c["i"]):
            deepest = max(deepest, float(c["overlap"].max()))
        elif deepest > 0:
            break
    assert deepest / r == pytest.approx(WALL_IMPACT_SHARE * 0.05, rel=0.01)


def test_a_stress_target_too_high_for_the_material_is_warned_before_compressing():
    """At 1 MPa the box's soft sand (E = 30 MPa) would overlap far beyond 5 %: said before any step,
    with the estimate; at 50 kPa with E = 3e8 (the examples' sand) it is not."""
    sim = _quiet(_lattice_box(young=3e7))
    mean, largest = et.expected_overlap_ratio(sim, 1e6)
    e_star = 3e7 / (2 * (1 - 0.25**2))
    d = float(np.mean(2 * sim.radii()))
    force = math.pi * d * d * 1e6 / 3.0
    assert mean == pytest.approx((3 * force / (4 * e_star * math.sqrt(d / 4))) ** (2 / 3) / (d / 2), rel=1e-12)
    with pytest.warns(wd.NumericalSafetyWarning, match="overlap by about"):
        et.isotropic_compression(sim, 1e6, max_steps=1)
    sim = _quiet(_lattice_box())
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)
        et._warn_soft_for(sim, 5e4, "test")
