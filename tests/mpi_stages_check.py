"""Run under ``mpiexec -n K`` (argument ``box``, the default, or ``cell``): a scene's ``[[stages]]``
(radius expansion, isotropic compression, a hold, drained triaxial shear) in a specimen box or a
deformable periodic cell, by ``warpdem run`` on K ranks against the same stages on one
Simulation, bit for bit (rows sorted by particle id in both): every stage file's report, specimen
state, shear record and scene; then the shear stage again from the ranks' checkpoint of the stage
before it, on other boxes (tests/test_mpi.py starts it)."""

import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

os.environ["WARPDEM_STEP_TUNING"] = "rows_by_id=1"

import h5py  # noqa: E402
import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402

from warpdem.apps import cli
from warpdem.scene.toml import scene_from_text  # noqa: E402
from warpdem.specimen import stages  # noqa: E402

SCENE = """
gravity = [0.0, 0.0, 0.0]
precision = "float64"
[materials.sand]
density = 2650.0
young = 3e8
poisson = 0.25
friction = 0.5
restitution = 0.3
[materials.platen]
young = 3e9
poisson = 0.25
restitution = 0.3
[[spheres]]
material = "sand"
seed = 3
random_packing = { lo = [0.0, 0.0, 0.0], hi = [0.008, 0.006, 0.006], porosity = 0.75, uniform = [0.8e-3, 1.0e-3] }
[[boxes]]
lo = [0.0, 0.0, 0.0]
hi = [0.008, 0.006, 0.006]
material = "platen"
specimen = true
[[stages]]
name = "grow"
procedure = "radius_expansion"
porosity = 0.66
growth_per_step = 2e-4
check_every = 64
unbalanced = 0.2
max_time = 0.002
friction = 0.2
[[stages]]
name = "consolidate"
procedure = "isotropic_compression"
p0 = 3e4
friction = 0.1
[[stages]]
name = "hold"
procedure = "run"
steps = 256
[[stages]]
name = "shear"
procedure = "shear"
sigma3 = 3e4
axial_strain_rate = 2.0
axial_strain = 0.004
records = 4
"""
# the same stages in a deformable periodic cell (no walls): the cell's lengths servoed over the
# ranks, the cuts following the cell (float64; a cell long enough along x for 4 slabs)
CELL_SCENE = SCENE.split("[[boxes]]")[0].replace(
    "hi = [0.008, 0.006, 0.006], porosity = 0.75", "hi = [0.010, 0.006, 0.006], porosity = 0.75") + """
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.010, 0.006, 0.006]
periodic = [true, true, true]
deformable = true
""" + "[[stages]]" + SCENE.split("[[stages]]", 1)[1]
SCENES = {"box": SCENE, "cell": CELL_SCENE}
NAMES = ("grow", "consolidate", "hold", "shear")
DEVICE = os.environ.get("WARPDEM_MPI_DEVICE", "cpu")  # every rank's and the reference's (cuda:0 on one GPU)


def stage_contents(path: Path) -> dict:
    """Everything a stage file holds, by name (attributes, specimen state, record)."""
    out = {}
    with h5py.File(path, "r") as f:
        for key, value in f.attrs.items():
            out[f"attrs/{key}"] = value
        for group in ("state", "record"):
            if group in f:
                for key, value in f[group].items():
                    out[f"{group}/{key}"] = value[()]
    return out


def differences(mine: dict, theirs: dict, where: str) -> list[str]:
    problems = []
    if sorted(mine) != sorted(theirs):
        return [f"{where}: fields {sorted(set(mine) ^ set(theirs))} in one file only"]
    for key, value in mine.items():
        other = theirs[key]
        if isinstance(value, np.ndarray):
            if value.shape != other.shape or not np.array_equal(value, other):
                diff = np.abs(value - other).max() if value.shape == other.shape else "shape"
                problems.append(f"{where}: {key} differs from one rank's (max |d| {diff})")
        elif key == "attrs/scene_json":
            if json.loads(value) != json.loads(other):
                problems.append(f"{where}: the scene at the stage's end differs from one rank's")
        elif key == "attrs/report" and mine["attrs/procedure"] == "run":
            continue  # a run's report states its wall time
        elif value != other:
            problems.append(f"{where}: {key} {value!r} against one rank's {other!r}")
    return problems


def main(kind: str) -> int:
    """``kind``: "box" (a specimen box) or "cell" (a deformable periodic cell)."""
    warnings.simplefilter("ignore")
    text = SCENES[kind]
    comm = MPI.COMM_WORLD
    rank, size = comm.Get_rank(), comm.Get_size()
    own = Path(tempfile.mkdtemp())  # every rank runs the one-rank reference in its own folder
    shared = Path(comm.bcast(tempfile.mkdtemp() if rank == 0 else None))
    scene_file = shared / "stages.toml"
    if rank == 0:
        scene_file.write_text(text)
    comm.Barrier()
    t0 = time.perf_counter()
    stages.run_stages(scene_from_text(text), DEVICE, own, progress=False)
    t1 = time.perf_counter()
    cli.main(["run", str(scene_file), "--out", str(shared / "ranks"), "--no-progress", "--device", DEVICE])
    problems = []
    if rank == 0:
        for k, name in enumerate(NAMES):
            problems += differences(stage_contents(stages.stage_file(shared / "ranks", k, name)),
                                    stage_contents(stages.stage_file(own, k, name)), f"stage {name}")
        grown = stages.read_stage_scene(stages.stage_file(own, 0, "grow")).particles.radius
        if not np.min(grown / scene_from_text(text).particles.radius) > 1.01:
            problems.append("the grow stage did not grow the radii: the run did not test scale_radii")
        first = stage_contents(stages.stage_file(shared / "ranks", 3, "shear"))
    comm.Barrier()
    t2 = time.perf_counter()
    # the shear stage again, from the ranks' checkpoint of the hold stage, on slabs along y
    grid = f"1x{size}x1"
    cli.main(["run", str(scene_file), "--out", str(shared / "ranks"), "--no-progress", "--device", DEVICE,
              "--from-stage", "shear", "--grid", grid])
    if rank == 0:
        again = stage_contents(stages.stage_file(shared / "ranks", 3, "shear"))
        problems += differences(again, first, f"shear from the hold checkpoint on {grid}")
        print(f"{kind}: one rank {t1 - t0:.1f} s, {size} ranks {t2 - t1:.1f} s, the shear again "
              f"{time.perf_counter() - t2:.1f} s")
        print("\n".join(problems) if problems else f"ok on {size} ranks")
    return 1 if problems else 0


if __name__ == "__main__":
    try:
        code = main(sys.argv[1] if len(sys.argv) > 1 else "box")
    except BaseException:
        import traceback

        traceback.print_exc()
        MPI.COMM_WORLD.Abort(1)  # the other ranks would wait in a collective
    sys.exit(code)
