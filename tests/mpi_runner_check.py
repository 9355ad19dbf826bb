"""Run under ``mpiexec -n K``: scenes on K ranks (warpdem.parallel.DistributedSimulation) against
the same scenes on one Simulation, float64, to round-off or bitwise, on slabs and on grids of
boxes (tests/test_mpi.py starts it)."""

import os
import sys
import warnings

os.environ.setdefault("JAX_ENABLE_X64", "1")  # the seepage column's float64 fluid

import numpy as np
from mpi4py import MPI

import warpdem as wd
from warpdem.parallel.decomposition import slabs
from warpdem.parallel.runner import DistributedSimulation

DEVICE = os.environ.get("WARPDEM_MPI_DEVICE", "cpu")  # every rank's and the reference's (cuda:0 on one GPU)
sys.path.insert(0, __file__.rsplit("/", 1)[0])
from helpers import RIGID, legacy_dt, periodic_gas, seepage_column  # noqa: E402
from test_ghosts import R, _pile_arrays, _scene  # noqa: E402


def compare(comm, make_scene, steps: int, grid, length: float, migrates: bool = True,
            bitwise: bool = False, prepare=None) -> tuple:
    """(problems, report) of one scene on all ranks (``grid``: the boxes along x, y, z; None: the
    runner's choice) against one Simulation: to round-off, or with ``bitwise`` (rows sorted by
    particle id in both) to the last bit. ``prepare(run)``: called on both before stepping."""
    os.environ["WARPDEM_STEP_TUNING"] = "rows_by_id=1" if bitwise else ""
    scene = make_scene()  # (the step the step counts below were chosen for)
    single = wd.Simulation(scene, device=DEVICE, dt=legacy_dt(scene), safety_warnings=False)
    spread = DistributedSimulation(comm, make_scene(), grid=grid, device=DEVICE, dt=single.dt, skin=single.skin)
    if prepare is not None:
        prepare(single)
        prepare(spread)
    walls_before = specimen_extent(single) if single.specimen is not None else None
    single.step(steps)
    spread.step(steps)
    x, w = spread.gather("position"), spread.gather("angular_velocity")
    problems = []
    if spread.specimen is not None:  # the walls moved, the cell strained, on every rank's loads: as on one rank
        walls, mine = specimen_extent(spread), specimen_extent(single)
        if not np.array_equal(walls, mine):
            problems.append(f"specimen walls / cell differ from one rank's by {np.abs(walls - mine).max():.3e} m")
        if not np.abs(mine - walls_before).max() > 1e-4:
            problems.append("the specimen walls / cell did not move: the run did not test their control")
        stress, stress_single = spread.specimen.stress(), single.specimen.stress()
        if not np.array_equal(stress, stress_single):  # from the gathered contacts in one rank's order
            problems.append(f"specimen stress {stress} against one rank's {stress_single} Pa")
    if spread.superquadrics:  # the rotational state too, bit for bit
        for name, mine in (("orientation", single.orientations()), ("angular_momentum", single.angular_momenta())):
            if not np.array_equal(spread.gather(name), mine):
                problems.append(f"superquadric {name}s differ from one rank's by "
                                f"{np.abs(spread.gather(name) - mine).max():.3e}")
    if spread.fluid is not None:  # the whole fluid on every rank: one rank's, bit for bit
        mine = single.fluid.fields()
        for name, value in spread.fluid.fields().items():
            if not np.array_equal(value, mine[name]):
                problems.append(f"fluid {name} differs from one rank's by {np.abs(value - mine[name]).max():.3e}")
    d = x - single.positions()
    if length:
        d -= length * np.round(d / length)  # the same particle, perhaps wrapped differently
    error = float(np.abs(d).max())
    if not error < 1e-12 * R or (bitwise and error != 0.0):
        problems.append(f"positions differ from one rank's by {error:.3e} m")
    spin = float(np.abs(w - single.angular_velocities()).max())
    if not spin < 1e-8 or (bitwise and spin != 0.0):
        problems.append(f"angular velocities differ by {spin:.3e} rad/s")
    counts = comm.allgather(spread.owned_count)
    imbalance = spread.imbalance()
    if migrates and not imbalance < 0.1:  # the cuts follow the particles at each re-decomposition
        problems.append(f"load imbalance {imbalance:.3f} after {spread.decompositions} decompositions")
    arrivals = comm.allreduce(spread.arrivals)
    if migrates and arrivals == 0:
        problems.append("no particle changed rank: the run did not test migration")
    decompositions = spread.decompositions
    report = (f"ranks {comm.Get_size()} ({spread.decomposition.describe()}): owned {counts} "
              f"(imbalance {imbalance:.3f}), {decompositions} decompositions, "
              f"{arrivals} migrations, "
              f"single-rank rebuilds {single.solver.rebuild_count}, max |dx| {error:.3e} m")
    return problems, report


def oblique_impact():
    """Two spheres meeting at 45 degrees across the cut between two ranks (friction: the spring
    is each owner's), as in Chung & Ooi's oblique cases."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.set_domain((-0.02, -0.02, -0.02), (0.02, 0.02, 0.02))  # room for 4 slabs of a halo each
    scene.add_material("m", density=2500.0, young=5e7, poisson=0.25, friction=0.3, restitution=0.5)
    scene.add_spheres([[-1.5 * R, 0.0, 0.0], [1.5 * R, 0.0, 0.0]], R, "m",
                      velocities=[[0.2, 0.2, 0.0], [-0.2, -0.2, 0.0]], angular_velocities=[[0, 0, 30.0], [0, 0, 0]])
    return scene


def chung_ooi_set():
    """Chung & Ooi's cases in one scene, spread over the slabs along x: T1 head-on pairs (glass,
    limestone; R = 10 mm, +-10 m/s) meeting on the cut at x = 0 and off it, T3 alumina spheres
    (R = 2.5 mm, 3.9 m/s, e = 0.1 / 0.5 / 0.9, the plane's 0.9) and a cast-iron one onto a plane,
    and an oblique frictional pair across a cut; 600 steps take every contact through to its end
    (T2's large spheres are a scene of their own: their halo is 0.25 m)."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.set_domain((-0.1, -0.05, -0.01), (0.1, 0.05, 0.05))
    scene.add_material("glass", density=2800.0, young=48e9, poisson=0.2, friction=0.0, restitution=1.0)
    scene.add_material("limestone", density=2500.0, young=20e9, poisson=0.25, friction=0.0, restitution=1.0)
    for e in (0.1, 0.5, 0.9):
        scene.add_material(f"alumina{e}", density=4000.0, young=380e9, poisson=0.23, friction=0.3, restitution=e)
    scene.add_material("cast_iron", density=7000.0, young=100e9, poisson=0.25, friction=0.0, restitution=0.7)
    scene.add_plane((0, 0, 0), (0, 0, 1), "alumina0.9")
    r, gap = 0.01, 2e-5
    scene.add_spheres([[-r - gap, -0.03, 0.03], [r + gap, -0.03, 0.03]], r, "glass",
                      velocities=[[10.0, 0, 0], [-10.0, 0, 0]])
    scene.add_spheres([[0.05 - r - gap, 0.03, 0.03], [0.05 + r + gap, 0.03, 0.03]], r, "limestone",
                      velocities=[[10.0, 0, 0], [-10.0, 0, 0]])
    for x, e in zip((-0.07, 0.0, 0.07), (0.1, 0.5, 0.9)):
        scene.add_spheres([[x, 0.0, 0.0025 + 1e-6]], 0.0025, f"alumina{e}", velocities=[[0.0, 0.0, -3.9]])
    scene.add_spheres([[0.03, -0.03, 0.0025 + 1e-6]], 0.0025, "cast_iron", velocities=[[0.0, 0.0, -3.9]])
    scene.add_spheres([[-0.05 - r - gap, 0.0, 0.03], [-0.05 + r + gap, 0.0, 0.03]], r, "alumina0.5",
                      velocities=[[3.0, 2.0, 0], [-3.0, -2.0, 0]], angular_velocities=[[0, 0, 100.0], [0, 0, 0]])
    return scene


def superquadric_cluster():
    """Superquadrics (blocky and ellipsoids) and spheres colliding with friction, no gravity (the
    cluster of tests/test_superquadric_engine.py)."""
    from test_superquadric_engine import _cluster

    return _cluster()


def deposition_benchmark():
    """The `warpdem bench` scene itself (float32, Hertz-Mindlin with history, walled box), 400
    spheres falling from their lattice into the box."""
    from warpdem.apps.bench import bench_scene

    return bench_scene(400)[0]


def chung_ooi_t2():
    """Chung & Ooi's T2: spheres of R = 0.1 m (aluminium and magnesium alloys) onto a rigid plane
    at 0.2 m/s, e = 1, one near each end of a domain wide enough for four slabs of their halo;
    600 steps take each through its contact (tc ~ 0.75 ms)."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.set_domain((-1.2, -0.2, -0.05), (1.2, 0.2, 0.3))
    scene.add_material("rigid", young=RIGID, poisson=0.0, friction=0.0, restitution=1.0)
    scene.add_material("al", density=2699.0, young=70e9, poisson=0.30, friction=0.0, restitution=1.0)
    scene.add_material("mg", density=1800.0, young=40e9, poisson=0.35, friction=0.0, restitution=1.0)
    scene.add_plane((0, 0, 0), (0, 0, 1), "rigid")
    r = 0.1
    scene.add_spheres([[-0.7, 0.0, r + 1e-6]], r, "al", velocities=[[0.0, 0.0, -0.2]])
    scene.add_spheres([[0.7, 0.0, r + 1e-6]], r, "mg", velocities=[[0.0, 0.0, -0.2]])
    return scene


def mesh_floor():
    """Spheres falling onto a triangle-mesh floor that slides along y under them (friction drags
    them along: mesh contact history; the moving mesh's pose follows the step clock), a column
    spread along x across the cuts."""
    from warpdem.scene.packing import lattice_positions
    from warpdem.walls.mesh.shapes import rectangle

    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    scene.add_material("m", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    v, t = rectangle((-0.01, -0.03, 0.0), (0.06, 0.0, 0.0), (0.0, 0.06, 0.0), (12, 12))
    scene.add_mesh(v, "m", triangles=t, velocity=(0.0, 0.2, 0.0))
    pos = lattice_positions((0.0, 0.0, 0.0012), (0.04, 0.008, 0.006), 2.3 * R, jitter=0.2 * R, seed=7)
    scene.add_spheres(pos, R, "m")
    scene.set_domain((-0.01, -0.03, -0.005), (0.05, 0.03, 0.02))
    return scene


def specimen_box():
    """A loose specimen of ~260 spheres in a specimen box, its walls servoed to an isotropic 20 kPa
    (``prepare`` sets the control): the walls close in on the loads every rank's particles put
    on them."""
    from warpdem.scene.generate import random_packing

    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("sand", density=2650.0, young=5e7, poisson=0.25, friction=0.3, restitution=0.5)
    diameters = np.random.default_rng(3).uniform(1.6e-3, 2.2e-3, 800)
    positions, radii = random_packing((0, 0, 0), (0.024, 0.012, 0.012), diameters, porosity=0.72, seed=4)
    scene.add_spheres(positions, radii, "sand")
    scene.add_box((0, 0, 0), (0.024, 0.012, 0.012), "sand", specimen=True)
    return scene


def periodic_cell():
    """The specimen's spheres in a deformable periodic cell (no walls; ``prepare`` servoes its
    lengths to an isotropic 20 kPa): the cell shrinks on the loads of every rank's particles,
    the cuts follow it, particles cross the seams."""
    scene = specimen_box()
    scene.planes.clear()
    scene.specimen_walls = None
    scene.set_domain((0, 0, 0), (0.024, 0.012, 0.012), periodic=(True, True, True), deformable=True)
    return scene


def compress(run):
    """Servo to an isotropic 20 kPa at the top speed the step counts here were chosen for (the
    servo's default of earlier versions, 1 % of the smallest radius per Rayleigh time: faster than
    today's default from the overlap budget, so that particles cross the cuts within the run)."""
    scene = run.scene
    speed = 0.01 * float(scene.particles.radius.min()) / wd.timestep.rayleigh_time_step(scene)
    if scene.domain is not None and scene.domain.deformable:
        length = float(np.min(np.subtract(scene.domain.hi, scene.domain.lo)))
        run.specimen.set_servo(max_strain_rate=min(speed / length, run.specimen._rate_limit()))
    else:
        run.specimen.set_servo(max_speed=speed)
    run.specimen.control(stress={"x": 2e4, "y": 2e4, "z": 2e4})


def specimen_extent(run) -> np.ndarray:
    """A specimen box's wall positions, or a periodic cell's lengths [m]."""
    is_cell = run.scene.domain is not None and run.scene.domain.deformable
    return run.specimen.spans() if is_cell else run.specimen.wall_positions()


def specimen_resume(comm, make_scene, steps: int, grid=None) -> tuple:
    """(problems, report): a servoed specimen (box or cell) run half way on all ranks,
    checkpointed, and continued from the checkpoint on a fresh decomposition (``grid``, default
    slabs along y instead of x), against one Simulation's straight run: bitwise, walls or cell
    included (the checkpoint carries their servo)."""
    import tempfile
    from pathlib import Path

    from warpdem.parallel.parts import write_checkpoint

    os.environ["WARPDEM_STEP_TUNING"] = "rows_by_id=1"
    scene = make_scene()
    single = wd.Simulation(scene, device=DEVICE, dt=legacy_dt(scene), safety_warnings=False)
    compress(single)
    single.step(steps)
    first = DistributedSimulation(comm, make_scene(), grid=slabs(comm.Get_size(), 0), device=DEVICE, dt=single.dt,
                                  skin=single.skin)
    compress(first)
    first.step(steps // 2)
    folder = Path(comm.bcast(tempfile.mkdtemp() if comm.Get_rank() == 0 else None))
    write_checkpoint(first, folder / "checkpoint.h5", "")
    grid = slabs(comm.Get_size(), 1) if grid is None else grid
    second = DistributedSimulation.from_checkpoint(comm, make_scene(), folder / "checkpoint.h5", grid=grid,
                                                   device=DEVICE)
    second.step(steps - steps // 2)
    problems = []
    error = float(np.abs(second.gather("position") - single.positions()).max())
    if error != 0.0:
        problems.append(f"specimen resumed on {grid}: positions differ from one rank's by {error:.3e} m")
    walls = float(np.abs(specimen_extent(second) - specimen_extent(single)).max())
    if walls != 0.0:
        problems.append(f"specimen resumed on {grid}: walls / cell differ from one rank's by {walls:.3e} m")
    return problems, f"at step {steps // 2} onto {second.decomposition.describe()}, max |dx| {error:.3e} m"


def main() -> int:
    warnings.simplefilter("ignore")
    comm = MPI.COMM_WORLD
    size = comm.Get_size()
    along_x = slabs(size, 0)
    boxes = (2, 2, 1) if size == 4 else (1, size, 1)  # a 2D grid where the rank count allows
    pos, v = _pile_arrays()
    pile = lambda: _scene(pos, v)  # noqa: E731
    problems, report = compare(comm, pile, 600, along_x, length=0.0)
    gas = lambda: periodic_gas(precision="float64", friction=0.5, restitution=0.5, speed=0.5)  # noqa: E731
    more, report_gas = compare(comm, gas, 400, along_x, length=0.04)
    impact, report_impact = compare(comm, oblique_impact, 3000, along_x, length=0.0, migrates=False)
    chung_ooi, report_chung_ooi = compare(comm, chung_ooi_set, 600, along_x, length=0.0, migrates=False, bitwise=True)
    t2, report_t2 = compare(comm, chung_ooi_t2, 600, along_x, length=0.0, migrates=False, bitwise=True)
    chung_ooi += t2
    gas_bits, report_gas_bits = compare(comm, gas, 400, along_x, length=0.04, bitwise=True)
    mesh, report_mesh = compare(comm, mesh_floor, 5000, along_x, length=0.0, migrates=False, bitwise=True)
    gas_grid, report_gas_grid = compare(comm, gas, 400, boxes, length=0.04, bitwise=True)
    grains, report_grains = compare(comm, superquadric_cluster, 1500, along_x, length=0.0, migrates=False,
                                    bitwise=True)
    bench, report_bench = compare(comm, deposition_benchmark, 2500, None, length=0.0, migrates=False,
                                  bitwise=True)
    seepage, report_seepage = compare(comm, seepage_column, 3000, along_x, length=0.012, bitwise=True)
    # (an isotropic compression moves no particle across the middle cut; the cell's particles cross its seams)
    box, report_box = compare(comm, specimen_box, 4000, along_x, length=0.0, migrates=False, bitwise=True,
                              prepare=compress)
    box_resumed, report_box_resumed = specimen_resume(comm, specimen_box, 4000)
    cell, report_cell = compare(comm, periodic_cell, 4000, along_x, length=0.0, bitwise=True, prepare=compress)
    # (the cell shrinks to ~10 mm along y: four slabs of a 2.6 mm halo no longer fit there)
    cell_resumed, report_cell_resumed = specimen_resume(comm, periodic_cell, 4000, grid=boxes)
    gas_grid += grains + bench + seepage + box + box_resumed + cell + cell_resumed
    pile_grid, report_pile_grid = compare(comm, pile, 600, (2, 1, 2) if size == 4 else boxes, length=0.0,
                                          bitwise=True)
    problems = [p for part in comm.gather(problems + more + impact + chung_ooi + gas_bits + mesh + gas_grid
                                          + pile_grid, root=0) or [] for p in part]
    if comm.Get_rank() == 0:
        print(f"walled pile: {report}\nperiodic gas: {report_gas}\noblique impact: {report_impact}\n"
              f"Chung & Ooi set (rows by id): {report_chung_ooi}\nChung & Ooi T2 (rows by id): {report_t2}\n"
              f"periodic gas (rows by id): {report_gas_bits}\n"
              f"sliding mesh floor (rows by id): {report_mesh}\n"
              f"periodic gas on a grid (rows by id): {report_gas_grid}\n"
              f"superquadric cluster (rows by id): {report_grains}\n"
              f"the deposition benchmark's scene, float32 (rows by id): {report_bench}\n"
              f"seepage column, fluid on every rank (rows by id): {report_seepage}\n"
              f"specimen box servoed to 20 kPa (rows by id): {report_box}\n"
              f"... checkpointed and resumed: {report_box_resumed}\n"
              f"periodic cell servoed to 20 kPa (rows by id): {report_cell}\n"
              f"... checkpointed and resumed: {report_cell_resumed}\n"
              f"walled pile on a grid (rows by id): {report_pile_grid}")
        print("\n".join(problems) if problems else f"ok on {comm.Get_size()} ranks")
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
