"""Triangle-mesh walls in whole runs: a flat mesh is the plane it lies in (face, edge and corner
contacts, tangential history across edges), ridges and grooves touch as the planes they are made
of, moving and turning meshes, per-mesh loads, list regrowth, restarts, scene files, errors."""

import numpy as np
import pytest

import warpdem as wd
from warpdem.scene.packing import lattice_positions, uniform_radii
from warpdem.scene.toml import scene_from_dict
from warpdem.walls.mesh.io import placement_matrix
from warpdem.walls.mesh.shapes import merge, rectangle, write_mesh


def _scene(precision="float64", gravity=(0.0, 0.0, -9.81)):
    scene = wd.Scene(gravity=gravity, precision=precision)
    scene.add_material("glass", density=2500.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.5)
    return scene


def _rolling_spheres(scene, count=6, seed=0):
    """Spheres resting on z = 0, sliding and spinning in random directions (so each crosses many
    triangle edges and corners of a fine floor mesh)."""
    rng = np.random.default_rng(seed)
    r = 0.01
    x = np.column_stack([0.3 + 0.4 * rng.random(count), 0.3 + 0.4 * rng.random(count),
                         np.full(count, r * (1 - 1e-4))])
    heading = rng.uniform(0, 2 * np.pi, count)
    v = 0.6 * np.column_stack([np.cos(heading), np.sin(heading), np.zeros(count)])
    w = rng.uniform(-30, 30, (count, 3))
    scene.add_spheres(x, r, "glass", velocities=v, angular_velocities=w)
    return scene


def _floor_mesh(scene, divisions=(9, 7), transform=None):
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), divisions)
    return scene.add_mesh(v, "glass", triangles=t, transform=transform)


def _run(scene, steps, **kwargs):
    sim = wd.Simulation(scene, device="cpu", dt=5e-5, allow_overlap=True, **kwargs)
    sim.step(steps)
    return sim


def _states(sim):
    return [sim.positions(), sim.velocities(), sim.angular_velocities()]


def _assert_same_motion(a, b, rtol):
    """Positions, velocities and angular velocities agree to ``rtol`` of their largest value
    (speeds of at least 0.1 m/s and 10 rad/s: at rest, of the motion before)."""
    for x, y, floor in zip(_states(a), _states(b), (0.0, 0.1, 10.0)):
        np.testing.assert_allclose(x, y, rtol=0, atol=rtol * max(np.abs(y).max(), floor))


def test_flat_mesh_is_the_plane_it_lies_in():
    """Spheres sliding, spinning and bouncing across a 126-triangle floor move as on the plane
    z = 0: the same normal and tangential forces through every face, edge and corner they cross,
    one contact each (the spring carried from triangle to triangle)."""
    on_plane = _rolling_spheres(_scene())
    on_plane.add_plane((0, 0, 0), (0, 0, 1), "glass")
    on_mesh = _rolling_spheres(_scene())
    _floor_mesh(on_mesh)
    plane, mesh = _run(on_plane, 8000), _run(on_mesh, 8000)
    travelled = np.linalg.norm(mesh.positions()[:, :2] - on_mesh.particles.position[:, :2], axis=1)
    assert travelled.min() > 0.12  # more than one triangle (0.11 x 0.14 m) each
    contacts = mesh.contacts()
    assert (contacts["mesh"] == 0).sum() == 6 and np.bincount(contacts["i"], minlength=6).tolist() == [1] * 6
    # the two runs differ by the closest point's rounding on the face (a few ulps of the positions)
    _assert_same_motion(mesh, plane, 1e-9)
    np.testing.assert_allclose(mesh.contacts()["normal_force"], plane.contacts()["normal_force"], rtol=1e-7)


def test_float32_flat_mesh_and_a_rotated_incline():
    """The same in float32 on an incline (a mesh turned 20 degrees about y, the plane along it):
    spheres thrown across it slide, then roll down (a = 5/7 g sin 20 deg) across edges. Agreement
    to float32 rounding of the rotated corners."""
    angle = np.radians(20.0)
    q = (np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0)
    normal = (np.sin(angle), 0.0, np.cos(angle))
    rotation = {"rotation": q}

    def incline(mesh):
        scene = _scene("float32", gravity=(0.0, 0.0, -9.81))
        r = 0.01
        x0 = np.array([[0.3, 0.5, r], [0.5, 0.3, r], [0.6, 0.6, r]])  # on the unrotated floor ...
        rot = placement_matrix(rotation=q)[:3, :3]
        v0 = np.array([[0.3, 0.1, 0.0], [0.0, 0.4, 0.0], [-0.2, -0.2, 0.0]])
        scene.add_spheres(x0 @ rot.T, r, "glass", velocities=v0 @ rot.T)  # ... turned with it
        if mesh:
            _floor_mesh(scene, transform=rotation)
        else:
            scene.add_plane((0, 0, 0), normal, "glass")
        return scene

    plane, mesh = _run(incline(False), 10000), _run(incline(True), 10000)
    travelled = np.linalg.norm(mesh.positions() - mesh.scene.particles.position, axis=1)
    assert travelled.min() > 0.12 and (mesh.positions() @ np.array(normal) > 0).all()  # across triangles, on top
    _assert_same_motion(mesh, plane, 2e-4)


def test_rolling_across_a_shared_edge_feels_no_bump():
    """A sphere rolling across edges of a floor mesh (where its triangle changes) feels, at every
    step checked, the normal force and overlap it feels on the plane: one contact, no bump."""

    def rolling(mesh):
        scene = _scene()
        r = 0.01
        scene.add_spheres([[0.2, 0.15, r - 5e-6]], r, "glass", velocities=[[0.3, 0.4, 0.0]],
                          angular_velocities=[[-0.4 / r, 0.3 / r, 0.0]])
        if mesh:
            _floor_mesh(scene, divisions=(4, 4))
        else:
            scene.add_plane((0, 0, 0), (0, 0, 1), "glass")
        return wd.Simulation(scene, device="cpu", dt=5e-5, allow_overlap=True, block_steps=10)

    runs = rolling(False), rolling(True)
    forces = [[], []]
    for _ in range(800):
        for sim, f in zip(runs, forces):
            sim.step(10)
            c = sim.contacts()
            assert len(c["i"]) == 1
            f.append([c["normal_force"][0], c["overlap"][0]])
    assert (runs[1].positions()[0, :2] > [0.26, 0.26]).all()  # it crossed the edges x = 0.25 and y = 0.25
    np.testing.assert_allclose(forces[1], forces[0], rtol=1e-9)
    weight = 2500.0 * 4 / 3 * np.pi * 0.01**3 * 9.81
    np.testing.assert_allclose(np.array(forces[1])[-100:, 0], weight, rtol=1e-5)  # at rest vertically by then


def _ridge(scene, half_angle, concave):
    """Two long triangles strips meeting along the x axis at z = 0, each rising (concave) or
    falling (convex) by ``half_angle`` from horizontal away from the edge."""
    s = -1.0 if not concave else 1.0
    dy, dz = np.cos(half_angle), s * np.sin(half_angle)
    left = rectangle((-0.5, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, dy, dz), (3, 2))
    right = rectangle((-0.5, 0.0, 0.0), (0.0, -dy, dz), (1.0, 0.0, 0.0), (2, 3))
    v, t = merge(left, right)
    scene.add_mesh(v, "glass", triangles=t)


def test_a_sphere_on_a_convex_ridge_touches_it_once():
    """On the edge of a roof (two faces falling 30 degrees away) a sphere rests on the edge: one
    contact carrying the weight, not two."""
    scene = _scene()
    r = 0.01
    scene.add_spheres([[0.1, 0.0, r - 1e-6]], r, "glass")
    _ridge(scene, np.radians(30.0), concave=False)
    sim = _run(scene, 20000)
    c = sim.contacts()
    assert len(c["i"]) == 1
    weight = 2500.0 * 4 / 3 * np.pi * r**3 * 9.81
    np.testing.assert_allclose(c["normal_force"][0], weight, rtol=1e-6)
    np.testing.assert_allclose(c["normal"][0], [0, 0, -1], atol=1e-9)


def test_a_groove_holds_a_sphere_as_its_two_planes_do():
    """In a 90-degree V groove a sphere touches both faces: two contacts, the same forces and
    motion as with the two planes (a sphere dropped off-centre, rocking to rest)."""
    r = 0.01

    def groove(mesh):
        scene = _scene()
        scene.add_spheres([[0.1, 0.003, 0.02]], r, "glass")
        if mesh:
            _ridge(scene, np.radians(45.0), concave=True)
        else:
            h = np.sqrt(0.5)
            scene.add_plane((0, 0, 0), (0, h, h), "glass")
            scene.add_plane((0, 0, 0), (0, -h, h), "glass")
        return scene

    planes, mesh = _run(groove(False), 30000), _run(groove(True), 30000)
    c = mesh.contacts()
    assert len(c["i"]) == 2 and set(c["mesh"].tolist()) == {0}
    _assert_same_motion(mesh, planes, 1e-9)
    np.testing.assert_allclose(np.sort(c["normal_force"]), np.sort(planes.contacts()["normal_force"]), rtol=1e-7)


def test_a_moving_floor_is_a_moving_plane_and_its_load_is_reported():
    """A mesh floor rising at 0.05 m/s lifts spheres exactly as a plane with that velocity does;
    mesh_loads gives the force on it (minus the contacts' sum) and its moment about the pivot."""

    def lift(mesh):
        scene = _scene()
        xy = np.stack(np.meshgrid(np.linspace(0.2, 0.8, 4), np.linspace(0.25, 0.75, 3)), axis=-1).reshape(-1, 2)
        scene.add_spheres(np.column_stack([xy, np.full(len(xy), 0.0101)]), 0.01, "glass")
        if mesh:
            v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (5, 5))
            scene.add_mesh(v, "glass", triangles=t, velocity=(0.0, 0.0, 0.05))
        else:
            scene.add_plane((0, 0, 0), (0, 0, 1), "glass", velocity=(0.0, 0.0, 0.05))
        return scene

    plane, mesh = _run(lift(False), 5000), _run(lift(True), 5000)
    _assert_same_motion(mesh, plane, 1e-9)
    force, torque = mesh.mesh_loads()
    np.testing.assert_allclose(force[0], plane.wall_forces()[0], rtol=1e-7)
    c = mesh.contacts()
    on_particles = -c["normal_force"][:, None] * c["normal"] + c["tangential_force"]
    pivot = np.array([0.5, 0.5, 0.05 * mesh.time])
    np.testing.assert_allclose(torque[0], -np.cross(mesh.positions()[c["i"]] - pivot, on_particles).sum(axis=0)
                               - np.cross(c["point"] - mesh.positions()[c["i"]], c["tangential_force"]).sum(axis=0),
                               rtol=1e-6, atol=1e-12)
    assert force[0, 2] < 0  # pushed down by the spheres it lifts


def test_a_turning_paddle_meets_a_sphere_when_its_angle_says():
    """A vertical plate through the z axis turning at 2 rad/s reaches a sphere (no gravity) at
    polar angle phi when its angle is phi - asin(r / rho): the sphere starts to move then, and
    off along the plate's normal. Nothing touches at the first list, so the meshes' own rebuild
    trigger must have refreshed the candidates."""
    scene = _scene(gravity=(0.0, 0.0, 0.0))
    r, rho, phi, omega = 0.01, 0.3, 0.8, 2.0
    scene.add_spheres([[rho * np.cos(phi), rho * np.sin(phi), 0.0]], r, "glass")
    v, t = rectangle((0.0, 0.0, -0.05), (0.5, 0.0, 0.0), (0.0, 0.0, 0.1), (4, 2))
    scene.add_mesh(v, "glass", triangles=t, angular_velocity=(0.0, 0.0, omega), center=(0.0, 0.0, 0.0))
    sim = wd.Simulation(scene, device="cpu", dt=1e-5, block_steps=1)
    expected = (phi - np.arcsin(r / rho)) / omega
    steps = int(expected / sim.dt)
    sim.step(steps - 2)
    assert np.abs(sim.velocities()).max() == 0.0
    sim.step(4)
    assert np.abs(sim.velocities()).max() > 0.0
    sim.step(3000)
    v = sim.velocities()[0]
    angle = omega * sim.time
    np.testing.assert_allclose(v / np.linalg.norm(v), [-np.sin(angle), np.cos(angle), 0.0], atol=0.1)
    assert sim.solver.rebuild_count > 3


def test_a_fine_mesh_regrows_the_candidate_list():
    """A large sphere on a floor of 5000 small triangles has more candidates than the initial
    capacity: the list regrows (no contact lost) and the run is the plane's."""
    def scene(mesh):
        s = _scene()
        s.add_spheres([[0.5, 0.5, 0.05 - 1e-5]], 0.05, "glass", velocities=[[0.1, 0.0, 0.0]])
        if mesh:
            _floor_mesh(s, divisions=(50, 50))
        else:
            s.add_plane((0, 0, 0), (0, 0, 1), "glass")
        return s

    plane, mesh = _run(scene(False), 3000), _run(scene(True), 3000)
    assert mesh.solver.neighbors.mesh_capacity > 8
    _assert_same_motion(mesh, plane, 1e-9)


def test_mesh_files_scene_files_and_round_trips(tmp_path):
    """An STL file placed by [[meshes]] in a scene file (relative path, transform table), to_dict
    writing the geometry itself (so checkpoints do not need the file), and the results file and
    VTU export carrying the mesh and its load."""
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (2, 2))
    write_mesh(tmp_path / "floor.stl", v, t)
    text = """
gravity = [0.0, 0.0, -9.81]
precision = "float64"
[materials.glass]
density = 2500.0
young = 1e7
poisson = 0.3
friction = 0.5
restitution = 0.5
[[spheres]]
material = "glass"
positions = [[0.3, 0.3, 0.0199], [0.6, 0.6, 0.0199]]
radius = 0.01
[[meshes]]
file = "floor.stl"
material = "glass"
transform = { translation = [0.0, 0.0, 0.01], scale = 1.0 }
velocity = [0.0, 0.0, 0.0]
"""
    (tmp_path / "scene.toml").write_text(text)
    scene = wd.Scene.from_toml(tmp_path / "scene.toml")
    assert scene.meshes[0].vertices[:, 2].max() == 0.01 and len(scene.meshes[0].triangles) == 8
    again = scene_from_dict(scene.to_dict())
    np.testing.assert_array_equal(again.meshes[0].vertices, scene.meshes[0].vertices)
    np.testing.assert_array_equal(again.meshes[0].triangles, scene.meshes[0].triangles)
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    with wd.HDF5Writer(tmp_path / "run.h5") as out:
        for _ in range(3):
            sim.step(500)
            out.write(sim)
    res = wd.read_results(tmp_path / "run.h5")
    assert res["mesh_force"].shape == (3, 1, 3) and res["mesh_force"][-1, 0, 2] < 0
    assert len(res["meshes"]) == 1 and res["meshes"][0]["triangles"].shape == (8, 3)
    from warpdem.io.vtu import export_vtu

    export_vtu(tmp_path / "run.h5", tmp_path / "vtu")
    import meshio

    surface = meshio.read(tmp_path / "vtu" / "meshes_0002.vtu")
    assert surface.cells_dict["triangle"].shape == (8, 3)
    np.testing.assert_allclose(surface.points[:, 2], 0.01)


def turning_mesh_pile():
    """60 spheres falling onto a floor mesh that rises at 1 cm/s and turns at 1 rad/s (float32)."""
    scene = _scene("float32")
    pos = lattice_positions((0.3, 0.3, 0.02), (0.7, 0.7, 0.1), 0.025, jitter=0.002, seed=1, count=60)
    scene.add_spheres(pos, uniform_radii(len(pos), 0.008, 0.01, seed=2), "glass")
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (6, 6))
    scene.add_mesh(v, "glass", triangles=t, velocity=(0.0, 0.0, 0.01), angular_velocity=(0.0, 0.0, 1.0))
    return scene


def test_resume_with_a_turning_mesh_is_bitwise(tmp_path):
    """A restart mid-run with a turning, rising mesh under a falling pile continues bitwise."""
    straight = wd.Simulation(turning_mesh_pile(), device="cpu")
    straight.step(6000)
    first = wd.Simulation(turning_mesh_pile(), device="cpu")
    first.step(3000)
    first.save_checkpoint(tmp_path / "run.ckpt")
    resumed = wd.Simulation.from_checkpoint(tmp_path / "run.ckpt")
    resumed.step(3000)
    assert (straight.contacts()["mesh"] == 0).sum() >= 5
    for a, b in zip(_states(resumed), _states(straight)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(resumed.mesh_loads()[0], straight.mesh_loads()[0])


def test_mesh_errors():
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    periodic = _scene()
    periodic.add_spheres([[0.5, 0.5, 0.5]], 0.01, "glass")
    periodic.add_mesh(v, "glass", triangles=t)
    periodic.set_domain((0, 0, 0), (1, 1, 1), periodic=(True, False, False))
    with pytest.raises(ValueError, match="periodic domain"):
        wd.Simulation(periodic, device="cpu")
    with pytest.raises(ValueError, match="unknown key"):
        _scene().add_mesh(v, "glass", triangles=t, transform={"shift": (1, 0, 0)})
    with pytest.raises(ValueError, match="unknown material"):
        _scene().add_mesh(v, "rubber", triangles=t)
    below = _scene()
    below.add_spheres([[0.5, 0.5, 0.005]], 0.01, "glass")
    below.add_mesh(v, "glass", triangles=t)
    with pytest.raises(ValueError, match="mesh 0"):
        wd.Simulation(below, device="cpu")


def _hopper_example():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "hopper.py"
    spec = importlib.util.spec_from_file_location("hopper_example", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_hopper_example_fills_and_discharges(tmp_path):
    """examples/hopper.py, small: 400 spheres rain into an STL cone onto a gate and stay inside
    it; with the gate gone they run out through the outlet (nearly all in 0.2 s), none through
    the cone's wall."""
    hopper = _hopper_example()
    top, outlet, height = 0.02, 0.006, 0.02

    def inside_the_cone(sim):
        x = sim.positions()
        above = x[:, 2] > 0.0
        wall = outlet + x[above, 2] / height * (top - outlet)
        return np.hypot(x[above, 0], x[above, 1]) < wall

    scene = hopper.filling_scene(tmp_path / "hopper.stl", count=400, outlet_radius=outlet, top_radius=top,
                                 height=height)
    filled = hopper.fill(scene, "cpu", settle_time=0.2, progress=False)
    assert (filled.positions()[:, 2] > 0).all() and inside_the_cone(filled).all()
    assert filled.kinetic_energy() < 1e-6  # at rest on the gate
    times, mass, sim = hopper.discharge(filled, duration=0.2, samples=4, device="cpu", progress=False)
    assert np.all(np.diff(mass) > 0) and mass[-1] > 0.9 * sim.masses().sum()
    assert inside_the_cone(sim).all()
