"""Reading a results file (HDF5, docs/output.md): the format's names, the reader that cuts a
killed run's datasets to its complete snapshots, and ``repair`` for other HDF5 tools. The writer
is :mod:`warpdem.io.hdf5`; the VTU export reads through this module."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np

FORMAT = "warpdem-results"
FORMAT_VERSION = 3

CONTACT_FIELDS = {  # the stored fields of a contact: (shape of one row, dtype)
    "i": ((), np.int64),
    "j": ((), np.int64),
    "wall": ((), np.int64),
    "mesh": ((), np.int64),
    "normal": ((3,), np.float64),
    "overlap": ((), np.float64),
    "normal_force": ((), np.float64),
    "tangential_force": ((3,), np.float64),
    "point": ((3,), np.float64),
}


def read_results(path) -> dict:
    """Read a results file into NumPy arrays: ``{"time", "step", "position", ..., "attrs"}``.

    Contacts, when stored, come as ``result["contacts"][k]``: a dict of arrays for snapshot k.
    A coupled run adds ``fluid_porosity``, ``fluid_pressure`` [Pa] (excess pore pressure),
    ``fluid_velocity`` [m/s] (cell-centred, (S, nx, ny, nz, 3)), ``fluid_flux_x|y|z`` [m/s] (face
    fluxes), ``fluid_boundary_pressure_<side>`` [Pa] and ``fluid_grid`` (lo, hi, cells, periodic).
    A file from a killed run is cut to the snapshots that were completely written.
    """
    with open_results(path) as f:
        complete = complete_snapshots(f)
        out = {name: ds[:complete] for name, ds in f["snapshots"].items()}
        if "contacts" in f:
            c = f["contacts"]
            firsts, counts = c["first"][()], c["count"][()]
            fields = {name: c[name][()] for name in CONTACT_FIELDS if name in c}  # older files: no "mesh"
            out["contacts"] = [
                {name: a[first:first + count] for name, a in fields.items()}
                for first, count in zip(firsts[:complete], counts[:complete])
            ]
        out.update(read_fixed_part(f))
    return out


@contextmanager
def open_results(path):
    """A results file open for reading (SWMR: also a running or killed writer's), its format
    checked; every failure to open or read it is an OSError or ValueError naming the file."""
    try:
        f = h5py.File(path, "r", libver="latest", swmr=True)
    except OSError as exc:
        raise OSError(f"results file {str(path)!r}: cannot be opened as HDF5 ({exc})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a warpdem results file (format attribute {f.attrs.get('format')!r})")
        try:
            yield f
        except KeyError as exc:
            raise ValueError(f"results file {str(path)!r}: incomplete or damaged ({exc})") from None


def complete_snapshots(f) -> int:
    """The snapshots an open results file holds completely: a kill between two appends leaves
    some datasets a row longer than others."""
    lengths = [ds.shape[0] for ds in f["snapshots"].values()]
    if "contacts" in f:
        lengths += [f["contacts/first"].shape[0], f["contacts/count"].shape[0]]
    return min(lengths, default=0)


def repair_results(path, out=None) -> tuple[Path, int]:
    """Rewrite the results file of a killed run (HDF5 keeps a writer's "open for write" flag in a
    file SWMR left open: plain ``h5py.File(path)`` and HDF5 tools then refuse it) as a closed file
    of its complete snapshots, to ``out`` (default: in place, through a temporary file renamed
    over it). Returns (the repaired file, its snapshot count). A closed file is rewritten the same
    way (cut to its complete snapshots), so repairing twice is harmless."""
    path = Path(path)
    target = Path(out) if out is not None else path
    tmp = target.with_name(f".{target.name}.repair-{os.getpid()}")
    try:
        with open_results(path) as src, h5py.File(tmp, "w", libver="latest") as dst:
            complete = complete_snapshots(src)
            dst.attrs.update(src.attrs)
            for name in src:
                src.copy(src[name], dst, name=name)
            for ds in dst["snapshots"].values():
                ds.resize(complete, axis=0)
            if "contacts" in dst:
                c = dst["contacts"]
                c["first"].resize(complete, axis=0)
                c["count"].resize(complete, axis=0)
                rows = int(c["first"][complete - 1] + c["count"][complete - 1]) if complete else 0
                for name in CONTACT_FIELDS:
                    if name in c:
                        c[name].resize(rows, axis=0)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target, complete


def read_fixed_part(f) -> dict:
    """What does not change between snapshots, from an open results file: radius, material,
    shape, shape_half_axes, shape_exponents, wall_normal, meshes (a list of {name, vertices, triangles,
    center}), fluid_grid (coupled runs), attrs."""
    out = {name: f[f"particles/{name}"][()] for name in ("radius", "material", "shape", "fixed")
           if name != "fixed" or "particles/fixed" in f}
    out.update(shape_half_axes=f["shapes/half_axes"][()], shape_exponents=f["shapes/exponents"][()],
               wall_normal=f["walls/normal"][()])
    out["meshes"] = [
        {"name": str(g.attrs["name"]), "vertices": g["vertices"][()], "triangles": g["triangles"][()],
         "center": g["center"][()]}
        for _, g in sorted(f["meshes"].items(), key=lambda item: int(item[0]))
    ] if "meshes" in f else []
    if "fluid" in f:
        out["fluid_grid"] = {key: np.asarray(value) for key, value in f["fluid"].attrs.items()}
    out["attrs"] = dict(f.attrs)
    return out
