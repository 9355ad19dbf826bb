"""Sphere-triangle contact geometry (warpdem.mesh_contact): closest points against a NumPy
reference, and one contact per touch on flat and convex regions, two in a concave corner."""

import functools

import numpy as np
import warp as wp

from warpdem.walls.mesh.geometry import FACE, make_mesh_contact

closest_point_on_triangle, distance_to_triangle, keep_contact = make_mesh_contact(wp.float64)


@wp.kernel
def closest_points(p: wp.array(dtype=wp.vec3d), tri: wp.array2d(dtype=wp.vec3d), q: wp.array(dtype=wp.vec3d),
                   feature: wp.array(dtype=wp.int32)):
    i = wp.tid()
    point, f = closest_point_on_triangle(p[i], tri[i, 0], tri[i, 1], tri[i, 2])
    q[i] = point
    feature[i] = f


@wp.kernel
def mesh_contacts(centre: wp.array(dtype=wp.vec3d), radius: wp.float64, tri: wp.array2d(dtype=wp.vec3d),
                  count: wp.array(dtype=wp.int32), normal: wp.array2d(dtype=wp.vec3d),
                  overlap: wp.array2d(dtype=wp.float64)):
    # every kept contact of sphere s with the triangle soup (brute force over the triangles)
    s = wp.tid()
    p = centre[s]
    r = wp.float64(radius)
    tolerance = wp.float64(1e-9) * r
    n = int(0)
    for i in range(tri.shape[0]):
        q, f = closest_point_on_triangle(p, tri[i, 0], tri[i, 1], tri[i, 2])
        d = wp.length(p - q)
        if d < r:
            keep = int(1)
            for j in range(tri.shape[0]):
                qj, fj = closest_point_on_triangle(p, tri[j, 0], tri[j, 1], tri[j, 2])
                if wp.length(p - qj) < r and not keep_contact(i, q, tri[i, 0], tri[i, 1], tri[i, 2], j, qj, tri[j, 0],
                                                              tri[j, 1], tri[j, 2], tolerance):
                    keep = 0
            if keep == 1 and n < 8:
                normal[s, n] = (p - q) / d
                overlap[s, n] = r - d
                n += 1
    count[s] = n


def reference_closest(p, a, b, c):
    """Exact closest point: the plane projection if inside, else the nearest of the three edges."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    x = p - np.dot(p - a, n) * n
    inside = all(np.dot(np.cross(v1 - v0, x - v0), n) >= 0 for v0, v1 in ((a, b), (b, c), (c, a)))
    if inside:
        return x
    best = None
    for v0, v1 in ((a, b), (b, c), (c, a)):
        t = np.clip(np.dot(p - v0, v1 - v0) / np.dot(v1 - v0, v1 - v0), 0, 1)
        y = v0 + t * (v1 - v0)
        if best is None or np.linalg.norm(p - y) < np.linalg.norm(p - best):
            best = y
    return best


def test_closest_point_matches_the_reference():
    rng = np.random.default_rng(4)
    tri = rng.normal(size=(500, 3, 3))
    p = 2.0 * rng.normal(size=(500, 3))
    q = wp.zeros(500, dtype=wp.vec3d)
    feature = wp.zeros(500, dtype=wp.int32)
    wp.launch(closest_points, 500, inputs=[wp.array(p, dtype=wp.vec3d), wp.array(tri, dtype=wp.vec3d)],
              outputs=[q, feature], device="cpu")
    expected = np.array([reference_closest(p[k], *tri[k]) for k in range(500)])
    assert np.abs(q.numpy() - expected).max() < 1e-12
    assert set(feature.numpy().tolist()) == set(range(7))  # every region was exercised


@functools.cache
def flat_grid(n=4, size=1.0):
    """The square [0, size]^2 at z = 0 as 2 n^2 triangles (normals +z)."""
    h = size / n
    tris = []
    for i in range(n):
        for j in range(n):
            a, b, c, d = ([(i + di) * h, (j + dj) * h, 0.0] for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)))
            tris += [[a, b, c], [a, c, d]]
    return np.array(tris)


def contacts(centres, radius, tris):
    m = len(centres)
    count = wp.zeros(m, dtype=wp.int32)
    normal = wp.zeros((m, 8), dtype=wp.vec3d)
    overlap = wp.zeros((m, 8), dtype=wp.float64)
    wp.launch(mesh_contacts, m, inputs=[wp.array(np.asarray(centres, float), dtype=wp.vec3d), radius,
                                        wp.array(tris, dtype=wp.vec3d)], outputs=[count, normal, overlap], device="cpu")
    return count.numpy(), normal.numpy(), overlap.numpy()


def test_a_flat_mesh_touches_once_like_a_plane():
    # random centres, plus ones exactly over grid vertices (6 triangles meet) and edges
    rng = np.random.default_rng(5)
    r = 0.1
    xy = np.vstack([rng.uniform(0.15, 0.85, (300, 2)), [[0.25, 0.25], [0.5, 0.5], [0.5, 0.3], [0.3, 0.3], [0.75, 0.5]]])
    z = rng.uniform(0.02, 0.099, len(xy))
    count, normal, overlap = contacts(np.column_stack([xy, z]), r, flat_grid())
    assert (count == 1).all()
    assert np.allclose(normal[:, 0], [0, 0, 1], atol=1e-12)
    assert np.allclose(overlap[:, 0], r - z, rtol=0, atol=1e-14)


def test_beside_an_edge_the_face_wins_over_the_edge_point():
    # centres a hair's breadth from a shared edge or diagonal: the face and edge points' distances
    # differ by less than rounding (offset^2 / 2z), yet only the face contact is real
    r, z = 0.1, 0.07
    offsets = np.array([1e-3, 1e-5, 1e-7, 1e-9, 1e-11]) * r
    edge = np.column_stack([np.full_like(offsets, 0.6), 0.5 + offsets, np.full_like(offsets, z)])  # y = 0.5 edge
    diagonal = np.column_stack([0.3 + offsets, np.full_like(offsets, 0.3), np.full_like(offsets, z)])
    count, normal, overlap = contacts(np.vstack([edge, edge * [1, -1, 1] + [0, 1, 0], diagonal]), r, flat_grid())
    assert (count == 1).all()
    assert np.allclose(normal[:, 0], [0, 0, 1], atol=1e-9)


def test_rolling_across_shared_edges_feels_no_bump():
    # the centre crosses a diagonal and an edge of the grid at constant height: one contact, the
    # same overlap and normal all along
    r, z = 0.1, 0.07
    x = np.linspace(0.2, 0.8, 601)
    count, normal, overlap = contacts(np.column_stack([x, 0.4 + 0.1 * x, np.full_like(x, z)]), r, flat_grid())
    assert (count == 1).all()
    assert np.abs(overlap[:, 0] - (r - z)).max() < 1e-14
    assert np.allclose(normal[:, 0], [0, 0, 1], atol=1e-12)


def test_convex_ridge_once_concave_corner_twice():
    r = 0.1
    # a roof: two faces meeting at the ridge x = 0, z = 0, falling at 30 degrees on both sides
    s = np.tan(np.radians(30))
    left = [[[-1, -1, -s], [0, -1, 0], [0, 1, 0]], [[-1, -1, -s], [0, 1, 0], [-1, 1, -s]]]
    right = [[[0, -1, 0], [1, -1, -s], [1, 1, -s]], [[0, -1, 0], [1, 1, -s], [0, 1, 0]]]
    roof = np.array(left + right, float)
    count, normal, overlap = contacts([[0.0, 0.0, 0.08]], r, roof)
    assert count[0] == 1 and np.allclose(normal[0, 0], [0, 0, 1]) and np.isclose(overlap[0, 0], 0.02)
    # a floor and a wall meeting at x = 0 (a concave corner): touching both, two contacts
    floor = [[[0, -1, 0], [1, -1, 0], [1, 1, 0]], [[0, -1, 0], [1, 1, 0], [0, 1, 0]]]
    wall = [[[0, -1, 0], [0, 1, 0], [0, 1, 1]], [[0, -1, 0], [0, 1, 1], [0, -1, 1]]]
    count, normal, overlap = contacts([[0.09, 0.0, 0.08]], r, np.array(floor + wall, float))
    assert count[0] == 2
    kept = {tuple(np.round(normal[0, k], 12)) for k in range(2)}
    assert kept == {(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)}
    assert np.allclose(sorted(overlap[0, :2]), [0.01, 0.02])
    assert FACE == 0
