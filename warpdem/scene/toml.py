"""Scene files: TOML with the same names as the Python API (``docs/scene.md``).

Top-level keys are the ``Scene(...)`` arguments; tables ``[materials.NAME]``, ``[[pairs]]``,
``[[spheres]]``, ``[[superquadrics]]``, ``[[planes]]``, ``[[boxes]]``, ``[[meshes]]``, ``[domain]`` mirror
``add_material``, ``set_pair``, ``add_spheres``, ``add_superquadrics``, ``add_plane``, ``add_box``, ``add_mesh`` and
``set_domain`` (spheres get their ids before superquadrics); ``[[clump_templates]]`` and
``[[clumps]]`` mirror ``add_clump_template`` (or ``add_clump_template_from_mesh`` with ``mesh``)
and ``add_clumps``; ``[run]`` and ``[output]`` hold
the ``Simulation`` and run settings the CLI uses. Unknown keys are errors that list the valid ones.
"""

from __future__ import annotations

import contextlib
import re
import sys
from pathlib import Path

import numpy as np

from warpdem.errors import check_flag, check_positive, check_whole_count
from warpdem.scene import generate
from warpdem.scene.packing import lattice_positions, random_orientations, uniform_radii
from warpdem.scene.scene import Scene
from warpdem.scene.stage_schema import check_stages

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENE_KEYS = ("gravity", "contact", "precision", "rolling", "local_damping", "clip_normal_force")
TOP_KEYS = SCENE_KEYS + ("materials", "pairs", "spheres", "superquadrics", "planes", "boxes", "meshes", "domain", "run",
                         "output", "specimen_walls", "stages", "fluid", "clump_templates", "clumps")
MATERIAL_KEYS = ("density", "young", "poisson", "friction", "restitution", "rolling_friction", "normal_stiffness",
                 "stiffness_ratio", "fixed")
PAIR_KEYS = ("materials", "friction", "restitution", "rolling_friction", "normal_stiffness")
SPHERE_KEYS = ("material", "positions", "radius", "radii", "velocities", "angular_velocities", "lattice",
               "radius_range", "seed", "file", "velocity", "random_packing")
# a specimen: a size distribution placed without overlaps in a box (warpdem.generate)
PACKING_KEYS = ("lo", "hi", "porosity", "count", "sieve_sizes", "percent_passing", "lognormal", "uniform")
SUPERQUADRIC_KEYS = ("material", "positions", "lattice", "seed", "half_axes", "exponents", "blockiness",
                     "orientations", "random_orientations", "velocities", "velocity", "angular_velocities")
LATTICE_KEYS = ("lo", "hi", "spacing", "jitter", "count")
CLUMP_TEMPLATE_KEYS = ("name", "centers", "radii", "radius", "density", "mesh", "spheres", "tolerance", "voxels")
CLUMP_KEYS = ("template", "material", "positions", "lattice", "seed", "orientations", "random_orientations",
              "velocities", "velocity", "angular_velocities")
PLANE_KEYS = ("point", "normal", "material", "velocity")
BOX_KEYS = ("lo", "hi", "material", "specimen")
MESH_KEYS = ("file", "vertices", "triangles", "material", "transform", "velocity", "angular_velocity", "center", "name")
DOMAIN_KEYS = ("lo", "hi", "periodic", "deformable")
RUN_KEYS = ("duration", "steps", "dt", "dt_factor", "skin", "allow_overlap", "device", "block_steps")
OUTPUT_KEYS = ("interval", "contacts", "file", "checkpoint", "checkpoint_interval", "vtu")
FLUID_KEYS = ("density", "viscosity", "lo", "hi", "cells", "boundaries", "drag_law", "coupling_interval", "precision",
              "two_way", "advection", "tolerance", "devices", "smoothing_length")


def check_run_settings(run: dict) -> None:
    """The [run] table's values, by type and range (before anything is built)."""
    if "duration" in run:
        check_positive("[run] duration", run["duration"], "s")
    if "steps" in run:
        check_whole_count("[run] steps", run["steps"], "steps")
    for key, unit in (("dt", "s"), ("dt_factor", "-"), ("skin", "m")):
        if key in run:
            check_positive(f"[run] {key}", run[key], unit)
    if "block_steps" in run:
        check_whole_count("[run] block_steps", run["block_steps"], "steps")
    if "allow_overlap" in run:
        check_flag("[run] allow_overlap", run["allow_overlap"])
    if "device" in run and not isinstance(run["device"], str):
        raise ValueError(f"[run] device = {run['device']!r}: must be a string such as \"cpu\" or \"cuda:0\"")


def _check_keys(where: str, table: dict, allowed) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{where}: expected a table, got {table!r}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; valid keys are {', '.join(allowed)}")


def scene_from_toml(path) -> Scene:
    """Read a scene file; ``scene.run_settings`` and ``scene.output_settings`` keep [run] and [output]."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"scene file {str(path)!r}: cannot be read ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise ValueError(f"scene file {str(path)!r}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at "
                         f"position {exc.start}): a scene file is TOML text") from None
    return scene_from_text(text, base_dir=path.parent, name=str(path))


def scene_from_text(text: str, base_dir=Path("."), name: str = "<text>") -> Scene:
    """A scene from TOML text (relative file paths resolve against ``base_dir``)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scene file {name!r}: not valid TOML ({exc})") from exc
    if name == "<text>":
        scene = scene_from_dict(data, base_dir=base_dir)
    else:
        try:
            scene = scene_from_dict(data, base_dir=base_dir)
        except ValueError as exc:  # every message names the file it is about
            raise ValueError(f"scene file {name!r}: {exc}") from exc
    scene.source_text = text
    scene.source_dir = Path(base_dir)
    return scene


def scene_from_dict(data: dict, base_dir=Path(".")) -> Scene:
    if not isinstance(data, dict):
        raise ValueError(f"scene = {data!r}: expected a table of keys")
    _check_keys("top level", data, TOP_KEYS)
    with _in_block("top level"):
        scene = Scene(**{k: data[k] for k in SCENE_KEYS if k in data})
    materials = data.get("materials", {})
    if not isinstance(materials, dict):
        raise ValueError(f"materials = {materials!r}: expected tables [materials.NAME]")
    for name, props in materials.items():
        where = f"[materials.{name}]"
        _check_keys(where, props, MATERIAL_KEYS)
        with _in_block(where):
            scene.add_material(name=name, **props)
    for k, pair in enumerate(_blocks(data, "pairs")):
        where = f"[[pairs]] #{k + 1}"
        _check_keys(where, pair, PAIR_KEYS)
        mats = pair.get("materials")
        if not (isinstance(mats, list) and len(mats) == 2):
            raise ValueError(f"{where} materials = {mats!r}: expected two material names")
        with _in_block(where):
            scene.set_pair(mats[0], mats[1], **{key: v for key, v in pair.items() if key != "materials"})
    for k, block in enumerate(_blocks(data, "spheres")):
        with _in_block(f"[[spheres]] #{k + 1}"):
            _add_sphere_block(scene, block, f"[[spheres]] #{k + 1}", base_dir)
    for k, block in enumerate(_blocks(data, "superquadrics")):
        with _in_block(f"[[superquadrics]] #{k + 1}"):
            _add_superquadric_block(scene, block, f"[[superquadrics]] #{k + 1}")
    for k, block in enumerate(_blocks(data, "clump_templates")):
        with _in_block(f"[[clump_templates]] #{k + 1}"):
            _add_clump_template_block(scene, block, f"[[clump_templates]] #{k + 1}", base_dir)
    for k, block in enumerate(_blocks(data, "clumps")):
        with _in_block(f"[[clumps]] #{k + 1}"):
            _add_clump_block(scene, block, f"[[clumps]] #{k + 1}")
    for k, plane in enumerate(_blocks(data, "planes")):
        where = f"[[planes]] #{k + 1}"
        _check_keys(where, plane, PLANE_KEYS)
        with _in_block(where):
            scene.add_plane(**plane)
    for k, box in enumerate(_blocks(data, "boxes")):
        where = f"[[boxes]] #{k + 1}"
        _check_keys(where, box, BOX_KEYS)
        with _in_block(where):
            scene.add_box(**box)
    for k, block in enumerate(_blocks(data, "meshes")):
        with _in_block(f"[[meshes]] #{k + 1}"):
            _add_mesh_block(scene, block, f"[[meshes]] #{k + 1}", base_dir)
    if "specimen_walls" in data:  # a scene written by to_dict: the specimen box as its six planes
        with _in_block("specimen_walls"):
            walls = [int(w) for w in data["specimen_walls"]]
        if len(walls) != 6 or not all(0 <= w < len(scene.planes) for w in walls):
            raise ValueError(f"specimen_walls = {data['specimen_walls']!r}: expected six wall indices "
                             f"(-x, +x, -y, +y, -z, +z) of the {len(scene.planes)} planes")
        scene.specimen_walls = walls
    if "domain" in data:
        _check_keys("[domain]", data["domain"], DOMAIN_KEYS)
        with _in_block("[domain]"):
            scene.set_domain(**data["domain"])
    if "fluid" in data:
        _check_keys("[fluid]", data["fluid"], FLUID_KEYS)
        with _in_block("[fluid]"):
            scene.add_fluid(**data["fluid"])
    run = data.get("run", {})
    _check_keys("[run]", run, RUN_KEYS)
    check_run_settings(run)
    output = data.get("output", {})
    _check_keys("[output]", output, OUTPUT_KEYS)
    scene.run_settings = dict(run)
    scene.output_settings = dict(output)
    if "stages" in data:
        with _in_block("[[stages]]"):
            scene.stages = check_stages(data["stages"])
    return scene


def _blocks(data: dict, key: str) -> list:
    """The [[key]] blocks of a scene file (a list of tables)."""
    blocks = data.get(key, [])
    if not isinstance(blocks, list) or not all(isinstance(b, dict) for b in blocks):
        raise ValueError(f"{key} = {blocks!r}: expected [[{key}]] blocks (tables)")
    return blocks


@contextlib.contextmanager
def _in_block(where: str):
    """Errors raised while one block of a scene file is built, as ValueError naming the block
    first (a missing key, a value of a type no check expected: never a traceback), whatever the
    message says after it (the API's own message names the argument and the allowed range)."""
    try:
        yield
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as e:
        text = str(e) if not isinstance(e, KeyError) else f"missing key {e}"
        missing = re.findall(r"'(\w+)'", text) if isinstance(e, TypeError) and "required" in text else []
        if missing:
            text = f"missing key(s) {', '.join(missing)}"
        if text.startswith(where):
            raise  # already names the block
        raise ValueError(f"{where}: {text}") from e


def _read_positions_csv(path: Path, where: str) -> np.ndarray:
    """The rows of a comma-separated particle file (columns x, y, z[, radius] [m], '#' comments)."""
    try:
        return np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
    except OSError as exc:
        raise ValueError(f"{where}: cannot read {str(path)!r} ({exc.strerror or exc})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{where}: {str(path)!r} is not comma-separated numbers x, y, z[, radius] [m] "
                         f"({exc})") from None


def _add_mesh_block(scene: Scene, block: dict, where: str, base_dir: Path) -> None:
    """A mesh from a file (relative to the scene file) or from explicit vertices and triangles
    (what to_dict writes, so a checkpoint does not depend on the file)."""
    _check_keys(where, block, MESH_KEYS)
    if ("file" in block) == ("vertices" in block) or ("vertices" in block) != ("triangles" in block):
        raise ValueError(f"{where}: give either file or vertices and triangles")
    options = {k: block[k] for k in ("material", "transform", "velocity", "angular_velocity", "center", "name")
               if k in block}
    if "material" not in options:
        raise ValueError(f"{where}: material is missing")
    if "file" in block:
        scene.add_mesh(base_dir / block["file"], **options)
    else:
        scene.add_mesh(np.asarray(block["vertices"], dtype=np.float64), triangles=block["triangles"], **options)


def _add_sphere_block(scene: Scene, block: dict, where: str, base_dir: Path) -> None:
    _check_keys(where, block, SPHERE_KEYS)
    sources = [k for k in ("positions", "lattice", "file", "random_packing") if k in block]
    if len(sources) != 1:
        raise ValueError(f"{where}: give exactly one of positions, lattice, file or random_packing "
                         f"(got {sources or 'none'})")
    seed = int(block.get("seed", 0))
    radii = None
    if "random_packing" in block:
        positions, radii = _random_packing(block["random_packing"], f"{where} random_packing", seed)
    elif "positions" in block:
        positions = block["positions"]
    elif "lattice" in block:
        _check_keys(f"{where} lattice", block["lattice"], LATTICE_KEYS)
        positions = lattice_positions(seed=seed, **block["lattice"])
    else:
        table = _read_positions_csv(base_dir / block["file"], f"{where} file = {block['file']!r}")
        if table.shape[1] not in (3, 4):
            raise ValueError(f"{where} file = {block['file']!r}: expected columns x, y, z[, radius] [m]")
        positions, radii = table[:, :3], (table[:, 3] if table.shape[1] == 4 else None)
    n = len(positions)
    given = [k for k in ("radius", "radii", "radius_range") if k in block]
    if radii is None and len(given) != 1:
        raise ValueError(f"{where}: give exactly one of radius, radii or radius_range (got {given or 'none'})")
    if "radius" in block:
        radii = block["radius"]
    elif "radii" in block:
        radii = block["radii"]
    elif "radius_range" in block:
        lo, hi = block["radius_range"]
        radii = uniform_radii(n, lo, hi, seed=seed + 1)
    velocities = _block_velocities(block, n)
    scene.add_spheres(positions, radii, block.get("material"), velocities=velocities,
                      angular_velocities=block.get("angular_velocities"))


def _random_packing(spec: dict, where: str, seed: int):
    """[[spheres]] random_packing = {lo, hi, porosity | count, and one size distribution:
    sieve_sizes + percent_passing, lognormal = [d50, sigma], or uniform = [d_min, d_max]} [m]."""

    _check_keys(where, spec, PACKING_KEYS)
    if "lo" not in spec or "hi" not in spec:
        raise ValueError(f"{where}: needs the box lo and hi [m]")
    distributions = [k for k in ("sieve_sizes", "lognormal", "uniform") if k in spec]
    if len(distributions) != 1:
        raise ValueError(f"{where}: give exactly one size distribution: sieve_sizes (with percent_passing), "
                         f"lognormal = [d50, sigma] or uniform = [d_min, d_max] (got {distributions or 'none'})")
    if ("porosity" in spec) == ("count" in spec):
        raise ValueError(f"{where}: give exactly one of porosity and count")
    lo, hi = np.asarray(spec["lo"], float), np.asarray(spec["hi"], float)
    count = int(spec["count"]) if "count" in spec else None
    if count is None:  # enough candidates to fill the box to the porosity, by the distribution's mean volume
        count = 1000
    while True:
        if "sieve_sizes" in spec:
            if "percent_passing" not in spec:
                raise ValueError(f"{where}: sieve_sizes needs percent_passing")
            d = generate.sieve_curve_diameters(spec["sieve_sizes"], spec["percent_passing"], count, seed=seed)
        elif "lognormal" in spec:
            d = generate.lognormal_diameters(*spec["lognormal"], count, seed=seed)
        else:
            d = generate.uniform_diameters(*spec["uniform"], count, seed=seed)
        solid = float(np.sum(np.pi / 6.0 * d**3)) / float(np.prod(hi - lo))
        if "count" in spec or solid >= 1.0 - spec["porosity"]:
            break
        count = int(count * 1.5 * (1.0 - spec["porosity"]) / solid) + 1
    positions, radii = generate.random_packing(lo, hi, d, porosity=spec.get("porosity"), seed=seed + 1)
    return positions, radii


def _add_superquadric_block(scene: Scene, block: dict, where: str) -> None:
    _check_keys(where, block, SUPERQUADRIC_KEYS)
    if "half_axes" not in block:
        raise ValueError(f"{where}: half_axes = [a, b, c] [m] is required")
    positions, orientations = _positions_and_orientations(block, where)
    n = len(positions)
    velocities = _block_velocities(block, n)
    scene.add_superquadrics(positions, block["half_axes"], exponents=block.get("exponents"),
                            blockiness=block.get("blockiness"), material=block.get("material"),
                            orientations=orientations, velocities=velocities,
                            angular_velocities=block.get("angular_velocities"))


def _add_clump_template_block(scene: Scene, block: dict, where: str, base_dir: Path) -> None:
    _check_keys(where, block, CLUMP_TEMPLATE_KEYS)
    if "name" not in block:
        raise ValueError(f"{where}: name is required")
    if "mesh" in block:
        if "centers" in block or "radii" in block or "radius" in block:
            raise ValueError(f"{where}: give members (centers and radii) or a mesh, not both")
        scene.add_clump_template_from_mesh(block["name"], Path(base_dir) / block["mesh"], spheres=block.get("spheres"),
                                           tolerance=block.get("tolerance"), voxels=block.get("voxels", 48),
                                           density=block.get("density"))
        return
    extra = [k for k in ("spheres", "tolerance", "voxels") if k in block]
    if extra:
        raise ValueError(f"{where}: {', '.join(extra)} only go with a mesh")
    radii = [k for k in ("radii", "radius") if k in block]
    if "centers" not in block or len(radii) != 1:
        raise ValueError(f"{where}: give centers (M, 3) [m] and one of radii (M) or radius [m]")
    scene.add_clump_template(block["name"], block["centers"], block[radii[0]], density=block.get("density"))


def _add_clump_block(scene: Scene, block: dict, where: str) -> None:
    _check_keys(where, block, CLUMP_KEYS)
    positions, orientations = _positions_and_orientations(block, where)
    scene.add_clumps(positions, block.get("template"), orientations=orientations, material=block.get("material"),
                     velocities=_block_velocities(block, len(positions)),
                     angular_velocities=block.get("angular_velocities"))


def _positions_and_orientations(block: dict, where: str):
    """A block's positions (``positions`` or a ``lattice``) and orientations (``orientations`` or
    ``random_orientations = true``, seeded by ``seed``)."""
    sources = [k for k in ("positions", "lattice") if k in block]
    if len(sources) != 1:
        raise ValueError(f"{where}: give exactly one of positions or lattice (got {sources or 'none'})")
    seed = int(block.get("seed", 0))
    if "lattice" in block:
        _check_keys(f"{where} lattice", block["lattice"], LATTICE_KEYS)
        positions = lattice_positions(seed=seed, **block["lattice"])
    else:
        positions = block["positions"]
    orientations = block.get("orientations")
    if block.get("random_orientations", False):
        if orientations is not None:
            raise ValueError(f"{where}: give orientations or random_orientations = true, not both")
        orientations = random_orientations(len(positions), seed=seed + 2)
    return positions, orientations


def _block_velocities(block: dict, n: int):
    """A block's velocities: ``velocities`` per particle, or one ``velocity`` for all (or None)."""
    if "velocity" in block:
        return np.tile(np.asarray(block["velocity"], dtype=np.float64), (n, 1))
    return block.get("velocities")


def scene_to_dict(scene: Scene, include_particles: bool = True) -> dict:
    """The scene as plain data in the TOML schema (particles as explicit lists)."""
    out = {
        "gravity": list(scene.gravity), "contact": scene.contact, "precision": scene.precision,
        "rolling": scene.rolling, "local_damping": scene.local_damping, "clip_normal_force": scene.clip_normal_force,
        "materials": {
            m.name: {k: getattr(m, k) for k in MATERIAL_KEYS
                     if getattr(m, k) is not None and not (k == "fixed" and not m.fixed)}
            for m in scene.materials.values()
        },
        "pairs": [
            {"materials": list(key), **{k: v for k, v in vars(p).items() if v is not None}}
            for key, p in scene.pairs.items()
        ],
        "planes": [
            {"point": list(w.point), "normal": list(w.normal), "material": w.material, "velocity": list(w.velocity)}
            for w in scene.planes
        ],
    }
    if scene.meshes:
        out["meshes"] = [
            {"name": m.name, "material": m.material, "vertices": m.vertices.tolist(), "triangles": m.triangles.tolist(),
             "velocity": list(m.velocity), "angular_velocity": list(m.angular_velocity), "center": list(m.center)}
            for m in scene.meshes
        ]
    if scene.specimen_walls is not None:
        out["specimen_walls"] = list(scene.specimen_walls)
    if scene.domain is not None:
        out["domain"] = {"lo": list(scene.domain.lo), "hi": list(scene.domain.hi), "periodic": list(scene.domain.periodic),
                         "deformable": scene.domain.deformable}
    if scene.fluid is not None:
        f = scene.fluid
        out["fluid"] = {key: getattr(f, key) for key in FLUID_KEYS if key != "boundaries" and getattr(f, key) is not None}
        out["fluid"].update(lo=list(f.lo), hi=list(f.hi), cells=list(f.cells))
        out["fluid"]["boundaries"] = {side: {"kind": b.kind, "value": b.value, "rate": b.rate}
                                      for side, b in f.boundaries.items()}
    if scene.clump_templates:
        out["clump_templates"] = [
            {"name": t.name, "centers": t.source_centers.tolist(), "radii": t.source_radii.tolist(),
             **({} if t.density is None else {"density": t.density})} for t in scene.clump_templates.values()
        ]
    if include_particles and scene.clumps:
        out["clumps"] = [
            {"template": c.template, "material": c.material, "positions": c.positions.tolist(),
             "orientations": c.orientations.tolist(), "velocities": c.velocities.tolist(),
             "angular_velocities": c.angular_velocities.tolist()} for c in scene.clumps
        ]
    if include_particles:
        p = scene.particles
        if p.is_superquadric.any() and (~p.is_superquadric).any() and \
                np.flatnonzero(~p.is_superquadric).max() > np.flatnonzero(p.is_superquadric).min():
            raise ValueError("scene_to_dict: a sphere was added after a superquadric; a scene file adds all spheres "
                             "first, so it could not keep the particle ids")
        names = scene.material_names()
        # one block per run of equal material (and shape, for superquadrics), so that the ids are kept
        key = p.material.astype(np.int64) * (len(scene.shapes) + 2) + (p.shape + 1)
        cuts = np.flatnonzero(np.diff(key)) + 1
        out["spheres"], out["superquadrics"] = [], []
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, p.count]) if p.count else ():  # (no particles: no blocks)
            block = {
                "material": names[int(p.material[a])],
                "positions": p.position[a:b].tolist(),
                "velocities": p.velocity[a:b].tolist(),
                "angular_velocities": p.angular_velocity[a:b].tolist(),
            }
            if p.shape[a] < 0:
                out["spheres"].append({**block, "radii": p.radius[a:b].tolist()})
            else:
                shape = scene.shapes[int(p.shape[a])]
                out["superquadrics"].append({**block, "half_axes": list(shape.half_axes),
                                             "exponents": list(shape.exponents),
                                             "orientations": p.orientation[a:b].tolist()})
    return out
