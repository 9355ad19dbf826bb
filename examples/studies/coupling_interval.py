"""The fluid coupling interval (accuracy-versus-speed issue): a bead settling from rest in water.

    python examples/studies/coupling_interval.py [--out docs/img]

A 0.1 mm glass bead (response time to drag tau = m / k = 1.4 ms) starts from rest in water in a
laterally periodic box (cells of 10 diameters, two-way coupling, Wen & Yu drag, float64,
dt = 2e-5 s) and settles for 30 ms (about 20 tau). The fluid steps and the drag is exchanged
every K DEM steps (``coupling_interval``) and held in between. For each K: the largest
difference of the bead's velocity history from the K = 1 run over the whole fall (the transient,
relative to the terminal speed), the slip at the end against Schiller-Naumann's terminal
velocity, and the wall time per simulated second. The safety check warns above K = tau / (2 dt).
"""

import argparse
import time
import warnings

import numpy as np

import warpdem as wd
from coupling.drag import schiller_naumann_terminal_velocity

RHO_F, MU, G, D, RHO_P = 1000.0, 1e-3, 9.81, 1e-4, 2500.0
DT, DURATION = 2e-5, 0.03
INTERVALS = (1, 2, 5, 10, 20, 35, 70, 140, 280)
LATERAL = {"x-": "periodic", "x+": "periodic", "y-": "periodic", "y+": "periodic"}


def terminal_velocity() -> float:
    """Schiller-Naumann: drag balances the buoyant weight."""
    return schiller_naumann_terminal_velocity(D, RHO_P, RHO_F, MU, G)


def settle(interval: int):
    """(time [s], bead velocity z [m/s], final slip z [m/s], wall seconds) for one interval."""
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=RHO_P, young=1e5, poisson=0.3)
    scene.set_domain((0, 0, 0), (0.01, 0.01, 0.02), periodic=(True, True, False))
    scene.add_spheres([[0.0052, 0.0047, 0.016]], [D / 2], "glass")
    scene.add_fluid(density=RHO_F, viscosity=MU, cells=(10, 10, 20), drag_law="ergun_wen_yu",
                    coupling_interval=interval, boundaries={**LATERAL, "z-": "wall", "z+": "wall"})
    sim = wd.Simulation(scene, device="cpu", dt=DT)
    sim.step(interval)  # compile
    sim = wd.Simulation(scene, device="cpu", dt=DT)
    steps = int(round(DURATION / DT))
    t, v = np.zeros(steps + 1), np.zeros(steps + 1)
    wall = 0.0
    for k in range(1, steps + 1):
        t0 = time.perf_counter()
        sim.step(1)
        wall += time.perf_counter() - t0
        t[k], v[k] = sim.time, sim.velocities()[0, 2]
    f = sim.fluid
    slip = f.particle_drag_force.numpy()[0, 2] / f.particle_drag_coefficient.numpy()[0]
    return t, v, slip, wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="folder for coupling_interval.png")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    import jax

    jax.config.update("jax_enable_x64", True)  # the fluid in float64, as the scene's
    u_t = terminal_velocity()
    tau = RHO_P * D**2 / (18 * MU)
    print(f"terminal velocity (Schiller-Naumann) {u_t * 1e3:.3f} mm/s, Stokes response time {tau * 1e3:.2f} ms, "
          f"warning above K = {int(0.5 * tau / DT)}\n")
    print("| K | fluid step / tau | max velocity difference to K = 1 (/ u_t) | final slip error | "
          "wall s per simulated s |")
    print("|---|---|---|---|---|")
    runs = {}
    for interval in INTERVALS:
        runs[interval] = settle(interval)
    reference = runs[1][1]
    rows = []
    for interval, (t, v, slip, wall) in runs.items():
        transient = float(np.abs(v - reference).max()) / u_t
        slip_error = abs(slip - u_t) / u_t  # slip = u - v: the water's velocity less the bead's, upward
        rows.append((interval, transient, slip_error, wall / DURATION))
        diverged = not np.isfinite(slip_error) or transient > 10.0
        print(f"| {interval}{' (warned)' if interval > 0.5 * tau / DT else ''} | {interval * DT / tau:.3f} | "
              + (f"diverges ({transient:.1e})" if diverged else f"{transient:.2e}")
              + f" | {slip_error:.2e} | {wall / DURATION:.1f} |", flush=True)
    if args.out:
        plot(rows, runs, u_t, tau, args.out)


def plot(rows, runs, u_t, tau, folder):
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for interval, transient, _, cost in rows:
        if transient > 10.0 or interval == 1:
            continue  # diverged, or the reference itself
        left.loglog(cost, max(transient, 1e-9), "o", color="C3" if interval == 1 else "C0")
        left.annotate(f"K={interval}", (cost, max(transient, 1e-9)), fontsize=7, xytext=(4, 3), textcoords="offset points")
    left.set_xlabel("cost: wall seconds per simulated second (CPU)")
    left.set_ylabel("max |v - v(K=1)| / u_t over the fall")
    left.set_title("coupling interval: error against cost (K = 1 is the reference)", fontsize=9)
    for interval in (1, 35, 70, 140):
        t, v, _, _ = runs[interval]
        right.plot(t * 1e3, -v * 1e3, label=f"K = {interval} (fluid step {interval * DT / tau:.2f} tau)")
    right.axhline(u_t * 1e3, color="gray", ls="--", lw=0.8, label="Schiller-Naumann")
    right.set_ylim(0, 2 * u_t * 1e3)
    right.set_xlabel("t [ms]")
    right.set_ylabel("settling velocity [mm/s]")
    right.legend(fontsize=7)
    fig.tight_layout()
    path = os.path.join(folder, "coupling_interval.png")
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
