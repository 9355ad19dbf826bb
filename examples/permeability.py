"""Constant-head permeability test of a deposited bed: Darcy permeability against Kozeny-Carman.

A bed is deposited dry, saturated, and held in place while water is pushed up through it at a
prescribed superficial velocity U (the fluid alone steps: the particles do not move). In the bed
interior (between the centres of the second and third cells, clear of the bottom wall layer and
the surface) the pressure gradient gives the permeability k = mu U / (dp/dz) [m^2], compared with
Kozeny-Carman k = d^2 n^3 / (180 (1 - n)^2) and Ergun's viscous term (150 in place of 180) at the
slab's measured porosity n, for each drag law. Writes permeability.png (needs matplotlib).

    python examples/permeability.py             # a 12 x 12 x 15 diameter bed, about a minute
    python examples/permeability.py --width 24  # a wider bed (cells stay 4 diameters)
"""

import argparse

import numpy as np
from seepage_beds import DIAMETER, WATER, bed_height, deposit_bed, float64_fluid, periodic_images, pyplot, saturated_bed

from warpdem.analysis.volume import porosity as box_porosity

LAWS = ("ergun_wen_yu", "beetstra", "di_felice")


def measure(bed, law, superficial, device):
    sim = saturated_bed(bed, {"kind": "velocity", "value": superficial}, cells_per_side=int(bed[2] / (4 * DIAMETER)),
                        drag_law=law, device=device)
    fluid = sim.fluid
    fluid.dt = 2e-3  # the fluid's own step: the particles are held (no DEM steps)
    for _ in range(150):
        fluid.exchange()
    p = fluid.fields()["pressure"].mean(axis=(0, 1))
    h = fluid.config.spacing[2]
    return -(p[2] - p[1]) / h, h


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--width", type=float, default=12.0, help="bed width in diameters (a multiple of 4)")
    parser.add_argument("--device", default=None)
    args = parser.parse_args()
    float64_fluid()
    bed = deposit_bed(width=args.width, device=args.device)
    positions, radii, side, _ = bed
    d32 = 2 * np.sum(radii**3) / np.sum(radii**2)
    print(f"bed height {bed_height(positions, radii) * 1e3:.1f} mm, Sauter diameter {d32 * 1e3:.3f} mm")
    velocities = [2e-4, 5e-4, 1e-3, 2e-3]
    results = {}
    for law in LAWS:
        for u in velocities:
            gradient, h = measure(bed, law, u, args.device)
            results[law, u] = WATER["viscosity"] * u / gradient
    n = box_porosity(*periodic_images(positions, radii, side), (0, 0, 1.5 * h), (side, side, 2.5 * h))
    kozeny_carman = d32**2 * n**3 / (180 * (1 - n) ** 2)
    ergun = d32**2 * n**3 / (150 * (1 - n) ** 2)
    print(f"slab porosity n = {n:.4f}: Kozeny-Carman k = {kozeny_carman:.4e} m^2, Ergun (150) k = {ergun:.4e} m^2")
    print(f"{'law':<14} " + " ".join(f"U={u:.0e}".rjust(18) for u in velocities))
    for law in LAWS:
        print(f"{law:<14} " + " ".join(f"{results[law, u]:.4e} ({results[law, u] / kozeny_carman:.3f})".rjust(18)
                                        for u in velocities))
    print("(k [m^2], in brackets k / Kozeny-Carman; Reynolds number rho U d / mu = 0.2 to 2)")
    plt = pyplot()
    if plt is None:
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    for law in LAWS:
        ax.plot(velocities, [results[law, u] for u in velocities], "o-", label=law)
    ax.axhline(kozeny_carman, color="k", ls="--", label="Kozeny-Carman (180)")
    ax.axhline(ergun, color="gray", ls=":", label="Ergun viscous (150)")
    ax.set_xscale("log")
    ax.set_xlabel("superficial velocity U [m/s]")
    ax.set_ylabel("Darcy permeability k [m$^2$]")
    ax.set_title(f"deposited bed, n = {n:.3f}, d$_{{32}}$ = {d32 * 1e3:.2f} mm")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig("permeability.png", dpi=120)
    print("wrote permeability.png")


if __name__ == "__main__":
    main()
