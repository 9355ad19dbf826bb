"""Hashes of the final state of a set of runs, to show that a refactoring changed no bit.

Uses only the public API (and the module paths every version answers to), so the same script
runs against any earlier commit: run it in each checkout and compare the lines.

    python examples/benchmarks/state_hashes.py [--device cpu] [--cases pile ...] [--mpi]
    (cd OLD_CHECKOUT && PYTHONPATH=$PWD python /path/to/state_hashes.py) | diff - <(python state_hashes.py)

Each line: the state's hash and (unless ``--no-contacts``) the contact report's.

Cases: a walled sphere pile with neighbour-list rebuilds, a superquadric pile, spheres in a mesh
hopper, a servo-controlled specimen box, a deforming periodic cell, the `warpdem bench` beds of
spheres and ellipsoids (float32 and float64 each), a coupled seepage column (float64), and with
``--mpi`` the pile on 2 MPI ranks (`warpdem run`). On a GPU: ``--device cuda:0 --cases
bench_spheres bench_ellipsoids --bench-n 1000000 100000``.
"""

import argparse
import hashlib
import importlib.util
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

import warpdem as wd
from warpdem import element_tests as et
from warpdem import generate
from warpdem import mesh_shapes

warnings.simplefilter("ignore")


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, np.float64)).tobytes())
    return h.hexdigest()[:16]


def state(sim) -> str:
    return digest(sim.positions(), sim.velocities(), sim.angular_velocities(), sim.orientations())


def contacts(sim) -> str:
    """A hash of the contact report (what the next step applies, each contact once)."""
    c = sim.contacts()
    return digest(*(c[k] for k in ("i", "j", "wall", "mesh", "normal", "overlap", "normal_force",
                                   "tangential_force", "point")))


def lattice(lo, hi, spacing, seed, count=None):
    return wd.packing.lattice_positions(lo, hi, spacing, jitter=0.1 * spacing, seed=seed, count=count)


def pile(precision):
    scene = wd.Scene(gravity=(0, 0, -9.81), precision=precision)
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    pos = lattice((0, 0, 0), (0.012, 0.012, 0.03), 0.0024, seed=3, count=200)
    scene.add_spheres(pos, wd.packing.uniform_radii(len(pos), 0.0008, 0.0011, seed=4), "glass")
    scene.add_box((-0.0001, -0.0001, -0.0001), (0.0121, 0.0121, 0.04), "glass")
    return wd.Simulation(scene, device=DEVICE, dt=6e-6), 3000


def superquadrics(precision):
    scene = wd.Scene(gravity=(0, 0, -9.81), precision=precision)
    scene.add_material("grain", density=2500.0, young=5e7, poisson=0.25, friction=0.4, restitution=0.4)
    pos = lattice((0, 0, 0), (0.01, 0.01, 0.03), 2.5e-3, seed=1, count=60)
    scene.add_superquadrics(pos, (0.001, 0.0007, 0.0005), (0.5, 0.5), "grain",
                            orientations=wd.packing.random_orientations(len(pos), seed=2))
    scene.add_box((-0.0001, -0.0001, -0.0001), (0.0101, 0.0101, 0.04), "grain")
    return wd.Simulation(scene, device=DEVICE), 6000


def hopper(precision):
    scene = wd.Scene(gravity=(0, 0, -9.81), precision=precision)
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_material("steel", density=7800.0, young=2e9, poisson=0.3, friction=0.3, restitution=0.5)
    vertices, triangles = mesh_shapes.conical_hopper(0.02, 0.006, 0.02, bottom_z=0.01)
    scene.add_mesh(vertices, "steel", triangles=triangles)
    pos = lattice((-0.01, -0.01, 0.02), (0.01, 0.01, 0.04), 0.0026, seed=5)
    pos = pos[np.hypot(pos[:, 0], pos[:, 1]) < 0.012]
    scene.add_spheres(pos, 0.001, "glass")
    scene.add_plane((0, 0, 0), (0, 0, 1), "steel")
    return wd.Simulation(scene, device=DEVICE), 6000


def _specimen_scene(precision, periodic):
    scene = wd.Scene(gravity=(0, 0, 0), precision=precision)
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=0.3, restitution=0.3)
    side = 0.006
    pos, r = generate.random_packing((0, 0, 0), (side,) * 3, generate.uniform_diameters(0.8e-3, 1e-3, 5000, seed=1),
                                        porosity=0.75, seed=2)
    scene.add_spheres(pos, r, "sand")
    if periodic:
        scene.set_domain((0, 0, 0), (side,) * 3, periodic=(True, True, True), deformable=True)
    else:
        scene.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
        scene.add_box((0, 0, 0), (side,) * 3, "platen", specimen=True)
    return scene


def servo_box(precision):
    sim = wd.Simulation(_specimen_scene(precision, False), device=DEVICE)
    et.isotropic_compression(sim, 5e4, max_steps=3000)
    return sim, 0


def deforming_cell(precision):
    sim = wd.Simulation(_specimen_scene(precision, True), device=DEVICE)
    et.isotropic_compression(sim, 5e4, max_steps=3000)
    return sim, 0


def seepage(precision):
    import jax

    jax.config.update("jax_enable_x64", True)
    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0.0, 0.0, 0.0), (0.012, 0.006, 0.024), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    pos = lattice((0.0005, 0.0005, 0.002), (0.0115, 0.0055, 0.018), 1.25e-3, seed=5)
    scene.add_spheres(pos, np.random.default_rng(5).uniform(3e-4, 6e-4, len(pos)), "sand")
    lateral = {side: "periodic" for side in ("x-", "x+", "y-", "y+")}
    scene.add_fluid(density=1000.0, viscosity=1e-3, cells=(6, 3, 12), coupling_interval=10,
                    boundaries={**lateral, "z-": {"kind": "velocity", "value": 2e-3}, "z+": "pressure"})
    return wd.Simulation(scene, device=DEVICE), 1000




def mpi_pile() -> str:
    """The MPI tests' pile on 2 MPI ranks through the command line (rows by particle id), its
    first 3000 steps: the last snapshot."""
    import os

    cli = "warpdem.cli" if importlib.util.find_spec("warpdem.cli") is not None and \
        (Path(wd.__file__).parent / "cli.py").exists() else "warpdem"
    mpiexec = Path(sys.executable).parent / "mpiexec"
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
    from test_mpi import PILE  # the MPI tests' pile (200 spheres into a box, 8000 steps of 6e-6 s)

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "pile.toml").write_text(PILE)
        env = {**os.environ, "WARPDEM_STEP_TUNING": "rows_by_id=1"}
        subprocess.run([str(mpiexec), "-n", "2", sys.executable, "-m", cli, "run", "pile.toml", "--out", "out",
                        "--no-progress", "--duration", repr(3000 * 6e-6)],
                       cwd=tmp, env=env, check=True, capture_output=True)
        res = wd.read_results(Path(tmp) / "out" / "results.h5")
    return digest(res["position"][-1], res["velocity"][-1], res["angular_velocity"][-1])


def _bench_bed(n, shape, precision, steps):
    """The `warpdem bench` bed (its module moved: either path), ``steps`` steps from the start."""
    try:
        from warpdem.apps import bench
    except ImportError:
        from warpdem import bench
    scene, settle = bench.bench_scene(n, precision, shape=shape)
    sim = wd.Simulation(scene, device=DEVICE, dt=wd.timestep.time_step_limits(scene).resolution, safety_warnings=False)
    if BENCH_SETTLED:  # the settled bed `warpdem bench` times (contacts everywhere), then the steps
        sim.step(int(settle / sim.dt))
    return sim, steps


def bench_spheres(precision):
    return _bench_bed(BENCH_N["sphere"], "sphere", precision, 2000)


def bench_ellipsoids(precision):
    return _bench_bed(BENCH_N["ellipsoid"], "ellipsoid", precision, 1000)


BENCH_N = {"sphere": 20000, "ellipsoid": 5000}  # (--bench-n N M: 1e6 and 1e5 on a GPU)
BENCH_SETTLED = False  # --bench-settled
CASES = {"pile": pile, "superquadrics": superquadrics, "hopper": hopper, "servo_box": servo_box,
         "deforming_cell": deforming_cell, "seepage": seepage, "bench_spheres": bench_spheres,
         "bench_ellipsoids": bench_ellipsoids}


def main():
    global DEVICE, BENCH_SETTLED
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--cases", nargs="+", default=list(CASES))
    parser.add_argument("--precisions", nargs="+", default=["float32", "float64"])
    parser.add_argument("--mpi", action="store_true")
    parser.add_argument("--no-contacts", action="store_true", help="leave out the contact reports' hash")
    parser.add_argument("--bench-n", type=int, nargs=2, default=None, metavar=("SPHERES", "ELLIPSOIDS"))
    parser.add_argument("--bench-settled", action="store_true",
                        help="the bench beds settled first (as `warpdem bench` times them)")
    args = parser.parse_args()
    DEVICE, BENCH_SETTLED = args.device, args.bench_settled
    if args.bench_n:
        BENCH_N.update(sphere=args.bench_n[0], ellipsoid=args.bench_n[1])
    for name in args.cases:
        for precision in (["float64"] if name == "seepage" else args.precisions):
            sim, steps = CASES[name](precision)
            if steps:
                sim.step(steps)
            report = "" if args.no_contacts else f"  contacts {contacts(sim)}"
            print(f"{name:<15} {precision:<8} step {sim.step_count:>6}  {state(sim)}{report}", flush=True)
    if args.mpi:
        print(f"{'mpi_pile':<15} {'float64':<8} 2 ranks      {mpi_pile()}", flush=True)


DEVICE = "cpu"
if __name__ == "__main__":
    main()
