"""Triangle meshes for walls: reading (meshio), cleaning and checking (host, NumPy).

``load_mesh(path, transform=...)`` reads any surface format meshio reads (STL, OBJ, PLY, VTU,
...), keeps its triangles (quads are split in two), applies a placement, merges vertices closer
than 1e-9 of the mesh's size (an STL stores every triangle's corners separately, so its edges are
shared only after merging), drops degenerate triangles, and reports what it changed or found:

- unreadable or missing file, a file without triangles or quads, non-finite coordinates: a
  ValueError naming the file and the reason;
- degenerate triangles (area below 1e-12 of the size squared): dropped, with a warning;
- non-manifold edges (shared by more than two triangles): a warning (contacts stay correct;
  an edge there cannot be classified convex or concave);
- open boundary edges: allowed (a hopper is open), counted in ``TriangleMesh.summary``.

The mesh also carries what a sphere-triangle contact needs to avoid counting one touch twice
where a sphere meets several triangles of a flat or convex region: per triangle its unit normal
and, per edge, the neighbouring triangle across it (-1 on a boundary).

The contacts themselves: :mod:`warpdem.walls.mesh.geometry` (geometry), :mod:`warpdem.walls.mesh.kernels` (the step).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from warpdem.errors import check_indices

MERGE_TOLERANCE = 1e-9  # of the mesh's bounding-box diagonal
DEGENERATE_AREA = 1e-12  # of the diagonal squared


@dataclass
class TriangleMesh:
    """vertices (V, 3) [m]; triangles (T, 3) vertex indices, counter-clockwise seen from the side
    the normal points to; normals (T, 3); neighbors (T, 3): the triangle across edge k (from corner
    k to corner k+1), -1 on a boundary or a non-manifold edge."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    normals: np.ndarray
    neighbors: np.ndarray
    boundary_edges: int
    non_manifold_edges: int

    @property
    def triangle_count(self) -> int:
        return len(self.triangles)

    def summary(self) -> str:
        return (f"mesh {self.name}: {len(self.vertices)} vertices, {len(self.triangles)} triangles, "
                f"{self.boundary_edges} open edges, {self.non_manifold_edges} non-manifold edges, "
                f"box {self.vertices.min(axis=0).round(6).tolist()} - {self.vertices.max(axis=0).round(6).tolist()} m")


def placement_matrix(scale=1.0, rotation=None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A 4x4 placement: scale (a number or 3), then rotation (3x3 matrix or a quaternion w, x, y, z),
    then translation [m]."""
    s = np.broadcast_to(np.asarray(scale, float), (3,))
    if (s <= 0).any():
        raise ValueError(f"mesh scale = {scale!r}: must be > 0")
    r = np.eye(3)
    if rotation is not None:
        rot = np.asarray(rotation, float)
        if rot.shape == (4,):
            w, x, y, z = rot / np.linalg.norm(rot)
            r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                          [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                          [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        elif rot.shape == (3, 3) and np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) and np.linalg.det(rot) > 0:
            r = rot
        else:
            raise ValueError(f"mesh rotation: expected a quaternion (w, x, y, z) or a proper 3x3 rotation matrix, "
                             f"got shape {rot.shape}")
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = np.asarray(translation, float).reshape(3)
    return m


def load_mesh(path, transform=None) -> TriangleMesh:
    """Read, place (``transform``: a 4x4 matrix, e.g. from :func:`placement_matrix`), clean, check."""
    import meshio

    try:
        with np.errstate(over="ignore"):  # meshio's binary-STL size check overflows on ASCII files
            raw = meshio.read(str(path))
    except Exception as e:  # meshio raises ReadError, ValueError, KeyError, ... by format
        raise ValueError(f"mesh {path}: cannot be read ({type(e).__name__}: {e}); give an STL, OBJ, PLY or "
                         "other surface file that meshio reads") from e
    faces = []
    for block in raw.cells:
        if block.type == "triangle":
            faces.append(np.asarray(block.data, np.int64))
        elif block.type == "quad":
            q = np.asarray(block.data, np.int64)
            faces += [q[:, [0, 1, 2]], q[:, [0, 2, 3]]]
    if not faces:
        kinds = sorted({b.type for b in raw.cells}) or ["none"]
        raise ValueError(f"mesh {path}: no triangles or quads (cells: {', '.join(kinds)})")
    return mesh_from_arrays(raw.points, np.concatenate(faces), name=str(path), transform=transform)


def mesh_from_arrays(vertices, triangles, name: str = "mesh", transform=None) -> TriangleMesh:
    """The same cleaning and checks for arrays: vertices (V, 3) [m], triangles (T, 3)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    t = check_indices(f"mesh {name} triangles", triangles, 3)
    if not np.isfinite(v).all():
        raise ValueError(f"mesh {name}: {int((~np.isfinite(v)).any(axis=1).sum())} vertices are not finite")
    if len(t) == 0:
        raise ValueError(f"mesh {name}: no triangles")
    if t.min() < 0 or t.max() >= len(v):
        raise ValueError(f"mesh {name}: triangle corners index vertices outside 0..{len(v) - 1}")
    if transform is not None:
        m = np.asarray(transform, np.float64)
        if m.shape != (4, 4):
            raise ValueError(f"mesh {name} transform: expected a 4x4 matrix, got shape {m.shape}")
        v = v @ m[:3, :3].T + m[:3, 3]
    size = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    if size == 0.0:
        raise ValueError(f"mesh {name}: all vertices coincide")
    # merge vertices on a grid of the tolerance (then the triangles refer to the kept ones)
    keys = np.round(v / (MERGE_TOLERANCE * size)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    v, t = v[first], inverse.reshape(-1)[t]
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    bad = (area <= DEGENERATE_AREA * size * size) | (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])
    if bad.all():
        raise ValueError(f"mesh {name}: every triangle is degenerate (zero area)")
    if bad.any():
        warnings.warn(f"mesh {name}: dropped {int(bad.sum())} degenerate triangles (zero area or repeated corners) "
                      f"of {len(t)}", stacklevel=3)
        t, cross, area = t[~bad], cross[~bad], area[~bad]
    normals = cross / (2.0 * area[:, None])
    neighbors, boundary, non_manifold = _edge_neighbors(t)
    if non_manifold:
        warnings.warn(f"mesh {name}: {non_manifold} edges are shared by more than two triangles (non-manifold); "
                      "contacts there are treated as on open edges", stacklevel=3)
    return TriangleMesh(name=name, vertices=v, triangles=t, normals=normals, neighbors=neighbors,
                        boundary_edges=boundary, non_manifold_edges=non_manifold)


def _edge_neighbors(t: np.ndarray):
    """(T, 3) neighbour across each edge, and the counts of open and non-manifold edges."""
    count = len(t)
    edges = np.stack([t, np.roll(t, -1, axis=1)], axis=-1).reshape(-1, 2)  # edge k of triangle i: row 3i + k
    key = np.sort(edges, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    sorted_key = key[order]
    starts = np.r_[0, np.flatnonzero((sorted_key[1:] != sorted_key[:-1]).any(axis=1)) + 1, len(order)]
    neighbors = np.full(3 * count, -1, np.int64)
    boundary = non_manifold = 0
    for s, e in zip(starts[:-1], starts[1:]):
        if e - s == 2:
            r0, r1 = order[s], order[s + 1]
            neighbors[r0], neighbors[r1] = r1 // 3, r0 // 3
        elif e - s == 1:
            boundary += 1
        else:
            non_manifold += 1
    return neighbors.reshape(count, 3), boundary, non_manifold
