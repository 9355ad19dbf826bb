"""The specimen box: stress servo, strain-rate walls, and the boundary stress against Love-Weber."""

import numpy as np
import pytest

import warpdem as wd
from warpdem import analysis
from warpdem.scene.packing import lattice_positions, uniform_radii

SIDE = 0.008  # [m]


def _loose_specimen(precision="float32", count=None):
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision)
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=0.3, restitution=0.3)
    scene.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
    pos = lattice_positions((0, 0, 0), (SIDE, SIDE, SIDE), 0.0012, jitter=0.0001, seed=1, count=count)
    scene.add_spheres(pos, uniform_radii(len(pos), 0.0004, 0.0005, seed=2), "sand")
    box = scene.add_box((-0.0006,) * 3, (SIDE - 0.0006,) * 3, "platen", specimen=True)
    return scene, box


def _compressed(p0=5e4, steps=12000, **kw):
    sim = wd.Simulation(_loose_specimen(**kw)[0], device="cpu")
    sim.specimen.control(stress={"x": p0, "y": p0, "z": p0})
    sim.run(steps=steps)
    return sim


def test_servo_reaches_and_holds_the_target_stress():
    """Isotropic compression of a loose cloud to 50 kPa: each axis within 1 % of the target,
    and it stays there (sampled over 20 further blocks)."""
    sim = _compressed()
    start = sim.specimen.spans()
    samples = []
    for _ in range(20):
        sim.run(steps=200)
        samples.append(sim.specimen.stress())
    samples = np.array(samples)
    assert np.all(np.abs(samples / 5e4 - 1.0) < 0.01), samples.min(axis=0)
    assert np.all(sim.specimen.spans() < 0.8 * (SIDE - 0.0012))  # it did compress the cloud
    assert np.all(np.abs(sim.specimen.spans() / start - 1.0) < 1e-3)  # and now holds still


def test_love_weber_stress_equals_the_wall_stress_at_equilibrium():
    """At static equilibrium the Love-Weber average over all particles in the box volume equals
    the boundary stress F/A up to the walls' overlap over the span (~1e-3) and the residual
    unbalance: compared to 1 %. The whole tensor, shear included (rigid platens can carry a
    couple, so a small specimen's tensor is not diagonal), equals the boundary form
    -(1/V) sum over wall contacts x_c (x) f_c, the same identity with the inner contacts cancelled."""
    sim = _compressed(precision="float64")
    sim.specimen.control()  # walls fixed: let the packing come to rest at its stress
    sim.run(steps=4000)
    c = sim.contacts()
    forces, _ = sim.contact_forces()
    assert analysis.unbalanced_force_ratio(forces, c) < 0.02
    sigma = analysis.love_weber_stress(c, sim.positions(), sim.specimen.volume())
    boundary = sim.specimen.stress()
    np.testing.assert_allclose(np.diag(sigma), boundary, rtol=0.01)
    walls = c["wall"] >= 0
    f_on_particle = -c["normal_force"][walls, None] * c["normal"][walls] + c["tangential_force"][walls]
    boundary_tensor = -np.einsum("ka,kb->ab", c["point"][walls], f_on_particle) / sim.specimen.volume()
    boundary_tensor = 0.5 * (boundary_tensor + boundary_tensor.T)
    np.testing.assert_allclose(sigma, boundary_tensor, atol=0.01 * boundary.mean())


def test_strain_rate_walls_move_at_the_platen_speed():
    """z at 5 /s shortening: each z wall approaches at eps_dot L0 / 2, so the span follows
    L0 (1 - eps_dot t) exactly; x and y, not named, stay fixed."""
    scene, _ = _loose_specimen()
    sim = wd.Simulation(scene, device="cpu")
    l0 = sim.specimen.spans()
    sim.specimen.control(strain_rate={"z": 5.0})
    sim.run(steps=640)
    t = sim.time
    spans = sim.specimen.spans()
    assert spans[2] == pytest.approx(l0[2] * (1 - 5.0 * t), rel=1e-9)
    np.testing.assert_array_equal(spans[:2], l0[:2])
    assert sim.specimen.strain()[2] == pytest.approx(5.0 * t, rel=1e-6)
    # the contact kernels see the same planes as the controller
    lo, hi = sim.specimen.bounds()
    origin, velocity = sim.model.wall_origin.numpy(), sim.model.wall_velocity.numpy()
    planes = origin + velocity * t
    walls = sim.model.specimen_walls
    assert planes[walls[4], 2] == pytest.approx(lo[2], abs=1e-9) and planes[walls[5], 2] == pytest.approx(hi[2], abs=1e-9)


def test_specimen_runs_are_bitwise_reproducible():
    a, b = _compressed(steps=1500), _compressed(steps=1500)
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.specimen.wall_positions(), b.specimen.wall_positions())


def test_specimen_control_errors():
    scene, _ = _loose_specimen(count=8)
    with pytest.raises(ValueError, match="already has a specimen box"):
        scene.add_box((0, 0, 0), (1, 1, 1), "platen", specimen=True)
    sim = wd.Simulation(scene, device="cpu")
    with pytest.raises(ValueError, match="axis 'w'"):
        sim.specimen.control(stress={"w": 1e5})
    with pytest.raises(ValueError, match="both a stress and a strain rate"):
        sim.specimen.control(stress={"z": 1e5}, strain_rate={"z": 0.1})
    with pytest.raises(ValueError, match="specimen stress x"):
        sim.specimen.control(stress={"x": -1.0})
    plain = wd.Scene()
    plain.add_material("m", density=1000.0, young=1e7, poisson=0.3)
    plain.add_spheres([[0, 0, 0]], 0.001, "m")
    assert wd.Simulation(plain, device="cpu").specimen is None
