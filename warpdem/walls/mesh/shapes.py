"""Simple triangle meshes made in code: rectangles, open boxes, a conical hopper, a closed
(optionally bumpy) ellipsoid for a grain.

Each function returns ``(vertices (V, 3) [m], triangles (T, 3))`` for :meth:`Scene.add_mesh`
(``scene.add_mesh(vertices, material, triangles=triangles)``) or :func:`write_mesh`.
"""

from __future__ import annotations

import numpy as np


def rectangle(corner, edge_u, edge_v, divisions=(1, 1)):
    """The parallelogram corner + s edge_u + t edge_v (s, t in [0, 1]) [m], split into
    ``divisions`` (nu, nv) cells of two triangles each; its normal is edge_u x edge_v."""
    nu, nv = divisions
    s, t = np.meshgrid(np.linspace(0.0, 1.0, nu + 1), np.linspace(0.0, 1.0, nv + 1), indexing="ij")
    vertices = (np.asarray(corner, float) + s.reshape(-1, 1) * np.asarray(edge_u, float)
                + t.reshape(-1, 1) * np.asarray(edge_v, float))
    index = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])
    return vertices, triangles


def merge(*parts):
    """One mesh of several (vertices, triangles) parts (shared corners are merged by add_mesh)."""
    vertices, triangles, offset = [], [], 0
    for v, t in parts:
        vertices.append(v)
        triangles.append(np.asarray(t) + offset)
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(triangles)


def open_box(lo, hi, divisions=1):
    """The bottom and four sides of the box [lo, hi] [m] (no lid), each side split into
    ``divisions`` x ``divisions`` cells; normals point into the box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    dx, dy, dz = np.diag(hi - lo)
    n = (divisions, divisions)
    return merge(
        rectangle(lo, dx, dy, n),  # bottom, normal +z
        rectangle(lo, dz, dx, n),  # y = lo side, normal +y
        rectangle(lo + dy, dx, dz, n),  # y = hi side, normal -y
        rectangle(lo, dy, dz, n),  # x = lo side, normal +x
        rectangle(lo + dx, dz, dy, n),  # x = hi side, normal -x
    )


def conical_hopper(top_radius: float, outlet_radius: float, height: float, segments: int = 32, rings: int = 4,
                   bottom_z: float = 0.0):
    """A cone frustum open at both ends: the outlet (radius ``outlet_radius``) at ``bottom_z``,
    the top (``top_radius``) ``height`` above it [m], its axis along z; ``segments`` around,
    ``rings`` up. Normals point inwards (towards the axis)."""
    if not 0.0 < outlet_radius < top_radius:
        raise ValueError(f"conical_hopper: need 0 < outlet_radius ({outlet_radius}) < top_radius ({top_radius}) [m]")
    angle = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    level = np.linspace(0.0, 1.0, rings + 1)
    radius = outlet_radius + level * (top_radius - outlet_radius)
    z = bottom_z + level * height
    vertices = np.stack([
        (radius[:, None] * np.cos(angle)).ravel(), (radius[:, None] * np.sin(angle)).ravel(),
        np.repeat(z, segments)], axis=1)
    ring, around = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = (ring * segments + around).ravel()
    b = (ring * segments + (around + 1) % segments).ravel()
    c, d = a + segments, b + segments
    triangles = np.concatenate([np.stack([a, c, b], axis=1), np.stack([b, c, d], axis=1)])
    return vertices, triangles


def ellipsoid(half_axes, rings: int = 16, segments: int = 32, bumps: float = 0.0, seed: int = 0):
    """A closed surface: the ellipsoid of ``half_axes`` (a, b, c) [m] about the origin, ``rings``
    latitude bands and ``segments`` longitudes, outward normals; ``bumps`` > 0 scales each
    vertex's distance from the centre by a random factor in [1 - bumps, 1 + bumps] (seeded): a
    crude stand-in for a scanned grain."""
    a, b, c = (float(v) for v in half_axes)
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2.0 * np.pi * np.arange(segments) / segments
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    unit = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    if bumps > 0.0:
        unit = unit * np.random.default_rng(seed).uniform(1.0 - bumps, 1.0 + bumps, (len(unit), 1))
    vertices = unit * [a, b, c]
    top, bottom = 0, len(vertices) - 1
    index = lambda i, j: 1 + i * segments + (j % segments)  # noqa: E731
    faces = [(top, index(0, j), index(0, j + 1)) for j in range(segments)]
    for i in range(rings - 2):
        for j in range(segments):
            faces += [(index(i, j), index(i + 1, j), index(i + 1, j + 1)), (index(i, j), index(i + 1, j + 1),
                                                                             index(i, j + 1))]
    faces += [(bottom, index(rings - 2, j + 1), index(rings - 2, j)) for j in range(segments)]
    return vertices, np.array(faces, dtype=np.int64)


def write_mesh(path, vertices, triangles) -> None:
    """Write a mesh file (the format from the suffix: .stl, .obj, .vtu, ...) with meshio."""
    import meshio

    meshio.write(str(path), meshio.Mesh(np.asarray(vertices, float), [("triangle", np.asarray(triangles))]))
