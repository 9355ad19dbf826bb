"""The deformable periodic cell: prescribed strain, affine image velocities, stress servo,
element tests without walls."""

import warnings

import numpy as np
import pytest

import warpdem as wd
from warpdem.scene import generate
from warpdem.specimen import procedures as et

L = 0.008


def _cloud(precision="float32", deformable=True, friction=0.5, porosity=0.72):
    pos, r = generate.random_packing((0, 0, 0), (L, L, L), generate.uniform_diameters(0.8e-3, 1.0e-3, 5000, seed=1),
                                     porosity=porosity, seed=2)
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision)
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=friction, restitution=0.3)
    scene.add_spheres(pos, r, "sand")
    scene.set_domain((0, 0, 0), (L, L, L), periodic=(True, True, True), deformable=deformable)
    return scene


def test_cell_deformation_matches_the_prescribed_strain():
    """z shortening at 5 /s, x stretching at 2 /s (engineering): the lengths follow
    L0 (1 - eps_dot t); with no contacts yet every particle rides the affine field, its position
    relative to the cell scaling with the cell (float64: to round-off)."""
    sim = wd.Simulation(_cloud(precision="float64", porosity=0.95), device="cpu")
    x0 = sim.positions()
    sim.specimen.control(strain_rate={"z": 5.0, "x": -2.0})
    sim.run(steps=640)
    t = sim.time
    np.testing.assert_allclose(sim.specimen.spans(), L * np.array([1 + 2.0 * t, 1.0, 1 - 5.0 * t]), rtol=1e-12)
    np.testing.assert_allclose(sim.specimen.strain(), [-2.0 * t, 0.0, 5.0 * t], rtol=1e-9, atol=1e-15)
    assert len(sim.contacts()["i"]) == 0  # a dilute cloud: no forces moved anyone
    expected = x0 * (sim.specimen.spans() / L)
    np.testing.assert_allclose(sim.positions(), expected, rtol=0, atol=1e-12 * L)


def test_a_contact_across_the_boundary_sees_the_image_velocity():
    """Two spheres touching across the periodic z seam, at rest: compressing the cell along z
    closes the gap across the seam at eps_dot L d_z / L, so the overlap grows at the affine rate
    before the (soft) contact has moved them, and their momenta stay equal and opposite."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("soft", density=2650.0, young=1e4, poisson=0.25, friction=0.5, restitution=0.5)
    r = 0.001
    scene.add_spheres([[0.005, 0.005, r], [0.005, 0.005, L - r]], r, "soft")  # touching through the seam
    scene.set_domain((0, 0, 0), (L, L, L), periodic=(True, True, True), deformable=True)
    # a small step and few of them: the contact's own response (~ t^2: 2 % at dt_factor 0.01, 0.35 % here)
    sim = wd.Simulation(scene, device="cpu", dt_factor=0.0025)
    sim.specimen.control(strain_rate={"z": 2.0})
    sim.run(steps=20)
    c = sim.contacts()
    assert len(c["i"]) == 1
    # the image distance 2r shrinks with the cell: overlap = 2r eps_dot t (engineering, L_ref = L)
    assert c["overlap"][0] == pytest.approx(2 * r * 2.0 * sim.time, rel=0.01)
    p = sim.masses()[:, None] * sim.velocities()
    assert np.abs(p.sum(axis=0)).max() < 1e-12 * np.abs(p).max()
    assert p[0, 2] > 0 > p[1, 2]  # pushed apart across the seam: up from the bottom, down from the top


@pytest.fixture(scope="module")
def compressed_checkpoint(tmp_path_factory):
    """The cloud compressed to 50 kPa once per module, as a checkpoint each test resumes from."""
    sim = wd.Simulation(_cloud(), device="cpu")
    sim.set_friction(0.1)
    report = et.isotropic_compression(sim, 5e4, max_time=0.2)
    sim.set_friction(None)
    assert et.run_to_equilibrium(sim, max_time=0.05).reached
    path = tmp_path_factory.mktemp("cell") / "compressed.ckpt"
    sim.save_checkpoint(path)
    return path, report


@pytest.fixture
def compressed_cell(compressed_checkpoint):
    path, report = compressed_checkpoint
    return wd.Simulation.from_checkpoint(path, device="cpu"), report


def test_cell_servo_reaches_the_target_and_device_stress_equals_love_weber(compressed_cell):
    sim, report = compressed_cell
    assert report.reached
    np.testing.assert_allclose(sim.specimen.stress(), 5e4, rtol=0.01)
    # the stress the device servo reads (fixed-point reduction of the step's contact sums) is the
    # host's float64 Love-Weber stress of the same contacts
    sim.step(1)
    np.testing.assert_allclose(sim.specimen.cell_loads()[0], np.diag(sim.specimen.stress_tensor()), rtol=1e-3)
    state = et.specimen_state(sim)
    assert state["coordination_number"] > 4.0
    np.testing.assert_allclose(state["fabric"], np.eye(3) / 3, atol=0.04)


@pytest.mark.parametrize("rate", [1.0, 5.0])
def test_drained_triaxial_in_the_periodic_cell(compressed_cell, rate):
    """sigma_3 held within 0.2 % at 1 /s and at 5 /s: the servo's integral term learns the lateral
    rate of the dilating specimen (measured 0.01 / 0.02 % at most). Proportional control alone
    lags in proportion to the rate: 0.11 / 0.55 % here (0.8 / 4 % at the earlier, larger default
    step)."""
    sim, _ = compressed_cell
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)  # 5 /s: inertial number ~1e-3
        rec = et.shear(sim, 5e4, axial_strain_rate=rate, axial_strain=0.03, records=6)
    np.testing.assert_allclose(rec["stress"][1:, :2], 5e4, rtol=2e-3)
    eta = rec["q"] / rec["p"]
    assert eta[0] < 0.01 and 0.4 < eta.max() < 1.2
    assert 0.03 <= rec["axial_strain"][-1] <= 0.03 + rate * sim.dt * (1 + 1e-9)


def test_periodic_cell_runs_are_bitwise_reproducible():
    def run():  # noqa: E306
        sim = wd.Simulation(_cloud(), device="cpu")
        sim.specimen.control(stress={"x": 5e4, "y": 5e4, "z": 5e4})
        sim.run(steps=1500)
        return sim
    a, b = run(), run()
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.specimen.spans(), b.specimen.spans())


def test_periodic_cell_errors():
    scene = _cloud()
    scene.add_material("steel", young=2e11, poisson=0.3)
    scene.add_plane((0, 0, 0), (0, 0, 1), "steel")
    with pytest.raises(ValueError, match="has no walls"):
        wd.Simulation(scene, device="cpu")
    with pytest.raises(ValueError, match="periodic along all three axes"):
        wd.Scene().set_domain((0, 0, 0), (1, 1, 1), periodic=(True, True, False), deformable=True)
    sim = wd.Simulation(_cloud(), device="cpu")
    with pytest.raises(ValueError, match="strain per block"):
        sim.specimen.control(strain_rate={"z": 1e6})


def test_current_scene_of_a_deformed_cell(compressed_cell):
    """The scene written at a stage's end holds the cell as it is: its lengths and the particles in it."""
    sim, _ = compressed_cell
    scene = sim.current_scene()
    np.testing.assert_allclose(np.subtract(scene.domain.hi, scene.domain.lo), sim.specimen.spans(), rtol=1e-12)
    assert scene.domain.deformable
    again = wd.Simulation(scene, device="cpu", allow_overlap=True)
    np.testing.assert_allclose(again.positions(), sim.positions(), rtol=0, atol=1e-9)
    # the same contacts with the same overlaps (tangential springs and the cell's strain rate, which
    # enters the contact damping, are not part of a scene)
    ca, cb = sim.contacts(), again.contacts()
    key = lambda c: np.lexsort((c["j"], c["i"]))  # noqa: E731
    np.testing.assert_array_equal(ca["i"][key(ca)], cb["i"][key(cb)])
    np.testing.assert_allclose(ca["overlap"][key(ca)], cb["overlap"][key(cb)], rtol=0, atol=1e-6 * ca["overlap"].max())


def test_measuring_boxes_and_sphere_in_a_homogeneous_cell(compressed_cell):
    """Eight octant boxes tile the cell: each particle is in one, so their volume-weighted mean
    is the cell's stress exactly. A measuring sphere in the middle (~70 particle centres) reads
    the mean stress within its sampling scatter (force chains: 25 % for so few particles)."""
    from warpdem import analysis

    sim, _ = compressed_cell
    c, x = sim.contacts(), sim.positions()
    lo, hi = sim.specimen.bounds()
    half = 0.5 * (hi - lo)
    total = np.zeros((3, 3))
    for corner in np.ndindex(2, 2, 2):
        box_lo = lo + np.array(corner) * half
        box_hi = box_lo + half + np.where(np.array(corner) == 1, 1e-12, 0.0)  # the far faces belong to the cell
        inside = analysis.particles_in_box(x, box_lo, box_hi)
        total += np.prod(half) * analysis.love_weber_stress(c, x, np.prod(half), particles=inside,
                                                            separation=sim._separation)
    cell = sim.specimen.stress_tensor()
    np.testing.assert_allclose(total / sim.specimen.volume(), cell, rtol=0, atol=1e-9 * np.abs(cell).max())
    centre, side = 0.5 * (lo + hi), sim.specimen.spans()
    radius = 0.35 * side.min()
    inside = analysis.particles_in_sphere(x, centre, radius)
    sphere = analysis.love_weber_stress(c, x, 4 / 3 * np.pi * radius**3, particles=inside, separation=sim._separation)
    assert inside.sum() > 50
    assert np.trace(sphere) / 3 == pytest.approx(np.trace(cell) / 3, rel=0.25)


def test_constant_volume_shear_in_the_periodic_cell(compressed_cell):
    sim, _ = compressed_cell
    rec = et.shear(sim, 5e4, axial_strain_rate=1.0, axial_strain=0.02, constant_volume=True, records=4)
    assert np.all(np.abs(rec["volumetric_strain"]) < 2e-4)
    assert rec["q"].max() > 0.2 * 5e4
