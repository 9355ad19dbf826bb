"""Settling of a suspension of glass beads in a closed box of water: hindered settling.

Beads of d = 0.1 mm (density 2500 kg/m^3) fill a closed water-filled box uniformly at solid
fraction phi and are released from rest. The suspension settles as a whole, the displaced water
flowing back up through it, so the beads fall slower than one alone: Richardson & Zaki (1954)
give u = u_t (1 - phi)^n with n = 4.45 Re_t^-0.1 for 0.2 < Re_t < 1 (about 4.6 here) and u_t the
single bead's terminal velocity (Schiller-Naumann, 7.29 mm/s). Records the mean bead velocity and
the height of the suspension's upper front over time; writes settling_cloud.png (needs matplotlib).

    python examples/settling_cloud.py              # phi = 0.05, ~2300 beads, about a minute
    python examples/settling_cloud.py --phi 0.1 --law beetstra
"""

import argparse
import time

import numpy as np
from seepage_beds import float64_fluid, pyplot

import warpdem as wd
from coupling.drag import schiller_naumann_terminal_velocity

D, RHO_P, RHO_F, MU, G = 1e-4, 2500.0, 1000.0, 1e-3, 9.81


def terminal_velocity():
    """Schiller-Naumann terminal velocity of one bead."""
    return schiller_naumann_terminal_velocity(D, RHO_P, RHO_F, MU, G)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--phi", type=float, default=0.05, help="solid fraction of the suspension")
    parser.add_argument("--law", default="di_felice", choices=["di_felice", "ergun_wen_yu", "beetstra"])
    parser.add_argument("--duration", type=float, default=0.12, help="simulated time [s]")
    parser.add_argument("--device", default=None)
    args = parser.parse_args()
    float64_fluid()
    side, height, cell = 2e-3, 6e-3, 4e-4  # box [m]; fluid cells of 4 diameters
    count = int(args.phi * side * side * height / (np.pi / 6 * D**3))
    rng = np.random.default_rng(1)
    positions = np.empty((0, 3))
    while len(positions) < count:  # uniform, without overlaps (dilute: rejection is cheap)
        trial = rng.uniform([D, D, D], [side - D, side - D, height - D], (count, 3))
        positions = np.concatenate([positions, trial])
        from scipy.spatial import cKDTree

        tree = cKDTree(positions)
        clash = {j for i, j in tree.query_pairs(1.05 * D)}
        positions = np.delete(positions, sorted(clash), axis=0)[:count]
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=RHO_P, young=1e6, poisson=0.3, friction=0.3, restitution=0.3)
    scene.set_domain((0, 0, 0), (side, side, height))
    scene.add_box((0, 0, 0), (side, side, height), "glass")
    scene.add_spheres(positions, np.full(len(positions), D / 2), "glass")
    scene.add_fluid(density=RHO_F, viscosity=MU, cells=np.round(np.array([side, side, height]) / cell).astype(int),
                    drag_law=args.law, coupling_interval=10)
    sim = wd.Simulation(scene, device=args.device)
    u_t = terminal_velocity()
    n = 4.45 * (RHO_F * u_t * D / MU) ** -0.1
    hindered = u_t * (1 - args.phi) ** n
    print(f"{sim.particle_count} beads, phi = {args.phi}, dt = {sim.dt:.3g} s; single bead u_t = {u_t * 1e3:.3f} mm/s, "
          f"Richardson-Zaki (n = {n:.2f}): {hindered * 1e3:.3f} mm/s")
    rows = []
    t0 = time.perf_counter()
    while sim.time < args.duration:
        sim.step(500)
        x, v = sim.positions(), sim.velocities()
        front = np.percentile(x[:, 2], 99)
        mid = (x[:, 2] > 0.3 * front) & (x[:, 2] < 0.8 * front)  # inside the suspension, clear of both fronts
        rows.append((sim.time, -v[mid, 2].mean() if mid.any() else np.nan, front))
        print(f"t = {sim.time:.4f} s  mean settling velocity {rows[-1][1] * 1e3:.3f} mm/s  front at "
              f"{front * 1e3:.2f} mm", flush=True)
    rows = np.array(rows)
    steady = rows[len(rows) // 3: 2 * len(rows) // 3]
    front_speed = -np.polyfit(steady[:, 0], steady[:, 2], 1)[0]
    print(f"hindered settling: mean bead velocity {np.nanmean(steady[:, 1]) * 1e3:.3f} mm/s, front speed "
          f"{front_speed * 1e3:.3f} mm/s; Richardson-Zaki {hindered * 1e3:.3f} mm/s "
          f"({time.perf_counter() - t0:.0f} s wall)")
    plt = pyplot()
    if plt is None:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(rows[:, 0], 1e3 * rows[:, 1], label="mean bead velocity (suspension)")
    a.axhline(1e3 * hindered, color="k", ls="--", label="Richardson-Zaki")
    a.axhline(1e3 * u_t, color="gray", ls=":", label="single bead (Schiller-Naumann)")
    a.set_xlabel("time [s]")
    a.set_ylabel("settling velocity [mm/s]")
    a.legend(fontsize=8)
    b.plot(rows[:, 0], 1e3 * rows[:, 2])
    b.set_xlabel("time [s]")
    b.set_ylabel("upper front of the suspension [mm]")
    fig.suptitle(f"{sim.particle_count} beads, d = 0.1 mm, phi = {args.phi}, {args.law}")
    fig.tight_layout()
    fig.savefig("settling_cloud.png", dpi=120)
    print("wrote settling_cloud.png")


if __name__ == "__main__":
    main()
