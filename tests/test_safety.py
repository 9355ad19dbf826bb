"""The numerical-safety report: its collision estimates against simulated collisions, and each
finding (too few steps per contact, large overlaps, float32 resolution, energy from nowhere,
list regrowth) raised where it should be and not elsewhere."""

import warnings

import numpy as np
import pytest
from helpers import legacy_dt

import warpdem as wd
from warpdem.safety import OVERLAP_LIMIT


def _impact(speed, young=1e7, precision="float64", dt_factor=0.05, restitution=1.0, offset=(0.0, 0.0, 0.0)):
    """One sphere (r = 5 mm) flying at ``speed`` onto a wall, no gravity."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision=precision)
    scene.add_material("glass", density=2500.0, young=young, poisson=0.3, friction=0.0, restitution=restitution)
    o = np.asarray(offset)
    scene.add_spheres([o + [0.0, 0.0, 0.0052]], 0.005, "glass", velocities=[[0.0, 0.0, -speed]])
    scene.add_plane(o, (0, 0, 1), "glass")
    scene.set_domain(o - 0.02, o + 0.02)
    return scene


def test_collision_estimates_match_a_simulated_impact():
    """The Hertz estimates of the report (contact duration, largest overlap) for the scene's
    fastest collision equal those of an elastic impact simulated with 100+ steps per contact."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        scene = _impact(1.0)
        sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.02), block_steps=1)
    report = sim.safety_report()
    assert report.impact_speed == pytest.approx(2.0)  # twice the fastest particle (a pair could meet head-on)
    # the wall contact at 1 m/s: rescale the report's pair-or-wall worst case to the wall at v = 1
    from warpdem.safety import _collision

    e_star = 1e7 / (2 * (1 - 0.09))
    mass = 2500 * 4 / 3 * np.pi * 0.005**3
    duration, overlap = _collision("hertz_mindlin", e_star, mass, 0.005, 1.0)
    touching, deepest, steps = False, 0.0, 0
    for _ in range(20000):
        sim.step(1)
        c = sim.contacts()
        if len(c["i"]):
            touching = True
            steps += 1
            deepest = max(deepest, c["overlap"][0])
        elif touching:
            break
    assert steps * sim.dt == pytest.approx(duration, rel=0.02)
    assert deepest == pytest.approx(overlap, rel=0.01)
    assert steps > 100


def test_too_few_steps_per_contact_and_large_overlaps_are_found():
    with pytest.warns(wd.NumericalSafetyWarning, match="fewer than 10"):
        sim = wd.Simulation(_impact(50.0, young=1e9), device="cpu", dt_factor=0.5)
    report = sim.safety_report()
    assert report.steps_per_contact < 10 and "lower dt" in report.findings[0]
    with pytest.warns(wd.NumericalSafetyWarning, match="would overlap"):
        sim = wd.Simulation(_impact(20.0, young=1e5), device="cpu", dt_factor=0.01)
    assert sim.safety_report().expected_overlap_ratio > OVERLAP_LIMIT


def test_a_gentle_scene_has_no_findings():
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)
        sim = wd.Simulation(_impact(0.5, young=1e8), device="cpu")
    report = sim.safety_report()
    assert report.findings == [] and "no findings" in str(report)


def test_float32_resolution_far_from_the_origin():
    """1 mm-scale contacts 1 km from the origin: float32 resolves 6e-5 m there, far coarser than a
    resting overlap; float64 does not."""
    with pytest.warns(wd.NumericalSafetyWarning, match="float32 resolves positions"):
        sim = wd.Simulation(_impact(0.1, offset=(1000.0, 0.0, 0.0), precision="float32"), device="cpu")
    assert sim.safety_report().position_resolution > 5e-5
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)
        wd.Simulation(_impact(0.1, offset=(1000.0, 0.0, 0.0), precision="float64"), device="cpu")


def test_energy_from_nowhere_is_reported():
    """Two spheres created overlapping by 40 % (allowed on purpose) fly apart with energy no source
    supplied: the monitor says so, once."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision="float64")
    scene.add_material("glass", density=2500.0, young=1e7, poisson=0.3, friction=0.0, restitution=1.0)
    scene.add_spheres([[0.0, 0.0, 0.0], [0.006, 0.0, 0.0]], 0.005, "glass", velocities=[[1e-3, 0, 0], [0, 0, 0]])
    scene.set_domain((-0.05, -0.05, -0.05), (0.05, 0.05, 0.05))
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True, safety_warnings=False)
    sim.step(2000)
    with pytest.warns(wd.NumericalSafetyWarning, match="gained .* without a source"):
        sim.monitor()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sim.monitor()
    assert not [w for w in caught if "without a source" in str(w.message)]


def test_a_closed_scene_under_gravity_does_not_warn():
    """A pile falling and settling in a box gains kinetic energy from gravity only: no warning."""
    from test_checkpoint import _pile

    sim = wd.Simulation(_pile(), device="cpu")
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)
        for _ in range(6):
            sim.step(500)
            sim.monitor()


def test_frequent_list_regrowth_is_reported():
    from test_checkpoint import _pile

    # a packing compacted by growing the radii (and a list started far too small) keeps regrowing
    sim = wd.Simulation(_pile(), device="cpu", neighbor_capacity=1, safety_warnings=False)
    sim.step(2000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)  # the overlaps the growth makes
        for _ in range(6):
            sim.scale_radii(1.2)
            sim.step(50)
    assert sim.solver.regrowths > 2
    with pytest.warns(wd.NumericalSafetyWarning, match="regrew"):
        sim.monitor()


def _bounce(restitution, clip=True, law="hertz_mindlin"):
    """The restitution of one simulated sphere-wall impact at 1 m/s."""
    scene = wd.Scene(gravity=(0.0, 0.0, 0.0), precision="float64", contact=law, clip_normal_force=clip)
    scene.add_material("glass", density=2500.0, young=1e9, poisson=0.3, friction=0.0, restitution=restitution,
                       normal_stiffness=5e6)
    scene.add_spheres([[0.0, 0.0, 0.00501]], 0.005, "glass", velocities=[[0.0, 0.0, -1.0]])
    scene.add_plane((0, 0, 0), (0, 0, 1), "glass")
    scene.set_domain((-0.1,) * 3, (0.1,) * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
        sim = wd.Simulation(scene, device="cpu", dt_factor=0.01)  # converged to 1e-3 at e = 0.01
    touched = False
    while True:
        sim.step(10)
        if len(sim.contacts()["i"]):
            touched = True
        elif touched:
            return sim.velocities()[0, 2], sim


@pytest.mark.parametrize("law", ["hertz_mindlin", "linear"])
def test_restitution_extremes_are_exact_or_reported(law):
    """e = 0.999 restitutes 0.999. e = 0.01 with the force clipped at zero restitutes 0.17: the
    report says so and gives its floor; a request the clipped law can meet (e = 0.3) gets the value
    to ask for instead, and asking for it gives 0.3; unclipped, e = 0.01 is exact."""
    from warpdem.safety import effective_restitution, restitution_to_request

    e, sim = _bounce(0.999, law=law)
    assert e == pytest.approx(0.999, abs=2e-4)
    assert not sim.safety_report().findings
    e, sim = _bounce(0.01, law=law)
    assert e == pytest.approx(effective_restitution(law, 0.01), abs=1e-3) and e > 0.15
    assert any("cannot restitute less than" in f for f in sim.safety_report().findings)
    e, sim = _bounce(0.3, law=law)
    ask = restitution_to_request(law, 0.3)
    assert ask < 0.3 and any(f"request restitution = {ask:.4g}" in f for f in sim.safety_report().findings)
    assert _bounce(ask, law=law)[0] == pytest.approx(0.3, abs=2e-3)
    assert _bounce(0.01, clip=False, law=law)[0] == pytest.approx(0.01, abs=2e-3)


def test_a_resting_contact_far_from_the_origin_is_warned_and_really_off():
    """A sphere resting on a wall 1 m up: in float32 its 1.8 um overlap spans 15 spacings of the
    coordinate, the report warns (fewer than 30), and the overlap is indeed off by percents (up to
    a few spacings: 0.7 here, 2.7 with e = 0.3); in float64 it is exact and nothing is said."""
    import math

    def rest(precision):
        scene = wd.Scene(gravity=(0.0, 0.0, -9.81), precision=precision)
        scene.add_material("m", density=2500.0, young=1e7, poisson=0.3, friction=0.0, restitution=0.6)
        scene.add_spheres([[0.0, 0.0, 1.002]], 0.002, "m")
        scene.add_plane((0, 0, 1.0), (0, 0, 1), "m")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", wd.NumericalSafetyWarning)
            sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
        sim.run(duration=0.3)
        mass = 2500 * 4 / 3 * math.pi * 0.002**3
        expected = (3 * mass * 9.81 / (4 * 1e7 / (2 * (1 - 0.09)) * math.sqrt(0.002))) ** (2 / 3)
        return sim.contacts()["overlap"][0] / expected - 1, [str(w.message) for w in caught]

    error, warned = rest("float32")
    assert any("of a particle resting under its own weight" in w for w in warned) and abs(error) > 0.02
    error, warned = rest("float64")
    assert not any("resolves positions" in w for w in warned) and abs(error) < 1e-6


def test_a_particle_fast_enough_to_cross_a_mesh_in_a_step_is_found():
    """A mesh is a surface: a sphere moving more than half its radius per step can step through a
    triangle. The report says so for a scene with a mesh, not for the same scene with a plane."""
    from warpdem.walls.mesh.shapes import rectangle

    def scene(mesh):
        s = wd.Scene(gravity=(0.0, 0.0, 0.0), precision="float64")
        s.add_material("m", density=2500.0, young=1e9, poisson=0.3, friction=0.0, restitution=0.6)
        s.add_spheres([[0.5, 0.5, 0.01]], 0.001, "m", velocities=[[0.0, 0.0, -600.0]])
        if mesh:
            v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
            s.add_mesh(v, "m", triangles=t)
        else:
            s.add_plane((0, 0, 0), (0, 0, 1), "m")
        return s

    with pytest.warns(wd.NumericalSafetyWarning, match="can pass through a mesh"):
        wd.Simulation(scene(True), device="cpu")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", wd.NumericalSafetyWarning)
        wd.Simulation(scene(False), device="cpu")
    assert not [w for w in caught if "pass through a mesh" in str(w.message)]


def test_a_list_growing_past_the_free_memory_is_refused(monkeypatch):
    """A regrowth that the device's free memory could not hold raises SimulationError naming the
    capacity, the memory and the remedies (instead of an allocation failure); with the memory the
    system reports, the same run regrows."""
    from test_checkpoint import _pile

    import warpdem.engine.solver as solver_module
    from warpdem.engine.capacity import available_memory

    assert available_memory("cpu") is None or available_memory("cpu") > 0
    sim = wd.Simulation(_pile(), device="cpu", neighbor_capacity=1, safety_warnings=False)
    assert sim.solver.neighbors.capacity > 1  # the start regrew it, through the real memory figure
    grown = sim.solver.neighbors
    assert grown.list_bytes(2 * grown.capacity) == 2 * grown.list_bytes(grown.capacity) > 0
    monkeypatch.setattr(solver_module, "available_memory", lambda device: 1000)
    with pytest.raises(wd.SimulationError, match="must grow to .* GiB free on cpu.*thinner skin"):
        wd.Simulation(_pile(), device="cpu", neighbor_capacity=1, safety_warnings=False)


def test_a_mesh_candidate_list_growing_past_the_free_memory_is_refused(monkeypatch):
    """A large sphere on a floor of 5000 small triangles needs more candidates than the initial
    8: with 16 B 'free' (its one row of ~60 int32 needs more) the regrowth is refused with the
    remedy (coarsen the mesh); with the system's figure it regrows."""
    import warpdem.engine.solver as solver_module
    from warpdem.walls.mesh.shapes import rectangle

    def scene():
        s = wd.Scene(precision="float64")
        s.add_material("glass", density=2500.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.5)
        s.add_spheres([[0.5, 0.5, 0.05 - 1e-5]], 0.05, "glass")
        v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (50, 50))
        s.add_mesh(v, "glass", triangles=t)
        return s

    grown = wd.Simulation(scene(), device="cpu", allow_overlap=True, safety_warnings=False)
    assert grown.solver.neighbors.mesh_capacity > 8
    monkeypatch.setattr(solver_module, "available_memory", lambda device: 16)
    with pytest.raises(wd.SimulationError, match="mesh-candidate list must grow.*coarsen it"):
        wd.Simulation(scene(), device="cpu", allow_overlap=True, safety_warnings=False)


def _funnel(faces, friction=0.5):
    """A sphere (r = 1 cm) dropped on the axis of an inverted pyramid of ``faces`` triangles
    (rim 0.1 m wide and high): at rest it touches every face once."""
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=2500.0, young=1e8, poisson=0.3, friction=friction, restitution=0.5)
    angles = 2 * np.pi * np.arange(faces) / faces
    rim = np.column_stack([0.1 * np.cos(angles), 0.1 * np.sin(angles), np.full(faces, 0.1)])
    vertices = np.vstack([[0.0, 0.0, 0.0], rim])
    triangles = [[0, 1 + k, 1 + (k + 1) % faces] for k in range(faces)]
    scene.add_mesh(vertices, "glass", triangles=np.array(triangles))
    tilt = np.arctan(1.0 / np.cos(np.pi / faces))  # of a face from horizontal
    scene.add_spheres([[0.0, 0.0, 0.01 / np.cos(tilt) + 1e-3]], 0.01, "glass")  # 1 mm above its rest
    scene.set_domain((-0.12, -0.12, -0.01), (0.12, 0.12, 0.12))
    return scene


@pytest.mark.parametrize("faces", [4, 6])
def test_more_mesh_contacts_than_history_slots_are_reported(faces):
    """A sphere in a funnel of 6 faces has 6 mesh contacts, 2 more than its history slots: the
    monitor warns; in a funnel of 4 faces, or without friction (no history), it does not."""
    from warpdem.walls.mesh.kernels import MESH_SLOTS

    for friction in (0.5, 0.0):
        sim = wd.Simulation(_funnel(faces, friction), device="cpu", allow_overlap=True)
        sim.step(4000)
        assert (sim.contacts()["mesh"] >= 0).sum() == faces
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", wd.NumericalSafetyWarning)
            sim.monitor()
        slots = [w for w in caught if "history" in str(w.message)]
        assert len(slots) == (faces > MESH_SLOTS and friction > 0), [str(w.message) for w in caught]


def test_the_restitution_advice_says_what_step_it_needs():
    """Asking e = 0.3 (clipped: 0.397) is answered with the value to request, 0.1653, whose
    stronger damping lowers the dense-packing limit: at a dt stable for 0.3 but not for 0.1653 the
    advice names the step it needs (below the present one), so it never advises a setting that is
    unstable at the run's dt (and says that the default step follows a changed e by itself)."""
    from warpdem.contact.timestep import time_step_limits

    def scene(e):
        s = wd.Scene(gravity=(0.0, 0.0, 0.0))
        s.add_material("sand", density=2650.0, young=7e10, poisson=0.3, friction=0.5, restitution=e)
        s.add_spheres([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], 0.002, "sand")
        return s

    asked, needed = time_step_limits(scene(0.3)).critical, time_step_limits(scene(0.1653)).critical
    assert needed < 0.9 * asked
    with pytest.warns(wd.NumericalSafetyWarning, match="request restitution = 0.1653 for 0.3 with dt <= "):
        sim = wd.Simulation(scene(0.3), device="cpu", dt=0.99 * asked)
    advice = next(f for f in sim.safety_report().findings if "request restitution" in f)
    assert float(advice.split("with dt <= ")[1].split(" s")[0]) == pytest.approx(needed, rel=1e-3)
    assert "the default step follows by itself" in advice
    with pytest.warns(wd.NumericalSafetyWarning, match="request restitution") as caught:
        wd.Simulation(scene(0.3), device="cpu", dt=0.99 * needed)  # stable for both: nothing to add
    assert all("with dt <=" not in str(w.message) for w in caught if "request restitution" in str(w.message))
