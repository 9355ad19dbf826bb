"""Dense packings stay at rest at the default time step: a pre-stressed FCC lattice (Z = 12, the
densest coordination) and a compressed random specimen, perturbed by 1e-6 rad/s, do not spin
themselves up, for every law, damping, rolling model and precision; a step above the critical
one (warpdem.timestep) does, and the safety report says so before the run."""

import warnings

import numpy as np
import pytest
from helpers import legacy_dt

import warpdem as wd
from warpdem.contact.timestep import time_step_limits
from warpdem.scene import generate
from warpdem.specimen import procedures as et

SPIN_KICK = 1e-6  # rad/s, the perturbation's scale
OVERLAP = 0.045  # of the radius: just inside the 5 % reference overlap of the critical step


def fcc_scene(restitution, law="hertz_mindlin", precision="float64", rolling_friction=0.0, overlap=OVERLAP):
    """32 spheres on a periodic FCC lattice, every contact overlapping by ``overlap`` of the
    radius, grains at rest but for random spins of ~1e-6 rad/s and speeds of ~1e-9 m/s."""
    a, cells = 0.01, 2
    base = np.array([(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)])
    g = np.arange(cells)
    corners = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 1, 3)
    pos = ((corners + base[None]) * a).reshape(-1, 3) + 0.25 * a
    radius = 0.5 * a / np.sqrt(2) / (1 - 0.5 * overlap)  # 2r - d = overlap * r
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision, contact=law,
                     rolling="constant_torque" if rolling_friction else "none")
    scene.add_material("sand", density=2650.0, young=7e10, poisson=0.3, normal_stiffness=1e7, stiffness_ratio=0.8,
                       friction=0.5, restitution=restitution, rolling_friction=rolling_friction)
    rng = np.random.default_rng(0)
    scene.add_spheres(pos, radius, "sand", velocities=rng.normal(0, 1e-9, pos.shape),
                      angular_velocities=rng.normal(0, SPIN_KICK, pos.shape))
    scene.set_domain((0, 0, 0), (cells * a,) * 3, periodic=(True, True, True))
    return scene


def spin_history(sim, windows=4, steps=100):
    """The largest spin [rad/s] after each of ``windows`` runs of ``steps`` steps."""
    out = []
    for _ in range(windows):
        sim.step(steps)
        out.append(float(np.abs(sim.angular_velocities()).max()))
    return out


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("rolling_friction", [0.0, 0.1])
@pytest.mark.parametrize("law", ["hertz_mindlin", "linear"])
@pytest.mark.parametrize("restitution", [0.05, 0.1, 0.3, 0.5, 0.9])
def test_prestressed_fcc_stays_at_rest_at_the_default_step(restitution, law, rolling_friction, precision):
    """No growth over 400 steps: the largest spin stays within the scatter (3x) of the first
    window's (float64 decays to round-off; float32 holds its round-off floor, 1e-5 to 1e-3 rad/s
    here), where a step 10 % above the critical one grows to 1e3-1e4 rad/s in the same time."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)  # the clipped-restitution advice
        sim = wd.Simulation(fcc_scene(restitution, law, precision, rolling_friction), device="cpu", allow_overlap=True)
    spins = spin_history(sim)
    assert max(spins[1:]) <= 3.0 * max(spins[0], SPIN_KICK), spins
    assert sim.dt <= sim.dt_critical
    assert not any("is above the stable step of a dense packing" in f for f in sim.safety_report().findings)


@pytest.mark.parametrize("law", ["hertz_mindlin", "linear"])
@pytest.mark.parametrize("restitution", [0.05, 0.9])
def test_a_step_above_the_critical_one_spins_the_packing_up_and_is_reported(restitution, law):
    """At 1.1 x dt_critical the same lattice is unstable (the limit is sharp: at 1.0 x it holds),
    and the safety report warns before the run, naming the mode."""
    scene = fcc_scene(restitution, law)
    limits = time_step_limits(scene)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        at_limit = wd.Simulation(fcc_scene(restitution, law), device="cpu", allow_overlap=True, dt=limits.critical)
    assert spin_history(at_limit)[-1] <= SPIN_KICK
    with pytest.warns(wd.NumericalSafetyWarning, match="above the stable step of a dense packing.*rotation mode"):
        above = wd.Simulation(scene, device="cpu", allow_overlap=True, dt=1.1 * limits.critical)
    assert spin_history(above)[-1] > 1e3 * SPIN_KICK


def test_equilibrium_counts_the_spin_the_contacts_resist_and_reports_rattlers():
    """The FCC lattice spun up by a step above the critical one (its grains turning alike at
    1e3-1e4 rad/s, every contact sliding) balances its forces by symmetry: the force criterion
    alone said "reached" (the issue's case: unbalanced force ratio 7.7e-13). The rotation the
    contacts resist holds it back, and the report says so. A small sphere spinning at 1000 rad/s
    in an octahedral hole of the lattice at rest touches nothing: a rattler, reported apart,
    holding nothing back."""
    scene = fcc_scene(0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        sim = wd.Simulation(scene, device="cpu", allow_overlap=True, dt=1.1 * time_step_limits(scene).critical)
        sim.step(400)
    report = et.run_to_equilibrium(sim, max_steps=64, check_every=64, warn=False)
    assert report.unbalanced_force_ratio < 1e-3 and report.max_spin > 100.0
    assert not report.reached and "rotation" in report.held_back and report.stopped_by == "max_steps"
    assert report.rotational_ratio > 100 * et.KINETIC_RATIO

    scene = fcc_scene(0.5)
    scene.particles.angular_velocity[:] = 0.0
    hole = 0.25 * 0.01 + np.array([0.5, 0.5, 0.5]) * 0.01  # octahedral hole at the cube's centre
    scene.add_spheres([hole], 0.0005, "sand", angular_velocities=[[0.0, 1000.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    report = et.run_to_equilibrium(sim, max_steps=256, warn=False)
    assert report.reached and report.rattlers == 1
    assert report.max_rattler_spin == pytest.approx(1000.0, rel=1e-6) and report.max_spin < 1e-3
    assert report.rattler_kinetic_energy > 1e3 * (report.kinetic_energy - report.rattler_kinetic_energy)


# -- a random dense specimen ---------------------------------------------------------------------
RANDOM_SIDE = 0.006  # periodic cell side [m]: ~135 grains of 0.8-1.0 mm
RANDOM_STRESS = {"hertz_mindlin": 2.3e5, "linear": 6e5}  # [Pa]: largest overlaps ~3 % of the radius


def random_scene(law, pos, radius, restitution=0.3, precision="float64", rolling_friction=0.0, friction=0.5,
                 local_damping=0.0, spin=None):
    """Grains of glass-like stiffness scaled down (E 0.7 GPa; linear k_n 1e5 N/m) in a fixed
    periodic cell of side RANDOM_SIDE."""
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision, contact=law, local_damping=local_damping,
                     rolling="constant_torque" if rolling_friction else "none")
    scene.add_material("sand", density=2650.0, young=7e8, poisson=0.3, normal_stiffness=1e5, stiffness_ratio=0.8,
                       friction=friction, restitution=restitution, rolling_friction=rolling_friction)
    scene.add_spheres(pos, radius, "sand", angular_velocities=spin)
    scene.set_domain((0, 0, 0), (RANDOM_SIDE,) * 3, periodic=(True, True, True))
    return scene


@pytest.fixture(scope="module")
def random_specimens():
    """Per law, one random specimen compressed once in float64: frictionless radius expansion to
    RANDOM_STRESS (frictionless: it leaves no tangential springs, so the state is also an
    equilibrium of the frictional grains the cases re-materialise), then settled under Cundall
    local damping to an unbalanced force ratio of ~1e-11. Positions and radii [m] per law."""
    specimens = {}
    diameters = generate.uniform_diameters(0.8e-3, 1.0e-3, 5000, seed=1)
    cloud = generate.random_packing((0, 0, 0), (RANDOM_SIDE,) * 3, diameters, porosity=0.76, seed=2)
    for law, stress in RANDOM_STRESS.items():
        sim = wd.Simulation(random_scene(law, *cloud, friction=0.0), device="cpu")
        et.radius_expansion(sim, mean_stress=stress, growth_per_step=2e-4, check_every=128)
        settle = wd.Simulation(random_scene(law, sim.positions(), sim.radii(), friction=0.0, local_damping=0.7),
                               device="cpu", allow_overlap=True)
        report = et.run_to_equilibrium(settle, unbalanced=1e-8, kinetic_ratio=1e-20, max_steps=50_000)
        assert report.reached and report.rattlers < 0.1 * settle.particle_count
        specimens[law] = settle.positions(), settle.radii()
    return specimens


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("rolling_friction", [0.0, 0.1])
@pytest.mark.parametrize("law", ["hertz_mindlin", "linear"])
@pytest.mark.parametrize("restitution", [0.05, 0.1, 0.3, 0.5, 0.9])
def test_random_dense_specimen_stays_at_rest_at_the_default_step(random_specimens, restitution, law,
                                                                 rolling_friction, precision):
    """The compressed specimen (coordination ~6, a spread of overlaps and contact stiffnesses),
    frictional now, spun by ~1e-6 rad/s: after 400 steps it is at rest by run_to_equilibrium's
    own kinetic criterion (float64 decays to ~1e-8 rad/s; float32's rounding of the positions
    leaves an imbalance of ~1e-5 that holds 1e-3 to 0.1 rad/s, kinetic / elastic energy ~1e-10),
    and no window's spin outgrows the first's. The test below shows the same specimen running
    away at steps the default replaced."""
    pos, radius = random_specimens[law]
    spin = np.random.default_rng(0).normal(0, SPIN_KICK, pos.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        sim = wd.Simulation(random_scene(law, pos, radius, restitution, precision, rolling_friction, spin=spin),
                            device="cpu", allow_overlap=True)
    spins = spin_history(sim)
    state = et.equilibrium_state(sim)
    assert max(spins[1:]) <= 3.0 * max(spins[0], SPIN_KICK), spins
    assert state.translational_ratio < et.KINETIC_RATIO and state.rotational_ratio < et.KINETIC_RATIO, state
    assert sim.dt <= sim.dt_critical


@pytest.mark.parametrize("law, restitution, factor", [("hertz_mindlin", 0.05, None), ("linear", 0.05, 2.0),
                                                      ("linear", 0.9, 1.5)])
def test_the_random_specimen_runs_away_above_the_critical_step(random_specimens, law, restitution, factor):
    """The issue's case: at the step of earlier versions (0.2 of the Rayleigh time, 3.7 x the
    critical step here) low restitution spins the Hertz specimen up to ~1e3 rad/s, every
    contact sliding; the linear law runs away at 1.5-2 x. The Z = 12 bound is conservative for
    a coordination of ~6 (no growth here below ~2 x), so these are steps well above it; the
    safety report names each before the run."""
    pos, radius = random_specimens[law]
    spin = np.random.default_rng(0).normal(0, SPIN_KICK, pos.shape)
    scene = random_scene(law, pos, radius, restitution, spin=spin)
    dt = legacy_dt(scene) if factor is None else factor * time_step_limits(scene).critical
    assert dt > 1.4 * time_step_limits(scene).critical
    with pytest.warns(wd.NumericalSafetyWarning, match="above the stable step of a dense packing"):
        sim = wd.Simulation(scene, device="cpu", allow_overlap=True, dt=dt)
    sim.step(400)
    state = et.equilibrium_state(sim)
    assert state.max_spin > 1e2 and state.rotational_ratio > 1e3 * et.KINETIC_RATIO, state
