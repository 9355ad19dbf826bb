"""Where a coupling step's time goes (GPU or CPU): porosity, the whole exchange, and the DEM
steps of one interval, on the settled `warpdem bench` bed in water.

    python examples/benchmarks/coupling_profile.py [N] [device]
"""

import os
import sys
import time

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
import warp as wp  # noqa: E402

wp.config.quiet = True
import warpdem as wd  # noqa: E402
from warpdem.apps.bench import add_bench_fluid, bench_scene  # noqa: E402

n = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
device = sys.argv[2] if len(sys.argv) > 2 else None
scene, settle = bench_scene(n)
dry = wd.Simulation(scene, device=device)
dry.step(int(settle / dry.dt))
wet = dry.current_scene()
add_bench_fluid(wet, 50)
sim = wd.Simulation(wet, device=device, dt=dry.dt, allow_overlap=True)
f = sim.fluid
sim.step(100)


def timed(name, fn, repeats=5):
    fn()
    wp.synchronize_device(sim.device)
    t = time.perf_counter()
    for _ in range(repeats):
        fn()
    wp.synchronize_device(sim.device)
    ms = 1e3 * (time.perf_counter() - t) / repeats
    print(f"{name:<28} {ms:9.3f} ms", flush=True)
    return ms


print(f"{sim.device.alias} ({sim.device.name}), N = {n}, fluid cells {f.config.dims}")
# the parts of real exchanges, in order (each part's inputs as in a run), each timed to its end
parts = {"porosity (radii + volumes)": f._deposit_porosity, "drag coefficients + faces": f._deposit_drag,
         "fluid step (JAX, synced)": lambda: f._fluid_step(sim.time), "forces back": f._forces,
         "solve check": lambda: f._check_solve(sim.time)}
totals = dict.fromkeys(parts, 0.0)
repeats = 5
for k in range(repeats + 1):
    sim.solver.advance(50, sim.step_count)  # the particles move between exchanges, as in a run
    sim.step_count += 50
    for name, part in parts.items():
        wp.synchronize_device(sim.device)
        t = time.perf_counter()
        part()
        wp.synchronize_device(sim.device)
        if k:  # the first round warms up
            totals[name] += time.perf_counter() - t
for name, total in totals.items():
    print(f"{name:<28} {1e3 * total / repeats:9.3f} ms", flush=True)
exchange = timed("exchange (all)", f.exchange)
dem = timed("50 DEM steps", lambda: sim.solver.advance(50, sim.step_count))
print(f"coupling cost at 1 fluid step per 50 DEM steps: {exchange / dem:.1%} of the DEM time")
