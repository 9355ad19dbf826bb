"""``warpdem bench``: throughput on a dense deposited packing (particle-steps/s, contacts/s).

The scene: N monodisperse spheres (radius 1 mm, Hertz-Mindlin with tangential history, friction
0.5) in a walled box sized so they settle into a bed about as tall as it is wide. They start on
a slightly jittered cubic lattice, fall and settle for ``--settle`` steps (untimed), then
``--steps`` steps are timed, neighbour-list rebuilds included. Figures are not a timed test.
"""

from __future__ import annotations

import time

import numpy as np

RADIUS = 1e-3


def bench_scene(n: int, precision: str = "float32", law: str = "hertz_mindlin", radius_ratio: float = 1.0):
    """The benchmark scene for ``n`` spheres (lattice spacing 2.2 r, box footprint ~ bed height)."""
    import warpdem as wd
    from .packing import lattice_positions, uniform_radii

    r_max = RADIUS * radius_ratio ** 0.5
    spacing = 2.2 * r_max
    side = max(4, int(round((n * 0.6) ** (1 / 3))))  # footprint sites per axis; ~0.6 settle ratio
    layers = int(np.ceil(n / side**2))
    width = side * spacing
    pos = lattice_positions((0, 0, 0), (width, width, layers * spacing), spacing, jitter=0.1 * RADIUS, seed=1, count=n)
    scene = wd.Scene(gravity=(0, 0, -9.81), contact=law, precision=precision)
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5,
                       normal_stiffness=5e7 * RADIUS)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=0.4, restitution=0.6, normal_stiffness=2e11 * RADIUS)
    radii = RADIUS if radius_ratio == 1.0 else uniform_radii(n, r_max / radius_ratio, r_max, seed=2)
    scene.add_spheres(pos, radii, "glass")
    pad = 0.1 * RADIUS
    scene.add_box((-pad, -pad, -pad), (width + pad, width + pad, layers * spacing + 5 * RADIUS), "steel")
    return scene


def measure(n: int, device, steps: int, settle: int, precision: str = "float32", law: str = "hertz_mindlin") -> dict:
    """Settle, then time ``steps`` steps; returns the figures as a dict."""
    import warp as wp

    import warpdem as wd

    scene = bench_scene(n, precision, law)
    t_build = time.perf_counter()
    sim = wd.Simulation(scene, device=device, dt_factor=0.2)
    sim.step(max(settle, sim.solver.block_steps))  # also compiles kernels and captures the graph
    wp.synchronize_device(sim.device)
    t_settled = time.perf_counter()
    contacts_before = sim.monitor(warn=False).contact_count
    rebuilds_before = sim.solver.rebuild_count
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(sim.device)
    elapsed = time.perf_counter() - t0
    mon = sim.monitor(warn=False)
    contacts = 0.5 * (contacts_before + mon.contact_count) + _wall_contacts(sim)
    return {
        "device": f"{sim.device.alias} ({sim.device.name})",
        "n": n,
        "shape": "sphere",
        "law": law,
        "precision": precision,
        "steps": steps,
        "seconds": elapsed,
        "particle_steps_per_s": n * steps / elapsed,
        "contacts_per_s": contacts * steps / elapsed,
        "contacts_per_particle": 2 * contacts / n,
        "rebuilds": sim.solver.rebuild_count - rebuilds_before,
        "bytes_per_particle": _bytes_per_particle(sim),
        "setup_s": t_settled - t_build,
    }


def _wall_contacts(sim) -> int:
    c = sim.contacts()
    return int((c["wall"] >= 0).sum())


def _bytes_per_particle(sim) -> float:
    s = sim.solver
    arrays = []
    for current, scratch in s._views:
        arrays += [current.position, current.velocity, current.angular_velocity, current.radius, current.material,
                   current.particle_id, scratch.radius, scratch.material, scratch.particle_id]
    unique = {a.ptr: a.capacity for a in arrays}
    return sum(unique.values()) / sim.particle_count + s.neighbors.bytes_per_particle


def add_arguments(p) -> None:
    p.add_argument("--n", type=int, nargs="+", default=[20000], help="particle counts (default 20000)")
    p.add_argument("--device", default=None, help="Warp device (default: Warp's default)")
    p.add_argument("--steps", type=int, default=512, help="timed steps (default 512)")
    p.add_argument("--settle", type=int, default=2048, help="untimed settling steps first (default 2048)")
    p.add_argument("--precision", nargs="+", default=["float32"], choices=["float32", "float64"])
    p.add_argument("--law", nargs="+", default=["hertz_mindlin"], choices=["hertz_mindlin", "linear"])


def format_row(r: dict) -> str:
    return (
        f"{r['device']:<28} N={r['n']:<9d} {r['shape']:<7} {r['law']:<14} {r['precision']:<8} "
        f"{r['particle_steps_per_s']:.3e} particle-steps/s  {r['contacts_per_s']:.3e} contacts/s  "
        f"Z={r['contacts_per_particle']:.2f}  rebuilds={r['rebuilds']}  {r['bytes_per_particle']:.0f} B/particle"
    )


def main(args) -> int:
    print("warpdem bench: dense deposited packing in a walled box, neighbour rebuilds included")
    for n in args.n:
        for precision in args.precision:
            for law in args.law:
                r = measure(n, args.device, args.steps, args.settle, precision, law)
                print(format_row(r), flush=True)
    return 0
