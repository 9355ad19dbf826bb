"""Superquadric-triangle contacts: the face, edge and corner solves against exact references for
ellipsoids (support function h(m) = |A R^T m|), and whole runs against planes and ridges."""

import numpy as np
import warp as wp

import warpdem as wd
from warpdem.shapes.superquadric.triangle import make_superquadric_triangle
from warpdem.walls.mesh.shapes import rectangle

triangle_contact = make_superquadric_triangle(wp.float64)


@wp.kernel(enable_backward=False)
def solve(x: wp.vec3d, q: wp.quatd, axes: wp.vec3d, exps: wp.vec3d, r: wp.float64, tri: wp.array2d(dtype=wp.vec3d),
          touching: wp.array(dtype=wp.int32), normal: wp.array(dtype=wp.vec3d), overlap: wp.array(dtype=wp.float64),
          point: wp.array(dtype=wp.vec3d)):
    k = wp.tid()
    t, m, delta, p, s, on_triangle, evaluations = triangle_contact(x, q, 0, axes, exps, r, tri[k, 0], tri[k, 1],
                                                                   tri[k, 2])
    touching[k] = wp.where(t, 1, 0)
    normal[k] = m
    overlap[k] = delta
    point[k] = on_triangle


AXES = np.array([0.02, 0.012, 0.008])
Q = np.array([0.9, 0.2, -0.3, 0.25]) / np.linalg.norm([0.9, 0.2, -0.3, 0.25])  # (w, x, y, z)


def _rotation(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _h(m):
    """The ellipsoid's support function (centre 0) for unit directions m (..., 3)."""
    return np.linalg.norm((m @ _rotation(Q)) * AXES, axis=-1)


def _solve(triangles):
    tri = np.asarray(triangles, float).reshape(-1, 3, 3)
    n = len(tri)
    out = [wp.zeros(n, dtype=wp.int32), wp.zeros(n, dtype=wp.vec3d), wp.zeros(n, dtype=wp.float64),
           wp.zeros(n, dtype=wp.vec3d)]
    wp.launch(solve, n, inputs=[wp.vec3d(0.0, 0.0, 0.0), wp.quatd(*Q[[1, 2, 3, 0]]), wp.vec3d(*AXES),
                                wp.vec3d(1.0, 1.0, 0.0), float(AXES.max()), wp.array(tri, dtype=wp.vec3d)] + out,
              device="cpu")
    return [a.numpy() for a in out]


def _refine(f, m, steps=80):
    """min of f over unit vectors near m by shrinking random search (a reference, not fast)."""
    rng = np.random.default_rng(0)
    best, value, scale = m, f(m[None])[0], 0.05
    for _ in range(steps):
        trial = best + scale * rng.normal(size=(400, 3))
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        values = f(trial)
        k = int(np.argmin(values))
        if values[k] < value:
            best, value = trial[k], values[k]
        else:
            scale *= 0.7
    return best, value


def _sphere_points(count=40000):
    k = np.arange(count) + 0.5
    z = 1 - 2 * k / count
    phi = np.pi * (1 + 5**0.5) * k
    s = np.sqrt(1 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def test_face_contact_is_the_plane_contact():
    # a large triangle under the ellipsoid, cutting 1 mm into it: depth h(-n) - d along the normal
    d = _h(np.array([[0.0, 0.0, -1.0]]))[0] - 0.001
    tri = [[-1, -1, -d], [1, -1, -d], [0, 1, -d]]
    touching, normal, overlap, point = _solve([tri])
    assert touching[0] == 1
    np.testing.assert_allclose(normal[0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(overlap[0], 0.001, rtol=1e-10)


def test_corner_contact_is_the_depth_of_the_corner():
    # a triangle whose corner v pokes into the ellipsoid (to 0.9-0.99 of the way out from the
    # centre); the rest of it is outside and beyond v
    sphere = _sphere_points()
    for direction, inside in (([0.0, 0.0, -1.0], 0.9), ([0.9, 0.0, -0.1], 0.95), ([0.4, -0.9, 0.3], 0.99)):
        v = np.array(direction) / np.linalg.norm((np.array(direction) @ _rotation(Q)) / AXES) * inside
        out = v / np.linalg.norm(v)
        side = np.cross(out, [0.3, 0.5, 0.8])
        side /= np.linalg.norm(side)
        tri = [v, v + 0.05 * out + 0.02 * side, v + 0.05 * out - 0.02 * side]
        touching, normal, overlap, point = _solve([tri])

        def depth(m):
            return _h(m) - m @ v

        start = sphere[np.argmin(depth(sphere))]
        m_ref, d_ref = _refine(depth, start)
        assert touching[0] == 1
        np.testing.assert_allclose(point[0], v, atol=1e-15)
        np.testing.assert_allclose(overlap[0], d_ref, rtol=1e-6)
        np.testing.assert_allclose(normal[0], m_ref, atol=2e-3)


def test_edge_contact_is_the_depth_of_the_edge():
    # a triangle whose edge a-b cuts through the ellipsoid's surface, the third corner far outside
    for a, b in (([-0.03, 0.0, -0.0075], [0.03, 0.0, -0.0075]), ([-0.01, -0.02, 0.004], [0.02, 0.015, -0.006])):
        a, b = np.array(a), np.array(b)
        u = (b - a) / np.linalg.norm(b - a)
        mid = a + np.dot(-a, u) * u  # the edge line's point nearest the centre
        away = mid / np.linalg.norm(mid)
        tri = [a, b, mid + 0.05 * away]
        touching, normal, overlap, point = _solve([tri])
        w1 = away - np.dot(away, u) * u
        w1 /= np.linalg.norm(w1)
        w2 = np.cross(u, w1)
        phi = np.linspace(-np.pi, np.pi, 400001)
        m = np.cos(phi)[:, None] * w1 + np.sin(phi)[:, None] * w2
        values = _h(m) - m @ a
        k = int(np.argmin(values))
        assert touching[0] == 1
        np.testing.assert_allclose(overlap[0], values[k], rtol=1e-7)
        np.testing.assert_allclose(normal[0], m[k], atol=1e-4)
        assert abs(np.dot(point[0] - a, np.cross(u, normal[0]))) < 1e-15 + 1e-12  # on the edge line
        assert 0 <= np.dot(point[0] - a, u) <= np.linalg.norm(b - a)


def test_apart_is_not_touching():
    d = _h(np.array([[0.0, 0.0, -1.0]]))[0] + 0.001
    touching, normal, overlap, point = _solve([[[-1, -1, -d], [1, -1, -d], [0, 1, -d]],
                                              [[0.05, 0, 0], [0.06, 0.01, 0], [0.06, -0.01, 0.01]]])
    assert (touching == 0).all()


def _scene(precision="float64"):
    scene = wd.Scene(gravity=(0.0, 0.0, -9.81), precision=precision, rolling="constant_torque")
    scene.add_material("sand", density=2500.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.5,
                       rolling_friction=0.1)
    return scene


def _tumbling_grains(scene, count=5):
    rng = np.random.default_rng(3)
    x = np.column_stack([0.3 + 0.4 * rng.random(count), 0.3 + 0.4 * rng.random(count), np.full(count, 0.03)])
    q = rng.normal(size=(count, 4))
    scene.add_superquadrics(x, (0.012, 0.009, 0.007), exponents=(0.6, 0.8), material="sand",
                            orientations=q / np.linalg.norm(q, axis=1, keepdims=True),
                            velocities=np.tile([0.3, -0.2, 0.0], (count, 1)),
                            angular_velocities=rng.uniform(-20, 20, (count, 3)))
    return scene


def test_superquadrics_on_a_flat_mesh_move_as_on_the_plane():
    """Blocky grains dropped spinning onto a 126-triangle floor bounce, tumble and settle as on
    the plane z = 0 (every touch is a face contact, the plane's arithmetic)."""
    on_plane = _tumbling_grains(_scene())
    on_plane.add_plane((0, 0, 0), (0, 0, 1), "sand")
    on_mesh = _tumbling_grains(_scene())
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (9, 7))
    on_mesh.add_mesh(v, "sand", triangles=t)
    runs = [wd.Simulation(s, device="cpu", dt=2e-5) for s in (on_plane, on_mesh)]
    for sim in runs:
        sim.step(10000)
    plane, mesh = runs
    c = mesh.contacts()
    assert (c["mesh"] == 0).sum() >= 3 and len(c["i"]) == len(plane.contacts()["i"])  # on the floor
    for read, floor in (("positions", 0.0), ("velocities", 0.1), ("angular_velocities", 10.0), ("orientations", 0.0)):
        a, b = getattr(mesh, read)(), getattr(plane, read)()
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(np.abs(b).max(), floor))


def test_an_ellipsoid_across_a_ridge_rests_on_its_edge():
    """An ellipsoid lying across a roof's ridge (two faces falling 20 degrees away): one edge
    contact under its centre carrying its weight, not a face contact on either side."""
    scene = _scene()
    axes = (0.006, 0.02, 0.005)
    scene.add_superquadrics([[0.1, 0.0, 0.005 + 1e-6]], axes, exponents=(1.0, 1.0), material="sand")
    s = np.tan(np.radians(20.0))
    half = 0.5
    left = rectangle((-half, 0.0, 0.0), (2 * half, 0.0, 0.0), (0.0, half, -half * s), (3, 2))
    right = rectangle((-half, 0.0, 0.0), (0.0, -half, -half * s), (2 * half, 0.0, 0.0), (2, 3))
    from warpdem.walls.mesh.shapes import merge

    vertices, triangles = merge(left, right)
    scene.add_mesh(vertices, "sand", triangles=triangles)
    sim = wd.Simulation(scene, device="cpu", dt=2e-5)
    sim.step(20000)
    c = sim.contacts()
    assert len(c["i"]) == 1
    weight = 2500.0 * 4 / 3 * np.pi * np.prod(axes) * 9.81
    np.testing.assert_allclose(c["normal_force"][0], weight, rtol=1e-4)
    np.testing.assert_allclose(c["normal"][0], [0, 0, -1], atol=1e-6)
    assert abs(c["point"][0, 1]) < 1e-6  # on the ridge line


def test_a_frictionless_floor_turning_about_its_normal_is_the_plane():
    """A floor mesh turning at 3 rad/s about the vertical through its centre is still the plane
    z = 0; without friction the turning is not felt, so tumbling grains move as on the plane. This
    checks the mesh-frame transforms (position and orientation into the mesh's frame, normal and
    points out) to rounding."""

    def scene():
        s = wd.Scene(gravity=(0.0, 0.0, -9.81), precision="float64")
        s.add_material("sand", density=2500.0, young=1e7, poisson=0.3, friction=0.0, restitution=0.5)
        return _tumbling_grains(s)

    on_plane = scene()
    on_plane.add_plane((0, 0, 0), (0, 0, 1), "sand")
    on_mesh = scene()
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (9, 7))
    on_mesh.add_mesh(v, "sand", triangles=t, angular_velocity=(0.0, 0.0, 3.0))
    plane, mesh = (wd.Simulation(s, device="cpu", dt=2e-5) for s in (on_plane, on_mesh))
    touches = 0
    for _ in range(16):
        plane.step(500)
        mesh.step(500)
        touches += int((mesh.contacts()["mesh"] == 0).sum())
    assert touches >= 5 and mesh.solver.rebuild_count > 50  # bouncing on it; the turning mesh rebuilds the lists
    for read, floor in (("positions", 0.0), ("velocities", 0.1), ("orientations", 0.0)):
        a, b = getattr(mesh, read)(), getattr(plane, read)()
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * max(np.abs(b).max(), floor))
