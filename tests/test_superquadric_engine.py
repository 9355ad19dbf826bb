"""Superquadrics in the engine: the sphere limit, settling, rolling, free rotation, conservation,
determinism (superquadric issue, VALIDATION.md).

A sphere-limit superquadric (eps1 = eps2 = 1, a = b = c) goes through the superquadric path
(midway point, support points, curvature Hertz radius, angular-momentum rotation), so it must
reproduce the sphere results to the same tolerances as the sphere tests.
"""

import math

import numpy as np
import pytest
from helpers import RIGID, e_star_pair, hertz_impact, legacy_dt, track_contact

import warpdem as wd
from warpdem.simulation import RankPart
from warpdem.scene.bodies import rotation_matrices
from warpdem.scene.packing import random_orientations
from warpdem.shapes.superquadric import shape as sq

G = 9.81


def _ball(scene, positions, r, material, velocities=None, orientations=None):
    """Spheres of radius r added as superquadrics (the sphere limit)."""
    n = len(positions)
    q = random_orientations(n, seed=11) if orientations is None else orientations
    return scene.add_superquadrics(positions, (r, r, r), exponents=(1.0, 1.0), material=material,
                                   orientations=q, velocities=velocities)


def test_sphere_limit_t1_head_on():
    """Chung & Ooi T1 (glass), as in test_contact_chung_ooi, with randomly oriented unit superquadrics."""
    young, nu, rho, r, v = 48e9, 0.20, 2800.0, 0.01, 10.0
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("glass", density=rho, young=young, poisson=nu, friction=0.0, restitution=1.0)
    _ball(scene, [[-r - 2e-5, 0, 0], [r + 2e-5, 0, 0]], r, "glass", velocities=[[v, 0, 0], [-v, 0, 0]])
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.01))
    dmax, fmax, tc = track_contact(sim, 2000, lambda s: float(np.linalg.norm(np.diff(s.positions(), axis=0)) - 2 * r))
    d_th, f_th, t_th = hertz_impact(e_star_pair(young, nu, young, nu), r / 2, rho * 4 / 3 * math.pi * r**3 / 2, 2 * v)
    assert dmax == pytest.approx(d_th, rel=5e-3)
    assert fmax == pytest.approx(f_th, rel=5e-3)
    assert tc == pytest.approx(t_th, rel=5e-3)
    assert np.abs(sim.velocities()[:, 0]) == pytest.approx([v, v], rel=1e-4)
    assert sim.monitor().nonconverged_contacts == 0


def _ball_on_plane(material, r, z0, vz, gravity=(0, 0, 0), wall_friction=0.0, **scene_kw):
    scene = wd.Scene(gravity=gravity, precision="float64", **scene_kw)
    scene.add_material("ball", **material)
    scene.add_material("wall", young=RIGID, poisson=0.3, normal_stiffness=RIGID, friction=wall_friction,
                       restitution=1.0)
    _ball(scene, [[0.0, 0.0, z0]], r, "ball", velocities=[[0.0, 0.0, vz]])
    scene.add_plane((0, 0, 0), (0, 0, 1), "wall")
    return scene


def test_sphere_limit_t2_on_rigid_plane():
    """Chung & Ooi T2 (aluminium) through the exact superquadric-plane contact."""
    young, nu, rho, r, v = 70e9, 0.30, 2699.0, 0.1, 0.2
    scene = _ball_on_plane({"density": rho, "young": young, "poisson": nu, "friction": 0.0, "restitution": 1.0},
                           r, r + 2e-6, -v)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.01))
    dmax, fmax, tc = track_contact(sim, 5000, lambda s: float(s.positions()[0, 2] - r))
    d_th, f_th, t_th = hertz_impact(young / (1 - nu**2), r, rho * 4 / 3 * math.pi * r**3, v)
    assert dmax == pytest.approx(d_th, rel=5e-3)
    assert fmax == pytest.approx(f_th, rel=5e-3)
    assert tc == pytest.approx(t_th, rel=5e-3)


@pytest.mark.parametrize("e_in", [0.3, 0.9])
def test_sphere_limit_t3_restitution(e_in):
    """Chung & Ooi T3 (alumina), unclipped Hertz: the damping mapping restitutes e exactly."""
    r, v = 2.5e-3, 3.9
    scene = _ball_on_plane({"density": 4000.0, "young": 380e9, "poisson": 0.23, "friction": 0.0, "restitution": e_in},
                           r, r + 1e-7, -v, clip_normal_force=False)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.01))
    track_contact(sim, 20000, lambda s: float(s.positions()[0, 2] - r))
    assert sim.velocities()[0, 2] / v == pytest.approx(e_in, abs=5e-3)


def _incline_acceleration(scene, t1=0.05, t2=0.25):
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.1))
    sim.run(duration=t1)
    v1, s1 = sim.velocities()[0, 0], sim.time
    sim.run(duration=t2 - t1)
    return (sim.velocities()[0, 0] - v1) / (sim.time - s1), sim


def _incline_scene(theta):
    scene = wd.Scene(gravity=(G * math.sin(theta), 0.0, -G * math.cos(theta)), precision="float64")
    scene.add_material("ball", density=2500.0, young=1e7, poisson=0.25, restitution=0.3, friction=0.3)
    scene.add_material("wall", young=RIGID, poisson=0.3, friction=0.3, restitution=0.3)
    scene.add_plane((0, 0, 0), (0, 0, 1), "wall")
    return scene


def test_sphere_limit_rolls_down_incline():
    """As test_incline: a sphere rolls at 5/7 g sin(theta) (30 degrees, mu = 0.3)."""
    theta, r = math.radians(30), 0.005
    scene = _incline_scene(theta)
    _ball(scene, [[0.0, 0.0, r]], r, "ball")
    accel, sim = _incline_acceleration(scene)
    assert accel == pytest.approx(5 / 7 * G * math.sin(theta), rel=5e-3)
    slip = sim.velocities()[0, 0] - r * sim.angular_velocities()[0, 1]
    assert abs(slip) < 1e-3 * sim.velocities()[0, 0]


def test_cylinder_rolls_down_incline_with_its_inertia():
    """A cylinder-like superquadric (circular section eps2 = 1, flat ends eps1 = 0.2) lying on its
    side rolls without slip at a = g sin(theta) / (1 + I_axis / (m a^2)), with I_axis and m from
    the closed forms (a solid cylinder would give 2/3 g sin(theta))."""
    theta, radius, half_length = math.radians(20), 0.004, 0.008
    scene = _incline_scene(theta)
    # body z (the axis) along world y: rotate 90 degrees about x
    q = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    scene.add_superquadrics([[0.0, 0.0, radius]], (radius, radius, half_length), exponents=(0.2, 1.0),
                            material="ball", orientations=[q])
    shape = (radius, radius, half_length, 0.2, 1.0)
    inertia = sq.principal_inertia(*shape, density=2500.0)[2]
    mass = 2500.0 * sq.volume(*shape)
    theory = G * math.sin(theta) / (1 + inertia / (mass * radius**2))
    assert 0.6 < theory / (G * math.sin(theta)) < 0.7  # between a hoop (1/2) and a sphere (5/7)
    accel, sim = _incline_acceleration(scene)
    assert accel == pytest.approx(theory, rel=5e-3)
    axis = rotation_matrices(sim.orientations())[0][:, 2]
    assert abs(axis[1]) > 1 - 1e-6  # still rolling about its axis
    assert sim.monitor().nonconverged_contacts == 0


def _settling_scene(shapes, orientations, kn=2e3, rolling_friction=0.3, spacing=0.06, z0=0.03):
    scene = wd.Scene(contact="linear", rolling="constant_torque")
    scene.add_material("m", density=2000.0, normal_stiffness=kn, restitution=0.3, friction=0.5,
                       rolling_friction=rolling_friction)
    for k, (shape, q) in enumerate(zip(shapes, orientations)):
        scene.add_superquadrics([[k * spacing, 0.0, z0]], shape[:3], exponents=shape[3:], material="m",
                                orientations=[q])
    scene.add_plane((0, 0, 0), (0, 0, 1), "m")
    return scene


def test_ellipsoids_settle_on_their_shortest_axis():
    """Ellipsoids dropped in random orientations end with the shortest axis (body z) vertical, at
    the height the support function gives less the static overlap m g / kn. A little rolling
    resistance dissipates the rocking (rolling without slip does no work); it also allows a
    residual tilt up to mu_r R* / (a^2/c - c), about 1 degree here."""
    shape = (0.02, 0.015, 0.01, 1.0, 1.0)
    kn = 5e3
    scene = _settling_scene([shape] * 4, random_orientations(4, seed=5), kn=kn, rolling_friction=0.02,
                            spacing=0.15, z0=0.025)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.3))
    sim.run(duration=3.0)
    rot = rotation_matrices(sim.orientations())
    assert np.all(np.abs(rot[:, 2, 2]) > math.cos(math.radians(1.5))), rot[:, 2, 2]
    mass = sim.masses()
    for k in range(4):
        h = sq.support_distance(rot[k].T @ np.array([0.0, 0.0, -1.0]), *shape)[0]
        assert sim.positions()[k, 2] == pytest.approx(h - mass[k] * G / kn, abs=1e-7)
    assert sim.kinetic_energy() < 1e-8 * mass.sum() * G * 0.02


def test_near_cube_rests_stably_on_a_plane():
    """A near-cube (eps = 0.2) dropped slightly tilted settles on a face and stays: no drift, no
    growth of the residual motion. The residual is a bounded rocking of about 1e-5 rad at the
    contact frequency (the single contact point jumps between the corners of the face as the tilt
    changes sign; docs/physics.md), in float32 and float64 alike."""
    a = 0.01
    tilt = [math.cos(0.05), math.sin(0.05) * 0.6, math.sin(0.05) * 0.8, 0.0]
    scene = _settling_scene([(a, a, a, 0.2, 0.2)], [tilt], kn=1e4, z0=0.02)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.3))
    sim.run(duration=0.5)
    x_mid, ke_mid = sim.positions()[0], sim.kinetic_energy()
    for _ in range(4):
        sim.run(duration=0.25)
        assert sim.kinetic_energy() <= 1.01 * ke_mid  # no jitter growth
    x_end = sim.positions()[0]
    mass = sim.masses()[0]
    assert ke_mid < 1e-5 * mass * G * a  # the residual motion is small
    assert np.linalg.norm(x_end[:2] - x_mid[:2]) < 1e-6  # no drift over one second
    rot = rotation_matrices(sim.orientations())[0]
    assert np.abs(rot[2]).max() > math.cos(math.radians(0.01))  # a body axis vertical: on a face
    assert x_end[2] == pytest.approx(a - mass * G / 1e4, abs=1e-6)


def test_torque_free_rotation():
    """A free asymmetric superquadric keeps its angular momentum exactly (L is the integrator's
    variable and no torque acts) and its energy to O(dt^2); a symmetric top precesses at
    Omega = L / I_1 about L."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("m", density=1000.0, young=1e7, poisson=0.3)
    scene.add_superquadrics([[0, 0, 0]], (0.03, 0.02, 0.01), exponents=(0.6, 0.8), material="m",
                            angular_velocities=[[3.0, 1.0, 20.0]], orientations=random_orientations(1, 2))
    scene.add_superquadrics([[1, 0, 0]], (0.02, 0.02, 0.01), exponents=(0.6, 0.8), material="m",
                            angular_velocities=[[5.0, 0.0, 2.0]])
    sim = wd.Simulation(scene, device="cpu", dt=2e-4)
    l0, e0 = sim.angular_momenta(), sim.kinetic_energy()
    sim.run(duration=2.0)
    assert np.array_equal(sim.angular_momenta(), l0)
    assert sim.kinetic_energy() == pytest.approx(e0, rel=1e-6)
    # symmetric top (I1 = I2): the symmetry axis turns about L at |L| / I1
    inertia = sq.principal_inertia(0.02, 0.02, 0.01, 0.6, 0.8, density=1000.0)
    rate = np.linalg.norm(l0[1]) / inertia[0]
    axis_start = np.array([0.0, 0.0, 1.0])
    axis_end = rotation_matrices(sim.orientations())[1][:, 2]
    l_hat = l0[1] / np.linalg.norm(l0[1])
    def azimuth(v):  # noqa: E306
        u = v - (v @ l_hat) * l_hat
        e1 = np.cross(l_hat, [0.0, 1.0, 0.0])
        return math.atan2(np.cross(e1, u) @ l_hat, e1 @ u)
    turned = (azimuth(axis_end) - azimuth(axis_start)) % (2 * math.pi)
    assert turned == pytest.approx((rate * sim.time) % (2 * math.pi), abs=1e-4)


def _cluster(precision="float64", friction=0.5, n=4, seed=1):
    """Superquadrics and spheres on a loose lattice with random velocities, zero gravity."""
    rng = np.random.default_rng(seed)
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision)
    scene.add_material("m", density=2000.0, young=1e8, poisson=0.3, friction=friction, restitution=0.6)
    pos = wd.packing.lattice_positions((0, 0, 0), (n * 0.025,) * 3, 0.025, jitter=0.002, seed=seed)
    half = len(pos) // 2
    scene.add_spheres(pos[:8], 0.009, "m", velocities=rng.normal(0, 0.3, (8, 3)))
    scene.add_superquadrics(pos[8:half], (0.011, 0.008, 0.007), exponents=(0.4, 0.7), material="m",
                            orientations=random_orientations(half - 8, seed), velocities=rng.normal(0, 0.3, (half - 8, 3)),
                            angular_velocities=rng.normal(0, 20, (half - 8, 3)))
    scene.add_superquadrics(pos[half:], (0.009, 0.009, 0.009), exponents=(1.0, 1.0), material="m",
                            orientations=random_orientations(len(pos) - half, seed + 1),
                            velocities=rng.normal(0, 0.3, (len(pos) - half, 3)))
    return scene


def _total_angular_momentum(sim):
    x, v, m = sim.positions(), sim.velocities(), sim.masses()
    return (np.cross(x, m[:, None] * v) + sim.angular_momenta()).sum(axis=0)


def test_collisions_conserve_momentum_and_angular_momentum():
    """Pair forces are computed once in a canonical order, so they are equal and opposite to the
    last bit; with torques from the common contact point, total linear and angular momentum
    (orbital x_{n+1} x m v_{n+1/2} plus spin) are conserved to round-off."""
    scene = _cluster()
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene))
    p0, l0 = (sim.masses()[:, None] * sim.velocities()).sum(axis=0), _total_angular_momentum(sim)
    scale_p = (sim.masses()[:, None] * np.abs(sim.velocities())).sum()
    e0 = sim.kinetic_energy()
    sim.run(duration=0.1)
    assert sim.kinetic_energy() < 0.9 * e0  # they collided (restitution 0.6)
    p1 = (sim.masses()[:, None] * sim.velocities()).sum(axis=0)
    assert np.abs(p1 - p0).max() < 1e-12 * scale_p
    scale_l = np.abs(np.cross(sim.positions(), sim.masses()[:, None] * sim.velocities())).sum()
    assert np.abs(_total_angular_momentum(sim) - l0).max() < 1e-10 * scale_l
    assert sim.monitor().nonconverged_contacts == 0


def test_superquadric_runs_are_bitwise_reproducible(monkeypatch):
    """Same scene, same bits (float32, friction, warm starts and springs carried over rebuilds);
    a list that starts too small regrows without changing a bit; and the pair pass gives the same
    bits with several threads per row (3 threads, each every third entry) and with the entries to
    solve compacted into a work list (the GPU layout, here on the CPU; also with its register cap
    option, which only CUDA applies, and split into a midway and a finishing kernel; on CUDA the
    split agrees only to round-off, measured on an H100)."""
    work_counts = []  # the split solve's (stage 1, stage 2) pair counts half way, in the collisions

    def run(pair_threads=None, **kw):  # noqa: E306
        scene = _cluster(precision="float32")
        sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene), **kw)
        sim.solver.pair_threads_per_row = pair_threads
        sim.solver._invalidate()
        steps = int(round(0.1 / sim.dt))
        sim.run(steps=steps // 2)  # (two runs: the same bits as one, see Solver.clock)
        work_counts.append(sim.solver.neighbors.pair_work_count.numpy().copy())
        sim.run(steps=steps - steps // 2)
        return sim
    a, b, small, threads = run(), run(), run(neighbor_capacity=1), run(pair_threads=3)
    compacted, compacted_small = run(pair_threads=0), run(neighbor_capacity=1, pair_threads=0)
    from warpdem.engine.tuning import ENVIRONMENT_VARIABLE

    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "pair_max_registers=96")  # a CUDA option: compiles, changes nothing
    capped = run(pair_threads=0)
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "split_pair_solve=1")  # midway and finish as two kernels
    split, split_small = run(pair_threads=0), run(neighbor_capacity=1, pair_threads=0)
    monkeypatch.delenv(ENVIRONMENT_VARIABLE)
    assert capped.solver.tuning.pair_max_registers == 96
    work_count, finish_count = work_counts[-2]  # the split run's
    assert 0 < finish_count < work_count  # stage 2 ran, on fewer pairs than stage 1
    assert a.solver.rebuild_count > 2
    assert a.solver.neighbors.count.numpy().max() > 3  # rows longer than the stride
    assert compacted.solver.neighbors.pair_work_count.numpy()[0] > 0  # the work list was used
    for other in (b, small, threads, compacted, compacted_small, capped, split, split_small):
        assert np.array_equal(a.positions(), other.positions())
        assert np.array_equal(a.orientations(), other.orientations())
        assert np.array_equal(a.angular_momenta(), other.angular_momenta())


@pytest.mark.slow
def test_solver_study_settings_reach_the_kernels():
    """The solver study (examples/studies/superquadric_solver.py) sets compile-time constants and
    rebuilds the kernels: a loose midway tolerance must change the solve (it once timed the default
    solver under every tolerance, because a cached factory kept the old functions)."""
    import importlib.util
    import pathlib

    from warpdem.apps.bench import bench_scene

    path = pathlib.Path(__file__).parents[1] / "examples" / "studies" / "superquadric_solver.py"
    spec = importlib.util.spec_from_file_location("superquadric_solver_study", path)
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    scene, settle = bench_scene(64, shape="ellipsoid")
    sim = wd.Simulation(scene, safety_warnings=False)
    sim.run(duration=settle)
    bed, dt = sim.current_scene(), sim.dt
    evaluations = {}
    try:
        for tolerance in (1e-5, 1e-3):
            study.configure(**{**study.DEFAULT, "midway_tolerance": tolerance})
            run = wd.Simulation(bed, dt=dt, allow_overlap=True, safety_warnings=False)
            run.step(8)
            counts = run.contacts()["solver_evaluations"]
            evaluations[tolerance] = counts[counts > 0].mean()
    finally:
        study.configure(**study.DEFAULT)
    assert evaluations[1e-3] < 0.9 * evaluations[1e-5], evaluations


def test_a_cluster_in_another_particle_order_follows_the_original_bitwise(monkeypatch):
    """A superquadric pair is solved once, from the side of its lower id in the whole scene
    (``Simulation(part=RankPart(global_ids=...))``, as an MPI rank's local part of a scene has them): the cluster
    with its particles given in another order, rows sorted by those ids, follows the original
    bitwise (float64, friction, warm starts over rebuilds)."""
    import copy

    from warpdem.engine.tuning import ENVIRONMENT_VARIABLE
    from warpdem.scene.scene import Particles

    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "rows_by_id=1")
    scene = _cluster()
    p = scene.particles
    order = np.random.default_rng(5).permutation(p.count)
    moved = copy.deepcopy(scene)
    moved.particles = Particles()
    moved.particles.append(p.position[order], p.velocity[order], p.angular_velocity[order], p.radius[order],
                           p.material[order], p.shape[order], p.orientation[order])
    original = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene), safety_warnings=False)
    shuffled = wd.Simulation(moved, device="cpu", dt=legacy_dt(scene), safety_warnings=False, part=RankPart(global_ids=order))
    original.run(duration=0.1)
    shuffled.run(duration=0.1)
    assert original.solver.rebuild_count > 2 and original.kinetic_energy() < 0.9 * _cluster_energy()
    for name in ("positions", "velocities", "angular_momenta", "orientations"):
        assert np.array_equal(getattr(shuffled, name)(), getattr(original, name)()[order]), name


def _cluster_energy():
    return wd.Simulation(_cluster(), device="cpu", safety_warnings=False).kinetic_energy()
