"""A clump template filled into a closed surface mesh (a scanned grain): overlapping spheres
placed on the grain's Euclidean distance map, after the Euclidean-map approach of Angelidakis,
Nadimi, Otsubo & Utili (2021, CLUMP, Computer Physics Communications 267).

1. The mesh (any file meshio reads, or arrays) is checked closed and a volume; its exact volume,
   centre and inertia come from signed tetrahedra (:func:`mesh_mass_properties`).
2. Its interior is voxelised (``voxels`` cells along the longest side; inside by ray parity along
   z) and the Euclidean distance transform (``scipy.ndimage.distance_transform_edt``, an exact
   EDT in C: why scipy is a dependency) gives each interior voxel the radius of the largest
   sphere centred there inside the grain (distance to the nearest outside voxel centre less half
   a voxel).
3. Greedy: any interior voxel may centre the next sphere (of its inscribed radius); of those
   whose sphere reaches deepest into the still uncovered interior (radius less the distance to
   the nearest uncovered voxel, from a second distance transform) and touches the members placed
   so far (the template stays one body), the one that covers the most uncovered voxels is taken
   (the first in memory order on ties: deterministic); this stops
   after ``spheres`` members, or once the members cover all but ``tolerance`` of the interior
   voxels' volume.
4. The template's mass properties are those of the union (:mod:`.union`), reported against the
   mesh's: volume error and the largest principal-moment error (:class:`FillReport`). The members
   are inscribed, so the union's volume approaches the mesh's from below as members are added
   (docs/physics.md has a table).
"""

from dataclasses import dataclass

import numpy as np

from warpdem.scene.clumps.template import ClumpTemplate
from warpdem.scene.clumps.union import MassProperties
from warpdem.walls.mesh.io import TriangleMesh, load_mesh, mesh_from_arrays

MAX_SPHERES = 500
CANDIDATES = 64  # the largest open spheres compared by the volume each adds


@dataclass(frozen=True)
class FillReport:
    """How well the members represent the mesh: ``spheres``; ``mesh_volume``, ``clump_volume``
    [m^3]; ``volume_error`` = clump / mesh - 1 (negative: the members are inscribed);
    ``inertia_error``: the largest difference of the principal moments over the mesh's largest;
    ``voxels`` (nx, ny, nz) and ``voxel_size`` [m] of the distance map."""

    spheres: int
    mesh_volume: float
    clump_volume: float
    volume_error: float
    inertia_error: float
    voxels: tuple
    voxel_size: float

    def summary(self) -> str:
        return (f"{self.spheres} spheres: volume {self.clump_volume:.5g} of the mesh's {self.mesh_volume:.5g} m^3 "
                f"({100 * self.volume_error:+.2f} %), principal moments within {100 * self.inertia_error:.2f} %")


def _as_mesh(mesh) -> TriangleMesh:
    if isinstance(mesh, TriangleMesh):
        return mesh
    if isinstance(mesh, tuple) and len(mesh) == 2:
        return mesh_from_arrays(*mesh, name="grain")
    if hasattr(mesh, "points") and hasattr(mesh, "cells"):  # a meshio.Mesh
        faces = [np.asarray(b.data) for b in mesh.cells if b.type == "triangle"]
        if not faces:
            raise ValueError("from_mesh: the meshio mesh has no triangles")
        return mesh_from_arrays(mesh.points, np.concatenate(faces), name="grain")
    return load_mesh(mesh)


def mesh_mass_properties(mesh) -> MassProperties:
    """Exact volume, centre and inertia (unit density) of a closed, outward-oriented triangle mesh
    (a TriangleMesh, a path, (vertices, triangles) or a meshio.Mesh), by signed tetrahedra from
    the origin; refused if it is open, non-manifold or encloses no volume."""
    mesh = _as_mesh(mesh)
    if mesh.boundary_edges or mesh.non_manifold_edges:
        raise ValueError(f"{mesh.name}: not a closed surface ({mesh.boundary_edges} open edges, "
                         f"{mesh.non_manifold_edges} non-manifold edges): a grain's mesh must enclose a volume")
    v = mesh.vertices - mesh.vertices.mean(axis=0)  # about a point inside the box: less cancellation
    a, b, c = v[mesh.triangles[:, 0]], v[mesh.triangles[:, 1]], v[mesh.triangles[:, 2]]
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = det.sum() / 6.0
    size = np.ptp(mesh.vertices, axis=0).max()
    if not volume > 1e-9 * size ** 3:
        raise ValueError(f"{mesh.name}: encloses no volume ({volume:.3g} m^3; inside-out normals give a "
                         "negative one): a grain's mesh must be a closed, outward-oriented surface")
    first = (det[:, None] * (a + b + c)).sum(axis=0) / 24.0
    s = a + b + c
    second = (det[:, None, None] * (np.einsum("ti,tj->tij", a, a) + np.einsum("ti,tj->tij", b, b)
                                     + np.einsum("ti,tj->tij", c, c) + np.einsum("ti,tj->tij", s, s))).sum(0) / 120.0
    center = first / volume
    inertia = np.trace(second) * np.eye(3) - second
    inertia -= volume * (center @ center * np.eye(3) - np.outer(center, center))
    return MassProperties(float(volume), center + mesh.vertices.mean(axis=0), inertia, 0.0)


def _voxelise(mesh: TriangleMesh, voxels: int):
    """Interior mask (nx, ny, nz) of voxel centres (one outside voxel of padding each side), its
    origin and voxel size [m], by ray parity along z through each column's centre."""
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    h = float((hi - lo).max()) / voxels
    dims = np.ceil((hi - lo) / h).astype(int) + 2
    origin = lo - h + 0.5 * (dims * h - (hi - lo) - 2 * h)  # the box centred in the padded grid
    xs = origin[0] + h * (np.arange(dims[0]) + 0.5) + 1e-7 * h  # off any vertex or edge of a regular mesh
    ys = origin[1] + h * (np.arange(dims[1]) + 0.5) + 1.3e-7 * h
    crossings = [[] for _ in range(dims[0] * dims[1])]
    v = mesh.vertices
    for tri in mesh.triangles:
        p = v[tri]
        ix = np.flatnonzero((xs >= p[:, 0].min()) & (xs <= p[:, 0].max()))
        iy = np.flatnonzero((ys >= p[:, 1].min()) & (ys <= p[:, 1].max()))
        if not len(ix) or not len(iy):
            continue
        X, Y = np.meshgrid(xs[ix], ys[iy], indexing="ij")
        (x0, y0), (x1, y1), (x2, y2) = p[0, :2], p[1, :2], p[2, :2]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0.0:
            continue  # edge-on to z: no ray crosses it
        w1 = ((X - x0) * (y2 - y0) - (x2 - x0) * (Y - y0)) / area
        w2 = ((x1 - x0) * (Y - y0) - (X - x0) * (y1 - y0)) / area
        hit = (w1 >= 0) & (w2 >= 0) & (w1 + w2 <= 1)
        z = p[0, 2] + w1 * (p[1, 2] - p[0, 2]) + w2 * (p[2, 2] - p[0, 2])
        for i, j, zz in zip(*np.nonzero(hit), z[hit]):
            crossings[ix[i] * dims[1] + iy[j]].append(zz)
    zs = origin[2] + h * (np.arange(dims[2]) + 0.5)
    inside = np.zeros(dims, bool)
    for column, found in enumerate(crossings):
        if len(found) >= 2:
            found = np.sort(found)
            depth = np.searchsorted(found, zs)  # crossings below each voxel centre: odd = inside
            inside[column // dims[1], column % dims[1]] = depth % 2 == 1
    return inside, origin, h


def from_mesh(mesh, spheres: int | None = None, tolerance: float | None = None, voxels: int = 48,
              name: str = "grain", density: float | None = None) -> tuple[ClumpTemplate, FillReport]:
    """A clump template of overlapping spheres filling a closed surface ``mesh`` (a path meshio
    reads: STL, OBJ, PLY, ...; (vertices, triangles); a meshio.Mesh; a TriangleMesh), with
    ``spheres`` members, or as many as cover all but ``tolerance`` of its voxelised volume (see
    the module docstring); ``voxels`` across the longest side of the distance map. Returns the
    template (in its principal frame) and a :class:`FillReport` against the mesh."""
    from scipy.ndimage import distance_transform_edt

    if (spheres is None) == (tolerance is None):
        raise ValueError("from_mesh: give either spheres (a count) or tolerance (a volume fraction), not both")
    if spheres is not None and not (isinstance(spheres, (int, np.integer)) and 1 <= spheres <= MAX_SPHERES):
        raise ValueError(f"from_mesh spheres = {spheres!r}: must be an integer in 1..{MAX_SPHERES}")
    if tolerance is not None and not (0.0 < tolerance < 1.0):
        raise ValueError(f"from_mesh tolerance = {tolerance!r}: must be a volume fraction in (0, 1)")
    if not (isinstance(voxels, (int, np.integer)) and 8 <= voxels <= 256):
        raise ValueError(f"from_mesh voxels = {voxels!r}: must be an integer in 8..256 (cells across the grain)")
    grain = _as_mesh(mesh)
    reference = mesh_mass_properties(grain)
    inside, origin, h = _voxelise(grain, int(voxels))
    if inside.sum() < 8:
        raise ValueError(f"{grain.name}: fewer than 8 voxels inside at voxels = {voxels}: use more voxels")
    radius = distance_transform_edt(inside) * h - 0.5 * h
    radius[~inside] = 0.0
    centres_grid = [origin[k] + h * (np.arange(inside.shape[k]) + 0.5) for k in range(3)]
    flat_radius = radius.ravel()
    interior = np.flatnonzero(inside.ravel())
    points = np.stack(np.meshgrid(*centres_grid, indexing="ij"), -1).reshape(-1, 3)[interior]
    candidate = flat_radius[interior].copy()
    covered = np.zeros(len(interior), bool)
    centers, radii = [], []
    limit = spheres if spheres is not None else MAX_SPHERES
    gap = np.full(len(interior), np.inf)  # from each voxel centre to the members' surfaces [m]
    uncovered_grid = inside.copy()
    while len(centers) < limit:
        # how deep each voxel's sphere reaches into what is not covered yet (its radius less the
        # distance to the nearest uncovered voxel); of the deepest that reach the members (one
        # body, as a template must be), the one that covers the most uncovered voxels
        reach = candidate - distance_transform_edt(~uncovered_grid).ravel()[interior] * h
        if centers:
            reach = np.where(gap < candidate, reach, -1.0)
        shortlist = np.argsort(-reach, kind="stable")[:CANDIDATES]
        shortlist = shortlist[reach[shortlist] > 0.0]
        if not len(shortlist):
            break
        uncovered = points[~covered]
        gains = [np.count_nonzero(((uncovered - points[j]) ** 2).sum(axis=1) <= candidate[j] ** 2) for j in shortlist]
        k = int(shortlist[int(np.argmax(gains))])
        c, r = points[k], float(candidate[k])
        centers.append(c)
        radii.append(r)
        distance = np.sqrt(((points - c) ** 2).sum(axis=1))
        covered |= distance <= r
        gap = np.minimum(gap, distance - r)
        uncovered_grid.ravel()[interior] = ~covered
        if tolerance is not None and covered.mean() >= 1.0 - tolerance:
            break
    template = ClumpTemplate.from_members(name, np.array(centers), np.array(radii), density=density)
    mesh_moments = np.linalg.eigvalsh(reference.inertia)
    report = FillReport(len(radii), reference.volume, template.volume, template.volume / reference.volume - 1.0,
                        float(np.abs(template.inertia - mesh_moments).max() / mesh_moments.max()),
                        tuple(int(n) for n in inside.shape), h)
    return template, report


__all__ = ["FillReport", "from_mesh", "mesh_mass_properties"]
