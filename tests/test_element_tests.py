"""Element tests on a small specimen: preparation, isotropic compression, drained and
constant-volume triaxial shear; run-time friction."""

import numpy as np
import pytest

import warpdem as wd
from warpdem.scene import generate
from warpdem.specimen import procedures as et

L = 0.008  # specimen box side [m]
P0 = 5e4  # [Pa]


def _specimen_scene(friction=0.5):
    pos, r = generate.random_packing((0, 0, 0), (L, L, L), generate.uniform_diameters(0.8e-3, 1.0e-3, 5000, seed=1),
                                     porosity=0.72, seed=2)
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=friction, restitution=0.3)
    scene.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
    scene.add_spheres(pos, r, "sand")
    scene.add_box((0, 0, 0), (L, L, L), "platen", specimen=True)
    return scene


@pytest.fixture(scope="module")
def compressed():
    """A specimen prepared at low friction (denser), compressed to P0, friction restored."""
    sim = wd.Simulation(_specimen_scene(), device="cpu")
    sim.set_friction(0.1)
    report = et.isotropic_compression(sim, P0, max_time=0.2)
    sim.set_friction(None)
    assert et.run_to_equilibrium(sim, max_time=0.05).reached
    return sim, report


def test_isotropic_compression_reaches_the_target_at_equilibrium(compressed):
    sim, report = compressed
    assert report.reached and report.unbalanced_force_ratio < 0.01
    np.testing.assert_allclose(sim.specimen.stress(), P0, rtol=0.01)
    state = et.specimen_state(sim)
    assert state["volumetric_strain"] > 0.3  # the loose cloud was compressed
    assert 4.0 < state["coordination_number"] < 6.5
    assert state["mechanical_coordination_number"] >= state["coordination_number"]
    # an isotropically compressed random packing has an isotropic fabric (statistical error of
    # <n n> over ~900 contacts ~0.01 a component)
    np.testing.assert_allclose(state["fabric"], np.eye(3) / 3, atol=0.04)


def _copy(sim):
    """A fresh simulation of the same scene, compressed the same way (runs are deterministic)."""
    other = wd.Simulation(_specimen_scene(), device="cpu")
    other.set_friction(0.1)
    et.isotropic_compression(other, P0, max_time=0.2)
    other.set_friction(None)
    et.run_to_equilibrium(other, max_time=0.05)
    np.testing.assert_array_equal(other.positions(), sim.positions())
    return other


def test_drained_triaxial_compression(compressed):
    """sigma_3 held by the servo within 1 % while the lateral walls keep moving out (the integral
    term; proportional alone lagged by up to 3.5 % here), the axial strain reached, q rising from
    ~0 to a peak stress ratio a frictional sphere packing can carry (M < 1.2 without rolling
    resistance), quasi-static."""
    sim = _copy(compressed[0])
    rec = et.shear(sim, P0, axial_strain_rate=2.0, axial_strain=0.06, records=12)
    assert 0.06 <= rec["axial_strain"][-1] <= 0.06 + 2.0 * sim.dt * (1 + 1e-9)  # whole steps: at most one over
    np.testing.assert_allclose(rec["stress"][1:, :2], P0, rtol=0.01)
    eta = rec["q"] / rec["p"]
    assert eta[0] < 0.02 and 0.4 < eta.max() < 1.2
    assert np.all(rec["inertial_number"] < et.QUASI_STATIC_INERTIAL_NUMBER)
    assert np.all(rec["deviator"][1:] > 0)


def test_constant_volume_shear_keeps_the_volume(compressed):
    sim = _copy(compressed[0])
    rec = et.shear(sim, P0, axial_strain_rate=2.0, axial_strain=0.03, constant_volume=True, records=6)
    assert np.all(np.abs(rec["volumetric_strain"]) < 2e-4)
    assert 0.03 <= rec["axial_strain"][-1] <= 0.03 + 2.0 * sim.dt * (1 + 1e-9)
    assert rec["q"].max() > 0.2 * P0  # sheared: a deviator built up with the volume held


def test_set_friction_changes_and_restores():
    sim = wd.Simulation(_specimen_scene(), device="cpu")
    before = sim.model.pair_params.numpy().copy()
    sim.set_friction(0.05)
    changed = sim.model.pair_params.numpy()
    assert changed[0, 0, 3] == 0.05 and changed[0, 1, 3] == before[0, 1, 3]  # sand-sand only, not sand-platen
    sim.set_friction(None)
    np.testing.assert_array_equal(sim.model.pair_params.numpy(), before)
    frictionless = wd.Simulation(_specimen_scene(friction=0.0), device="cpu")
    with pytest.raises(ValueError, match="built without friction"):
        frictionless.set_friction(0.3)


def test_element_test_errors():
    scene = wd.Scene()
    scene.add_material("m", density=1000.0, young=1e7, poisson=0.3)
    scene.add_spheres([[0, 0, 0]], 0.001, "m")
    with pytest.raises(ValueError, match="no specimen box"):
        et.isotropic_compression(wd.Simulation(scene, device="cpu"), 1e5)
    sim = wd.Simulation(_specimen_scene(), device="cpu")
    with pytest.raises(ValueError, match="sign of the rate"):
        et.shear(sim, P0, axial_strain_rate=-1.0, axial_strain=0.1)


def _periodic_cloud(friction=0.3):
    pos, r = generate.random_packing((0, 0, 0), (L, L, L), generate.uniform_diameters(0.8e-3, 1.0e-3, 5000, seed=1),
                                     porosity=0.72, seed=2)
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=friction, restitution=0.3)
    scene.add_spheres(pos, r, "sand")
    scene.set_domain((0, 0, 0), (L, L, L), periodic=(True, True, True))
    return scene


def test_radius_expansion_to_a_porosity_in_a_periodic_cell():
    """Grown from porosity 0.72 to 0.39 (jammed: below ~0.4 a frictional packing carries load):
    the last growth is cut to meet the target exactly, the packing comes to rest, and the grid rebuilt for the larger radii misses no
    contact (every pair closer than r_i + r_j, periodic images included, is in contacts())."""
    sim = wd.Simulation(_periodic_cloud(), device="cpu")
    r0 = sim.radii().copy()
    report = et.radius_expansion(sim, porosity=0.39, growth_per_step=5e-5, check_every=256)
    assert report.reached
    porosity = 1.0 - sim.solid_volume() / L**3
    assert porosity == pytest.approx(0.39, abs=1e-9)
    np.testing.assert_allclose(sim.radii() / r0, sim.radii()[0] / r0[0], rtol=1e-6)  # uniform growth
    x, r = sim.positions(), sim.radii()
    d = x[:, None] - x[None]
    d -= L * np.round(d / L)
    gap = np.linalg.norm(d, axis=-1) - (r[:, None] + r[None])
    i, j = np.nonzero(np.triu(gap < 0, 1))
    c = sim.contacts()
    found = set(zip(np.minimum(c["i"], c["j"]), np.maximum(c["i"], c["j"])))
    assert len(i) > 2 * sim.particle_count and set(zip(i, j)) == found


def test_radius_expansion_to_a_mean_stress_in_a_specimen_box():
    sim = wd.Simulation(_specimen_scene(), device="cpu")
    report = et.radius_expansion(sim, mean_stress=P0, growth_per_step=5e-5)
    assert report.reached and report.unbalanced_force_ratio < 0.01
    p = sim.specimen.stress().mean()
    assert 0.8 * P0 < p < 1.25 * P0  # reached at the stop; the settling afterwards relaxes it a little


def test_radius_expansion_errors():
    sim = wd.Simulation(_periodic_cloud(), device="cpu")
    with pytest.raises(ValueError, match="exactly one"):
        et.radius_expansion(sim)
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("m", density=1000.0, young=1e7, poisson=0.3)
    scene.add_superquadrics([[0, 0, 0]], (0.002, 0.001, 0.001), exponents=(1.0, 1.0), material="m")
    with pytest.raises(ValueError, match="superquadric"):
        wd.Simulation(scene, device="cpu").scale_radii(1.1)


def test_drained_triaxial_extension(compressed):
    """Axial strain rate < 0: the specimen lengthens axially under constant sigma_3, the axial
    stress drops below the lateral one (negative deviator) and q/p rises towards the extension
    limit (below compression's for the same friction)."""
    sim = _copy(compressed[0])
    rec = et.shear(sim, P0, axial_strain_rate=-2.0, axial_strain=-0.03, records=6)
    assert -0.03 - 2.0 * sim.dt * (1 + 1e-9) <= rec["axial_strain"][-1] <= -0.03
    np.testing.assert_allclose(rec["stress"][1:, :2], P0, rtol=0.01)
    assert np.all(rec["deviator"][1:] < 0)
    assert 0.3 < (rec["q"] / rec["p"]).max() < 1.0


def test_gravity_deposition_of_a_generated_specimen_to_equilibrium():
    """Generate a loose cloud in a tall box, let it fall under gravity, stop on the equilibrium
    criterion: reported reached, the bed at rest on the floor. float64: in float32 this lightly
    loaded bed (resting overlaps of ~16 float32 spacings of its coordinates, which the safety
    report warns about) stays agitated at an unbalanced force ratio of 0.01-0.04 and a kinetic
    energy of 3e-3 of the elastic one, and run_to_equilibrium says so (the float32 test below)."""
    pos, r = generate.random_packing((0, 0, 0), (0.005, 0.005, 0.01),
                                     generate.sieve_curve_diameters([0.7e-3, 0.85e-3, 1.0e-3], [0, 50, 100], 4000,
                                                                    seed=4), porosity=0.75, seed=5)
    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=0.5, restitution=0.3)
    # frictionless walls: the floor carries all the weight (with wall friction the side walls
    # take a share, the Janssen effect: 1.4 % here with mu = 0.5)
    scene.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
    scene.add_spheres(pos, r, "sand")
    scene.add_box((0, 0, 0), (0.005, 0.005, 0.016), "platen")
    sim = wd.Simulation(scene, device="cpu")
    report = et.run_to_equilibrium(sim, unbalanced=0.01, kinetic_energy=1e-8, max_time=0.5)
    assert report.reached and report.unbalanced_force_ratio < 0.01 and report.kinetic_energy < 1e-8
    floor = sim.wall_forces()[4, 2]  # the -z wall carries the weight
    assert floor == pytest.approx(-sim.masses().sum() * 9.81, rel=0.01)
