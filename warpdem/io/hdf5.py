"""HDF5 results (schema in ``docs/output.md``), written so a killed run leaves a readable file.

The file is opened in HDF5's single-writer/multiple-reader (SWMR) mode: every dataset is created
up front with an unlimited first axis, and each snapshot only appends and flushes. HDF5 orders
SWMR metadata writes so that the file is consistent at every moment, so a run killed at any point
leaves a file holding every completed snapshot (and it can be read while the run goes on).
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from warpdem._version import __version__
# the format and the reader (warpdem.io.results), also read from here as the one results module
from warpdem.io.results import repair_results  # noqa: F401
from warpdem.io.results import (CONTACT_FIELDS, FORMAT, FORMAT_VERSION, complete_snapshots, open_results,  # noqa: F401
                                read_fixed_part, read_results)
from warpdem.io.vtu import VTUWriter


class HDF5Writer:
    """Append particle snapshots, monitors and (optionally) contacts to one HDF5 file.

    Args:
        path: file to create (overwritten).
        contacts: also store every contact at each snapshot.
        scene_text: the scene as TOML text, stored for provenance (optional).
        vtu: a directory: each snapshot is also written for ParaView as it is taken
            (:class:`warpdem.vtu.VTUWriter`: the same files as ``warpdem export``).
    """

    def __init__(self, path, contacts: bool = False, scene_text: str | None = None, vtu=None):
        self.path = Path(path)
        self.store_contacts = contacts
        self.scene_text = scene_text
        self.file = None
        self.snapshots = 0
        self.vtu = None
        if vtu is not None:
            self.vtu = VTUWriter(vtu)

    def start(self, header: dict) -> None:
        """Create the file from a :func:`results_header`."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        f = h5py.File(self.path, "w", libver="latest")
        f.attrs.update(header["attrs"])
        for group, datasets in header["fixed"].items():
            g = f.create_group(group)
            for name, value in datasets.items():
                g[name] = value
        meshes = f.create_group("meshes")
        for k, mesh in enumerate(header["meshes"]):
            g = meshes.create_group(str(k))
            g["vertices"], g["triangles"], g["center"] = mesh["vertices"], mesh["triangles"], mesh["center"]
            g.attrs["name"] = mesh["name"]
        n, w, mc = header["attrs"]["particle_count"], len(header["fixed"]["walls"]["point"]), len(header["meshes"])
        s = f.create_group("snapshots")
        for name in ("time", "kinetic_energy", "coordination_number", "max_overlap_ratio"):
            s.create_dataset(name, (0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
        s.create_dataset("step", (0,), maxshape=(None,), dtype=np.int64, chunks=(256,))
        s.create_dataset("wall_force", (0, w, 3), maxshape=(None, w, 3), dtype=np.float64, chunks=True)
        s.create_dataset("wall_point", (0, w, 3), maxshape=(None, w, 3), dtype=np.float64, chunks=True)
        for name, shape in (("mesh_force", (mc, 3)), ("mesh_torque", (mc, 3)), ("mesh_pivot", (mc, 3)),
                            ("mesh_rotation", (mc, 3, 3))):
            s.create_dataset(name, (0, *shape), maxshape=(None, *shape), dtype=np.float64, chunks=True)
        for name in ("position", "velocity", "angular_velocity"):
            s.create_dataset(name, (0, n, 3), maxshape=(None, n, 3), dtype=np.float64, chunks=(1, n, 3))
        s.create_dataset("orientation", (0, n, 4), maxshape=(None, n, 4), dtype=np.float64, chunks=(1, n, 4))
        if header["fluid"] is not None:  # the fluid grid's fields, cell-centred (coupling.coupled.fields)
            grid = f.create_group("fluid")
            grid.attrs.update(header["fluid"])
            for name, shape in fluid_field_shapes(header["fluid"]["cells"], header["fluid"]["periodic"]):
                s.create_dataset(name, (0, *shape), maxshape=(None, *shape), dtype=np.float64, chunks=(1, *shape))
        if self.store_contacts:
            create_contact_datasets(f)
        f.swmr_mode = True
        self.file = f

    def write(self, sim, monitor=None) -> None:
        """Append the current state of ``sim`` (and its ``monitor``, computed if not given)."""
        if self.file is None:
            self.start(results_header(sim.scene, dt=sim.dt, dt_critical=sim.dt_critical, device=str(sim.device),
                                      periodic=sim.model.periodic, box_length=sim.model.box_length,
                                      scene_text=self.scene_text))
        mon = monitor if monitor is not None else sim.monitor(warn=False)
        row = {
            "time": mon.time, "step": mon.step, "kinetic_energy": mon.kinetic_energy,
            "coordination_number": mon.coordination_number, "max_overlap_ratio": mon.max_overlap_ratio,
            "wall_force": mon.wall_forces, "wall_point": sim.wall_points(), "position": sim.positions(), "velocity": sim.velocities(),
            "angular_velocity": sim.angular_velocities(), "orientation": sim.orientations(),
        }
        poses = [mw.pose(sim.time) for mw in sim.scene.meshes]
        row.update(mesh_force=mon.mesh_forces, mesh_torque=mon.mesh_torques,
                   mesh_rotation=np.array([r for r, _ in poses]).reshape(-1, 3, 3),
                   mesh_pivot=np.array([c for _, c in poses]).reshape(-1, 3))
        if sim.fluid is not None:
            row.update({f"fluid_{name}": value for name, value in sim.fluid.fields().items()})
        self.append(row, sim.contacts() if self.store_contacts else None)

    def append(self, row: dict, contacts: dict | None = None) -> None:
        """Append one snapshot: ``row`` holds every snapshot dataset's value (the file must be
        open: :meth:`write` opens it, or :meth:`start` with a :func:`results_header`)."""
        f = self.file
        s = f["snapshots"]
        k = self.snapshots
        for name, value in row.items():
            append_rows(s[name], k, [value])
        if self.vtu is not None:
            self.vtu.write(f, row, contacts)
        if self.store_contacts:
            append_contacts(f["contacts"], k, contacts)
        self.snapshots += 1

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def results_header(scene, *, dt: float, dt_critical: float, device: str, periodic, box_length,
                   scene_text: str | None = None) -> dict:
    """What a results file holds besides its snapshots, for ``scene`` run at ``dt`` on ``device``:
    ``attrs``, ``fixed`` (groups of datasets), ``meshes`` and ``fluid`` (grid attributes or None)."""

    p = scene.particles
    fixed_particles = scene.fixed_particles()
    w = len(scene.planes)
    attrs = dict(
        format=FORMAT, format_version=FORMAT_VERSION, warpdem_version=__version__, dt=dt, dt_critical=dt_critical,
        device=device, precision=scene.precision, contact=scene.contact, particle_count=p.count,
        scene=scene_text or "", material_names=json.dumps(scene.material_names()),
        periodic=np.array(periodic, dtype=bool), box_length=np.asarray(box_length, np.float64),
    )
    fixed = {
        "particles": {"radius": p.radius, "material": p.material, "shape": p.shape,
                      # 1 for a particle of a fixed material (only where a scene has some)
                      **({"fixed": fixed_particles.astype(np.int8)} if fixed_particles.any() else {})},
        "shapes": {
            "half_axes": np.array([q.half_axes for q in scene.shapes], dtype=np.float64).reshape(-1, 3),
            "exponents": np.array([q.exponents for q in scene.shapes], dtype=np.float64).reshape(-1, 2),
        },
        "walls": {name: np.array([getattr(pl, name) for pl in scene.planes], dtype=np.float64).reshape(w, 3)
                  for name in ("point", "normal", "velocity")},
    }
    meshes = [{"name": mw.name, "vertices": mw.vertices, "triangles": mw.triangles, "center": np.asarray(mw.center)}
              for mw in scene.meshes]
    fluid = None
    if scene.fluid is not None:
        fluid = dict(lo=np.asarray(scene.fluid.lo), hi=np.asarray(scene.fluid.hi), cells=np.asarray(scene.fluid.cells),
                     periodic=np.array([k[0] == "periodic" for k in scene.fluid.kinds()]))
    return {"attrs": attrs, "fixed": fixed, "meshes": meshes, "fluid": fluid}


def fluid_spec_shapes(spec) -> tuple:
    """fluid_field_shapes of a scene's FluidSpec."""
    return fluid_field_shapes(spec.cells, [kinds[0] == "periodic" for kinds in spec.kinds()])


def fluid_field_shapes(cells, periodic) -> tuple:
    """(snapshot dataset, shape of one snapshot's value) of the fluid's fields (coupling.coupled.fields)
    on ``cells``, with ``periodic`` per axis (a bounded axis has one face more than cells, and two sides)."""
    cells = tuple(int(c) for c in cells)
    out = [("fluid_porosity", cells), ("fluid_pressure", cells), ("fluid_velocity", (*cells, 3))]
    for a in range(3):
        faces = list(cells)
        faces[a] += 0 if periodic[a] else 1
        out.append((f"fluid_flux_{'xyz'[a]}", tuple(faces)))
    for a in range(3):
        if not periodic[a]:
            out += [(f"fluid_boundary_pressure_{'xyz'[a]}{side}", cells[:a] + cells[a + 1:]) for side in "-+"]
    return tuple(out)


def append_rows(ds, start: int, values) -> None:
    """Write ``values`` (rows) at ``start`` of the growable dataset ``ds`` and flush it (SWMR:
    readers see whole rows)."""
    values = np.asarray(values)
    ds.resize(start + len(values), axis=0)
    ds[start:] = values
    ds.flush()


def create_contact_datasets(f) -> None:
    """The growable ``contacts`` group of a results file (or a rank's part): per snapshot its
    ``first`` row and ``count``, and the rows of CONTACT_FIELDS."""
    c = f.create_group("contacts")
    for name in ("first", "count"):
        c.create_dataset(name, (0,), maxshape=(None,), dtype=np.int64, chunks=(256,))
    for name, (shape, dtype) in CONTACT_FIELDS.items():
        c.create_dataset(name, (0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=(4096, *shape))


def append_contacts(group, snapshot: int, contacts: dict) -> None:
    """Append snapshot ``snapshot``'s ``contacts`` (Simulation.contacts fields) to a group made by
    :func:`create_contact_datasets`."""
    first = group["i"].shape[0]
    for name in CONTACT_FIELDS:
        append_rows(group[name], first, contacts[name])
    append_rows(group["first"], snapshot, [first])
    append_rows(group["count"], snapshot, [len(contacts["i"])])
