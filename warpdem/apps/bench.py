"""``warpdem bench``: throughput on a dense deposited packing (particle-steps/s, contacts/s).

The scene: N monodisperse spheres (radius 1 mm, Hertz-Mindlin with tangential history, friction
0.5, restitution 0.5, E = 50 MPa) in a walled box whose footprint is about as wide as the settled
bed is tall. They start on a jittered cubic lattice (spacing 2.2 r), fall and settle under
gravity for the time the top layer needs to land (untimed), then ``--steps`` steps are timed,
neighbour-list rebuilds included. The figures are a benchmark, not a timed test.

``--shape`` replaces the spheres by randomly oriented superquadrics of the same bounding radius
(``SHAPES``); the report then adds the mean contact-solver evaluations per superquadric contact.
"""

from __future__ import annotations

import itertools
import math
import os
import time

import numpy as np
import warp as wp

import warpdem as wd
from warpdem.contact.law import LAWS
from warpdem.scene.packing import lattice_positions, random_orientations, volume_uniform_radii
from warpdem.shapes.superquadric import shape as sq

RADIUS = 1e-3
# superquadric presets: (half-axes relative to the largest, exponents); scaled to bounding radius RADIUS
SHAPES = {
    "ellipsoid": ((1.0, 0.75, 0.6), (1.0, 1.0)),
    "superball": ((1.0, 1.0, 1.0), (0.5, 0.5)),
    "blocky": ((1.0, 0.8, 0.6), (0.4, 0.6)),
}


def bench_scene(n: int, precision: str = "float32", law: str = "hertz_mindlin", friction: float = 0.5,
                rolling: str = "none", radius_ratio: float = 1.0, shape: str = "sphere", fluid_interval: int = 0):
    """The benchmark scene for ``n`` particles and the settling time it needs [s].

    ``radius_ratio`` > 1: radii in [r/ratio, r] (r = 1 mm) uniform by volume (number density ~ r^-3)
    on the same lattice.
    ``shape``: "sphere" or a key of ``SHAPES`` (monodisperse, random orientations).
    ``fluid_interval``: see :func:`add_bench_fluid` (added to the scene here: it settles in water)."""

    spacing = 2.2 * RADIUS
    side = max(4, int(round((n * 0.6) ** (1 / 3))))  # footprint sites per axis
    layers = int(np.ceil(n / side**2))
    width = side * spacing
    pos = lattice_positions((0, 0, 0), (width, width, layers * spacing), spacing, jitter=0.2 * RADIUS, seed=1, count=n)
    scene = wd.Scene(gravity=(0, 0, -9.81), contact=law, precision=precision, rolling=rolling)
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=friction, restitution=0.5,
                       normal_stiffness=5e7 * RADIUS)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=friction, restitution=0.6,
                       normal_stiffness=2e11 * RADIUS)
    radii = RADIUS if radius_ratio == 1.0 else volume_uniform_radii(n, RADIUS / radius_ratio, RADIUS, seed=2)
    if shape == "sphere":
        scene.add_spheres(pos, radii, "glass")
    else:
        if radius_ratio != 1.0:
            raise ValueError(f"--radius-ratio {radius_ratio:g} with --shape {shape}: superquadric benches are monodisperse")
        relative, exponents = SHAPES[shape]
        axes = np.array(relative) * RADIUS / sq.bounding_radius(*relative, *exponents)
        scene.add_superquadrics(pos, axes, exponents=exponents, material="glass",
                                orientations=random_orientations(len(pos), seed=3))
        radii = scene.particles.radius
    pad = 0.1 * RADIUS
    top = layers * spacing + 5 * RADIUS
    scene.add_box((-pad, -pad, -pad), (width + pad, width + pad, top), "steel")
    if fluid_interval:
        add_bench_fluid(scene, fluid_interval)
    # the top layer falls from the lattice height to the bed height (solid fraction ~0.6)
    bed = float(np.sum(4.0 / 3.0 * np.pi * np.broadcast_to(radii, (n,)) ** 3)) / (0.6 * width**2)  # upper bound
    drop = max(layers * spacing - bed, spacing)
    return scene, 1.5 * math.sqrt(2 * drop / 9.81)


def add_bench_fluid(scene, interval: int) -> None:
    """Fill the scene's walled box with water: cells of 4 diameters, impermeable walls, zero
    excess pressure on top, Di Felice drag, one fluid step every ``interval`` DEM steps."""
    walls = scene.planes
    lo = np.array([walls[0].point[0], walls[2].point[1], walls[4].point[2]])
    hi = np.array([walls[1].point[0], walls[3].point[1], walls[5].point[2]])
    cells = np.maximum(1, np.round((hi - lo) / (8 * RADIUS))).astype(int)
    scene.add_fluid(lo=lo, hi=hi, cells=cells, coupling_interval=interval,
                    boundaries={"z+": {"kind": "pressure", "value": 0.0}})


def measure(n: int, device, steps: int, settle_time=None, precision: str = "float32", law: str = "hertz_mindlin",
            friction: float = 0.5, rolling: str = "none", radius_ratio: float = 1.0, shape: str = "sphere",
            fluid_interval: int = 0) -> dict:
    """Settle, then time ``steps`` steps; returns the figures as a dict."""

    scene, auto_settle = bench_scene(n, precision, law, friction, rolling, radius_ratio, shape)
    t_build = time.perf_counter()
    # the step the recorded figures were measured at (0.2 x the Rayleigh time; linear: of 1 / w of
    # the stiffest contact): the same settled bed as before the dense-packing critical step, whose
    # default would be smaller here (the bed's light gravity overlaps are stable at it; the report
    # would warn about a dense packing at 5 % overlap); the rate per step does not depend on dt
    sim = wd.Simulation(scene, device=device, dt=wd.timestep.time_step_limits(scene).resolution,
                        safety_warnings=False)
    settle = auto_settle if settle_time is None else settle_time
    sim.step(max(int(settle / sim.dt), 2 * sim.solver.block_steps))  # also compiles and captures the graph
    if fluid_interval:
        # the same settled bed, now in water: the dry and the coupled figures time the same packing
        wet = sim.current_scene()
        add_bench_fluid(wet, fluid_interval)
        dt = sim.dt
        sim = wd.Simulation(wet, device=device, dt=dt, allow_overlap=True)
        sim.step(2 * fluid_interval * max(1, -(-sim.solver.block_steps // fluid_interval)))  # compile, capture
    wp.synchronize_device(sim.device)
    t_settled = time.perf_counter()
    steps = -(-steps // sim.solver.block_steps) * sim.solver.block_steps  # whole blocks: no graph capture timed
    pairs_before, walls_before, _ = _contact_counts(sim)
    rebuilds_before = sim.solver.rebuild_count
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(sim.device)
    elapsed = time.perf_counter() - t0
    pairs_after, walls_after, evaluations = _contact_counts(sim)
    contacts = 0.5 * (pairs_before + walls_before + pairs_after + walls_after)
    return {
        "device": f"{sim.device.alias} ({sim.device.name})",
        "n": n,
        "shape": (shape if radius_ratio == 1.0 else f"sphere 1:{radius_ratio:g}")
        + (f"+fluid/{fluid_interval}" if fluid_interval else ""),
        "solver_evaluations": evaluations,
        "nonconverged": sim.solver.nonconverged_count,
        "law": law + ("" if rolling == "none" else "+rolling") + ("" if friction > 0 else " mu=0"),
        "precision": precision,
        "steps": steps,
        "seconds": elapsed,
        "particle_steps_per_s": n * steps / elapsed,
        "contacts_per_s": contacts * steps / elapsed,
        "contacts_per_particle": 2 * pairs_after / n,
        "rebuilds": sim.solver.rebuild_count - rebuilds_before,
        "bytes_per_particle": sim.solver.bytes_per_particle,
        "settle_s": sim.time,
        "setup_wall_s": t_settled - t_build,
        "kinetic_energy": sim.kinetic_energy(),
        "tuning": sim.solver.tuning.changes(),
    }


def _contact_counts(sim) -> tuple[int, int, float]:
    """(particle-particle, particle-wall) contacts now, and the mean superquadric solver
    evaluations per superquadric pair contact (0 without)."""
    c = sim.contacts()
    walls = int((c["j"] < 0).sum())
    solved = c["solver_evaluations"][c["solver_evaluations"] > 0]
    return len(c["wall"]) - walls, walls, float(solved.mean()) if len(solved) else 0.0


def add_arguments(p) -> None:
    p.add_argument("--n", type=int, nargs="+", default=[20000], help="particle counts (default 20000)")
    p.add_argument("--device", default=None, help="Warp device (default: Warp's default)")
    p.add_argument("--steps", type=int, default=512, help="timed steps, rounded up to whole blocks (default 512)")
    p.add_argument("--settle-time", type=float, default=None,
                   help="untimed settling first [s of simulated time] (default: until the top layer has landed)")
    p.add_argument("--precision", nargs="+", default=["float32"], choices=["float32", "float64"])
    p.add_argument("--law", nargs="+", default=["hertz_mindlin"], choices=list(LAWS))
    p.add_argument("--friction", nargs="+", type=float, default=[0.5],
                   help="friction coefficients (0: the kernels carry no tangential history)")
    p.add_argument("--rolling", nargs="+", default=["none"], choices=["none", "constant_torque"])
    p.add_argument("--radius-ratio", nargs="+", type=float, default=[1.0],
                   help="largest/smallest radius (radii uniform by volume in between; default 1: monodisperse)")
    p.add_argument("--shape", nargs="+", default=["sphere"], choices=["sphere", *SHAPES],
                   help="particle shape (superquadrics: random orientations, bounding radius 1 mm)")
    p.add_argument("--fluid-interval", nargs="+", type=int, default=[0],
                   help="couple a water-filled box every K DEM steps (0: dry; e.g. 0 50 for both)")
    p.add_argument("--fluid-grid", nargs="+", type=int, default=[],
                   help="instead: time the fluid step alone on cubes of these many cells per axis")


def format_row(r: dict) -> str:
    superquadric = (f"evaluations/contact={r['solver_evaluations']:.2f} nonconverged={r['nonconverged']}  "
                    if r["shape"] in SHAPES else "")
    return (
        f"{r['device']:<28} N={r['n']:<9d} {r['shape']:<12} {r['law']:<22} {r['precision']:<8} "
        f"{r['particle_steps_per_s']:.3e} particle-steps/s  {r['contacts_per_s']:.3e} contacts/s  "
        f"Z={r['contacts_per_particle']:.2f}  rebuilds={r['rebuilds']}  {r['bytes_per_particle']:.0f} B/particle  "
        f"{superquadric}tuning={r['tuning']}  (settled {r['settle_s']:.3f} s in {r['setup_wall_s']:.1f} s wall)"
    )


def main(args) -> int:
    if args.fluid_grid or any(args.fluid_interval):
        # an application's choice (the library never sets it): JAX must not take 75 % of the GPU
        os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
        if "float64" in args.precision:
            import jax

            jax.config.update("jax_enable_x64", True)
    if args.fluid_grid:
        from coupling.fluid_bench import main as fluid_main

        return fluid_main(args)
    print("warpdem bench: dense deposited packing in a walled box, neighbour rebuilds included")
    for n, precision, law, friction, rolling, ratio, shape, interval in itertools.product(
        args.n, args.precision, args.law, args.friction, args.rolling, args.radius_ratio, args.shape,
        args.fluid_interval,
    ):
        r = measure(n, args.device, args.steps, args.settle_time, precision, law, friction, rolling, ratio, shape,
                    interval)
        print(format_row(r), flush=True)
    return 0
