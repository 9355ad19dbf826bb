"""``warpdem bench --fluid-grid N ...``: the fluid step alone, in fluid cell-steps per second.

The scene: an n^3 grid, periodic sideways, a head difference between bottom and top, a random
porosity in [0.35, 0.5] and drag coefficients of a 1 mm sand bed (Ergun) varying by 2x between
faces, advection on. ``--steps`` steps are timed after two untimed ones (compilation); the
pressure solve's iterations per step are reported with the rate.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np

from .coupled import DEFAULT_TOLERANCE, jax_device_for
from .fluid import FluidConfig, face_porosities, initial_state, make_step


def measure_fluid(n: int, device, steps: int, precision: str = "float32") -> dict:
    cfg = FluidConfig(dims=(n, n, n), lo=(0.0, 0.0, 0.0), hi=(0.004 * n,) * 3,
                      kinds=(("periodic", "periodic"), ("periodic", "periodic"), ("pressure", "pressure")),
                      density=1000.0, viscosity=1e-3, dtype=precision, tolerance=DEFAULT_TOLERANCE[precision])
    if device is None:
        device = "cuda:0" if any(d.platform in ("gpu", "cuda") for d in jax.devices()) else "cpu"
    jdev = jax_device_for(device)
    rng = np.random.default_rng(0)
    dt = np.dtype(precision)
    with jax.default_device(jdev):
        porosity = jnp.asarray(rng.uniform(0.35, 0.5, cfg.dims).astype(dt))
        drag = [jnp.asarray(rng.uniform(1e5, 2e5, cfg.face_shape(a)).astype(dt)) for a in range(3)]
        drag_velocity = [jnp.zeros(cfg.face_shape(a), dt) for a in range(3)]
        faces = face_porosities(cfg, porosity)
        values = jnp.asarray(np.array([[0, 0], [0, 0], [50.0, 0.0]], dt))
        state = initial_state(cfg, porosity, jdev)
        step = make_step(cfg)
        for _ in range(2):
            state, _, info = step(state, porosity, drag, drag_velocity, faces, values, 1e-3)
        jax.block_until_ready(state)
        iterations = 0
        t0 = time.perf_counter()
        for _ in range(steps):
            state, _, info = step(state, porosity, drag, drag_velocity, faces, values, 1e-3)
            iterations += info["iterations"]
        jax.block_until_ready(state)
        elapsed = time.perf_counter() - t0
    return {"device": str(jdev.device_kind), "n": n, "precision": precision, "steps": steps, "seconds": elapsed,
            "cell_steps_per_s": n**3 * steps / elapsed, "iterations": float(iterations) / steps}


def main(args) -> int:
    print("warpdem bench --fluid-grid: the fluid step alone (porous bed, periodic sides, head difference)")
    for n in args.fluid_grid:
        for precision in args.precision:
            r = measure_fluid(n, args.device, max(1, args.steps // 16), precision)
            print(f"{r['device']:<28} {n}^3 cells  {precision:<8} {r['cell_steps_per_s']:.3e} cell-steps/s  "
                  f"{r['iterations']:.1f} pressure iterations/step  ({r['steps']} steps in {r['seconds']:.2f} s)",
                  flush=True)
    return 0
