"""Upward seepage through a sand bed until it heaves, against Terzaghi's critical gradient.

A bed is deposited dry and saturated; the excess pore pressure at its base is ramped (a traced
boundary value: no recompilation) while the top stays at zero, so water flows up through the
bed. The hydraulic gradient i = head difference / bed height rises until the seepage force
carries the bed's buoyant weight: the effective stress on the base vanishes and the bed lifts,
at Terzaghi's i_c = (Gs - 1)(1 - n). Records i, the load of the bed on its base and the rise of
its surface; writes heave.h5 (the run, with the fluid fields) and heave.png (needs matplotlib):
the base load and the surface rise against i, and the porosity profile before and after.

    python examples/heave.py              # a 12 x 12 x 15 diameter bed, a few minutes on a CPU
    python examples/heave.py --device cuda:0 --width 48
"""

import argparse
import time

import numpy as np
from seepage_beds import DENSITY, WATER, bed_height, deposit_bed, float64_fluid, pyplot, saturated_bed

import warpdem as wd

G = 9.81


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=float, default=12.0, help="bed width in diameters (a multiple of 4)")
    parser.add_argument("--ramp", type=float, default=0.2, help="time to ramp from 0.5 to 1.5 i_c [s]")
    parser.add_argument("--device", default=None)
    args = parser.parse_args()
    float64_fluid()
    bed = deposit_bed(width=args.width, device=args.device)
    positions, radii, side, _ = bed
    height = bed_height(positions, radii)
    solid = float(np.sum(4 / 3 * np.pi * radii**3))
    porosity = 1 - solid / (side * side * height)
    gs = DENSITY / WATER["density"]
    critical = (gs - 1) * (1 - porosity)
    head_c = critical * WATER["density"] * G * height  # excess pressure at the base at i = i_c [Pa]
    print(f"bed: height {height * 1e3:.2f} mm, porosity {porosity:.4f}; Terzaghi i_c = {critical:.4f}")
    sim = saturated_bed(bed, {"kind": "pressure", "value": 0.5 * head_c, "rate": head_c / args.ramp},
                        cells_per_side=int(round(side / 4e-3)), device=args.device)
    weight = (DENSITY - WATER["density"]) * G * solid
    top0 = np.sort(sim.positions()[:, 2])[-max(10, sim.particle_count // 50):].mean()
    profile0 = sim.fluid.fields()["porosity"].mean(axis=(0, 1))
    rows = []
    t0 = time.perf_counter()
    with wd.HDF5Writer("heave.h5") as writer:
        writer.write(sim)
        while sim.time < args.ramp:
            sim.step(200)
            i = sim.scene.fluid.boundary_values(sim.time)[2, 0] / (WATER["density"] * G * height)
            load = abs(sim.wall_forces()[0, 2]) / weight
            top = np.sort(sim.positions()[:, 2])[-max(10, sim.particle_count // 50):].mean()
            rows.append((sim.time, i, load, top - top0))
            if len(rows) % 10 == 0:
                writer.write(sim)
                print(f"t = {sim.time:.4f} s  i = {i:.3f} (i/i_c {i / critical:.3f})  base load / buoyant weight "
                      f"{load:.3f}  surface rise {1e3 * (top - top0):.3f} mm", flush=True)
        writer.write(sim)
    rows = np.array(rows)
    lifted = np.flatnonzero(rows[:, 2] < 0.01)
    heave = rows[lifted[0], 1] if len(lifted) else float("nan")
    print(f"heave (base load < 1 % of the buoyant weight) at i = {heave:.4f}: {heave / critical:.3f} x Terzaghi's "
          f"i_c = {critical:.4f}  ({time.perf_counter() - t0:.0f} s wall)")
    print(sim.fluid.summary())
    plt = pyplot()
    if plt is None:
        return
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(rows[:, 1], rows[:, 2], label="base load / buoyant weight")
    a.set_xlabel("hydraulic gradient i")
    a.set_ylabel("base load / buoyant weight")
    a.axvline(critical, color="k", ls="--", label=f"Terzaghi i$_c$ = {critical:.3f}")
    a2 = a.twinx()
    a2.plot(rows[:, 1], 1e3 * rows[:, 3], color="C3", label="surface rise")
    a2.set_ylabel("surface rise [mm]", color="C3")
    a.legend(loc="center left", fontsize=8)
    z = (np.arange(len(profile0)) + 0.5) * sim.fluid.config.spacing[2] * 1e3
    b.plot(profile0, z, "o-", label="before")
    b.plot(sim.fluid.fields()["porosity"].mean(axis=(0, 1)), z, "s-", label="after the ramp")
    b.set_xlabel("cell porosity (sideways mean)")
    b.set_ylabel("height [mm]")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig("heave.png", dpi=120)
    print("wrote heave.png, heave.h5")


if __name__ == "__main__":
    main()
