"""ParaView output: VTU files per snapshot and .pvd time collections (via meshio).

``export_vtu(results.h5, out_dir)`` (``warpdem export RESULTS.h5 --vtu DIR``) writes, for every
snapshot k of a results file:

- ``particles_K.vtu``: one vertex per particle with ``radius`` [m] (bounding radius for a
  superquadric), ``velocity`` [m/s], ``angular_velocity`` [rad/s], ``material`` and ``id``,
  ``fixed`` (1 for a particle of a fixed material, where a scene has some), and for superquadrics ``orientation`` (w, x, y, z), ``half_axes`` [m] and ``exponents``
  (eps1, eps2; 0 for spheres). In ParaView: Glyph by sphere scaled by ``radius``.
- ``contacts_K.vtu`` (when the file stores contacts): one line cell per contact from the centre
  of i to the centre of j (for a periodic pair, to j's image next to i; for a wall, to the
  contact point), with ``normal_force`` [N], ``tangential_force`` [N], ``normal``, ``overlap`` [m]:
  the force-chain view (Tube filter scaled by ``normal_force``).
- ``walls_K.vtu``: each plane as a quad clipped to the box around the particles (a margin of
  two largest radii), at its position at that snapshot.

- ``meshes_K.vtu`` (scenes with mesh walls): every mesh's triangles where the mesh is at that
  snapshot, with cell data ``mesh`` (its index).
- ``fluid_K.vtu`` (coupled runs): the fluid grid as hexahedral cells with ``porosity``,
  ``pressure`` [Pa] (excess pore pressure) and ``velocity`` [m/s] (interstitial, cell-centred).

and ``particles.pvd``, ``contacts.pvd``, ``walls.pvd``, ``meshes.pvd``, ``fluid.pvd`` listing the files with their times, which
ParaView opens as time series. ``HDF5Writer(path, vtu=DIR)`` (``[output] vtu = "DIR"``) writes the
same files while the run goes on (:class:`VTUWriter`; walls clipped to each snapshot's particles).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from warpdem.io.results import read_fixed_part, read_results


def _particle_mesh(res: dict, k: int):
    import meshio

    x = res["position"][k]
    n = len(x)
    shape = res["shape"]
    half_axes = np.zeros((n, 3))
    exponents = np.zeros((n, 2))
    sq = shape >= 0
    if sq.any():
        half_axes[sq] = res["shape_half_axes"][shape[sq]]
        exponents[sq] = res["shape_exponents"][shape[sq]]
    point_data = {
        "radius": res["radius"].astype(np.float64), "velocity": res["velocity"][k],
        "angular_velocity": res["angular_velocity"][k], "material": res["material"].astype(np.int32),
        "id": np.arange(n, dtype=np.int32),
    }
    if sq.any():
        point_data.update(orientation=res["orientation"][k], half_axes=half_axes, exponents=exponents)
    if "fixed" in res:
        point_data["fixed"] = res["fixed"].astype(np.int32)
    return meshio.Mesh(x, [("vertex", np.arange(n).reshape(-1, 1))], point_data=point_data)


def _contact_mesh(res: dict, k: int):
    import meshio

    c = res["contacts"][k]
    x = res["position"][k]
    start = x[c["i"]]
    pair = c["j"] >= 0
    # the other end: j's centre as seen from i (a periodic pair drawn next to i, not across the
    # box), or the wall contact point
    d = x[np.where(pair, c["j"], 0)] - start
    periodic = np.asarray(res["attrs"].get("periodic", [False] * 3), dtype=bool)
    box = np.asarray(res["attrs"].get("box_length", [1.0] * 3), dtype=np.float64)
    d = np.where(periodic, d - box * np.round(d / box), d)
    end = np.where(pair[:, None], start + d, c["point"])
    m = len(start)
    points = np.concatenate([start, end]).reshape(-1, 3)
    lines = np.stack([np.arange(m), np.arange(m) + m], axis=1).astype(np.int64).reshape(-1, 2)
    cell_data = {name: [np.asarray(c[name], dtype=np.float64)] for name in ("normal_force", "overlap")}
    cell_data["tangential_force"] = [np.asarray(c["tangential_force"], np.float64).reshape(-1, 3)]
    cell_data["normal"] = [np.asarray(c["normal"], np.float64).reshape(-1, 3)]
    return meshio.Mesh(points, [("line", lines)], cell_data=cell_data)


def _wall_mesh(points: np.ndarray, normals: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Each plane as a quad spanning the box [lo, hi] in its two in-plane directions."""
    import meshio

    centre, size = 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))
    verts, quads = [], []
    for p, n in zip(points, normals):
        n = n / np.linalg.norm(n)
        t1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        foot = centre - np.dot(centre - p, n) * n  # the box centre projected on the plane
        half = 0.5 * size
        base = len(verts)
        verts += [foot + half * (a * t1 + b * t2) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        quads.append([base, base + 1, base + 2, base + 3])
    return meshio.Mesh(np.array(verts).reshape(-1, 3), [("quad", np.array(quads, dtype=np.int64).reshape(-1, 4))],
                       cell_data={"wall": [np.arange(len(quads), dtype=np.int32)]})


def _triangle_meshes(res: dict, k: int):
    """The mesh walls at snapshot k: corners placed by the stored pose, x = pivot + R (X - c)."""
    import meshio

    points, triangles, index, offset = [], [], [], 0
    for m, mesh in enumerate(res["meshes"]):
        rot, pivot = res["mesh_rotation"][k, m], res["mesh_pivot"][k, m]
        points.append(pivot + (mesh["vertices"] - mesh["center"]) @ rot.T)
        triangles.append(mesh["triangles"] + offset)
        index.append(np.full(len(mesh["triangles"]), m, dtype=np.int32))
        offset += len(mesh["vertices"])
    return meshio.Mesh(np.concatenate(points), [("triangle", np.concatenate(triangles))],
                       cell_data={"mesh": [np.concatenate(index)]})


def _fluid_mesh(res: dict, k: int):
    """The fluid grid as hexahedra (meshio writes no structured grids) with its cell fields."""
    import meshio

    grid = res["fluid_grid"]
    cells = np.asarray(grid["cells"], dtype=np.int64)
    axes = [np.linspace(grid["lo"][a], grid["hi"][a], cells[a] + 1) for a in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    node = np.arange(len(points)).reshape(*(cells + 1))
    i, j, m = (g.ravel() for g in np.meshgrid(*(np.arange(c) for c in cells), indexing="ij"))
    hexes = np.stack([node[i, j, m], node[i + 1, j, m], node[i + 1, j + 1, m], node[i, j + 1, m],
                      node[i, j, m + 1], node[i + 1, j, m + 1], node[i + 1, j + 1, m + 1], node[i, j + 1, m + 1]],
                     axis=1)
    cell_data = {name: [res[f"fluid_{name}"][k].reshape(-1)] for name in ("porosity", "pressure")}
    cell_data["velocity"] = [res["fluid_velocity"][k].reshape(-1, 3)]
    return meshio.Mesh(points, [("hexahedron", hexes)], cell_data=cell_data)


def write_pvd(path: Path, entries) -> None:
    """A ParaView collection: ``entries`` of (time [s], file name relative to the pvd)."""
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "  <Collection>"]
    lines += [f'    <DataSet timestep="{float(t)!r}" part="0" file={quoteattr(name)}/>' for t, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    Path(path).write_text("\n".join(lines))


def _snapshot_meshes(res: dict, k: int, lo: np.ndarray, hi: np.ndarray) -> dict:
    """Snapshot k of results ``res`` as {series: mesh}: particles, and where the results have
    them contacts, walls (quads over the box [lo, hi]) and the fluid grid."""
    meshes = {"particles": _particle_mesh(res, k)}
    if "contacts" in res:
        meshes["contacts"] = _contact_mesh(res, k)
    if len(res["wall_normal"]) and "wall_point" in res:
        meshes["walls"] = _wall_mesh(res["wall_point"][k], res["wall_normal"], lo, hi)
    if res.get("meshes") and "mesh_rotation" in res:
        meshes["meshes"] = _triangle_meshes(res, k)
    if "fluid_grid" in res:
        meshes["fluid"] = _fluid_mesh(res, k)
    return meshes


def _particle_box(positions: np.ndarray, radius: np.ndarray):
    """The box around the particle centres ``positions`` (any shape (..., 3)), two largest radii wider."""
    r_max = float(np.max(radius)) if len(radius) else 0.0
    x = positions.reshape(-1, 3)
    return x.min(axis=0) - 2 * r_max, x.max(axis=0) + 2 * r_max


class VTUWriter:
    """Write each snapshot's VTU files as a run takes it (``HDF5Writer(..., vtu=DIR)``), keeping
    the .pvd collections current: ParaView can open a run while it goes on."""

    def __init__(self, out_dir):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.entries = {"particles": [], "contacts": [], "walls": [], "meshes": [], "fluid": []}
        self._fixed = None  # the results file's fixed part, read at the first snapshot

    def write(self, results_file, row: dict, contacts=None) -> None:
        """One snapshot: ``row`` as the results writer appends it, ``contacts`` from sim.contacts()."""
        if self._fixed is None:
            self._fixed = read_fixed_part(results_file)
        res = dict(self._fixed)
        res.update({name: np.asarray(value)[None] for name, value in row.items()})
        if contacts is not None:
            res["contacts"] = [contacts]
        tag = f"{len(self.entries['particles']):05d}"
        for series, mesh in _snapshot_meshes(res, 0, *_particle_box(res["position"][0], res["radius"])).items():
            name = f"{series}_{tag}.vtu"
            mesh.write(self.out / name)
            self.entries[series].append((float(row["time"]), name))
            write_pvd(self.out / f"{series}.pvd", self.entries[series])


def export_vtu(results_path, out_dir) -> dict:
    """Convert a results file into VTU snapshots and .pvd collections in ``out_dir``; returns
    {series: [file paths]}."""
    res = read_results(results_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    times = res["time"]
    width = max(4, len(str(len(times) - 1)))
    written = {"particles": [], "contacts": [], "walls": [], "meshes": [], "fluid": []}
    lo, hi = _particle_box(res["position"], res["radius"])
    for k in range(len(times)):
        tag = f"{k:0{width}d}"
        for series, mesh in _snapshot_meshes(res, k, lo, hi).items():
            path = out / f"{series}_{tag}.vtu"
            mesh.write(path)
            written[series].append(path)
    for series, paths in written.items():
        if paths:
            write_pvd(out / f"{series}.pvd", [(t, p.name) for t, p in zip(times, paths)])
    return written
