"""Dense packings stay at rest at the default time step: a pre-stressed FCC lattice (Z = 12, the
densest coordination) perturbed by 1e-6 rad/s does not spin itself up, for every law, damping,
rolling model and precision; a step above the critical one (warpdem.timestep) does, and the
safety report says so before the run."""

import warnings

import numpy as np
import pytest

import warpdem as wd
from warpdem.timestep import time_step_limits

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
    from warpdem import element_tests as et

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
