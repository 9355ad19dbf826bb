"""Run under ``mpiexec -n K``: a falling pile on K ranks (warpdem.parallel.DistributedSimulation)
against the same pile on one Simulation, float64, to round-off (tests/test_mpi.py starts it)."""

import sys
import warnings

import numpy as np
from mpi4py import MPI

import warpdem as wd
from warpdem.parallel.runner import DistributedSimulation

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from helpers import periodic_gas  # noqa: E402
from test_ghosts import R, _pile_arrays, _scene  # noqa: E402


def compare(comm, make_scene, steps: int, axis: int, length: float, migrates: bool = True) -> tuple:
    """(problems, report) of one scene on all ranks against one Simulation."""
    single = wd.Simulation(make_scene(), device="cpu", safety_warnings=False)
    single.step(steps)
    spread = DistributedSimulation(comm, make_scene(), axis=axis, dt=single.dt, skin=single.skin)
    spread.step(steps)
    x, w = spread.gather("position"), spread.gather("angular_velocity")
    problems = []
    d = x - single.positions()
    if length:
        d -= length * np.round(d / length)  # the same particle, perhaps wrapped differently
    error = float(np.abs(d).max())
    if not error < 1e-12 * R:
        problems.append(f"positions differ from one rank's by {error:.3e} m")
    spin = float(np.abs(w - single.angular_velocities()).max())
    if not spin < 1e-8:
        problems.append(f"angular velocities differ by {spin:.3e} rad/s")
    counts = comm.allgather(spread.owned_count)
    imbalance = spread.imbalance()
    if migrates and not imbalance < 0.1:  # the cuts follow the particles at each re-decomposition
        problems.append(f"load imbalance {imbalance:.3f} after {spread.decompositions} decompositions")
    arrivals = comm.allreduce(spread.arrivals)
    if migrates and arrivals == 0:
        problems.append("no particle changed rank: the run did not test migration")
    decompositions = spread.decompositions
    report = (f"ranks {comm.Get_size()}: owned {counts} (imbalance {imbalance:.3f}), {decompositions} decompositions, "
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


def main() -> int:
    warnings.simplefilter("ignore")
    comm = MPI.COMM_WORLD
    pos, v = _pile_arrays()
    problems, report = compare(comm, lambda: _scene(pos, v), 600, axis=0, length=0.0)
    gas = lambda: periodic_gas(precision="float64", friction=0.5, restitution=0.5, speed=0.5)  # noqa: E731
    more, report_gas = compare(comm, gas, 400, axis=0, length=0.04)
    impact, report_impact = compare(comm, oblique_impact, 3000, axis=0, length=0.0, migrates=False)
    problems = [p for part in comm.gather(problems + more + impact, root=0) or [] for p in part]
    if comm.Get_rank() == 0:
        print(f"walled pile: {report}\nperiodic gas: {report_gas}\noblique impact: {report_impact}")
        print("\n".join(problems) if problems else f"ok on {comm.Get_size()} ranks")
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
