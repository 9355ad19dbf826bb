"""Drained triaxial compression of a sand-like specimen: generate, compress, shear, plot.

A specimen of spheres with a sand-like grading (a sieve curve of a uniform medium sand, scaled
for a fast run) is placed loose in a box, compressed isotropically to p0 with a low preparation
friction (denser), brought to rest with the friction restored, then sheared at constant sigma_3
to 25 % axial strain. Writes triaxial.h5 (the record) and triaxial.png (q/p and volumetric strain
against axial strain, coordination and fabric anisotropy against axial strain).

    python examples/triaxial.py                 # ~600 particles, about a minute on one CPU core
    python examples/triaxial.py --scale 8       # 4x the particles (larger box, same grains)
    python examples/triaxial.py --periodic      # in a deforming periodic cell (no walls)
    python examples/triaxial.py --device cuda:0 --scale 40

Needs matplotlib for the figure (pip install 'warpdem[plots]'); without it, only the HDF5 file.
"""

import argparse
import time

import numpy as np

import warpdem as wd
from warpdem.scene import generate
from warpdem.specimen import procedures as et

# percent passing by mass: a uniform medium sand, scaled x3 so that a few hundred grains make a specimen
SIEVE_SIZES = np.array([0.25, 0.3, 0.355, 0.425, 0.5]) * 3e-3  # [m]
SIEVE_PASSING = [0.0, 15.0, 50.0, 85.0, 100.0]  # [%]


def build(scale: float, seed: int, periodic: bool = False):
    side = 0.0085 * scale ** (1 / 3)  # [m]
    diameters = generate.sieve_curve_diameters(SIEVE_SIZES, SIEVE_PASSING, int(4000 * scale), seed=seed)
    pos, r = generate.random_packing((0, 0, 0), (side,) * 3, diameters, porosity=0.72, seed=seed + 1)
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=0.5, restitution=0.3)
    scene.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
    scene.add_spheres(pos, r, "sand")
    if periodic:  # the element test without wall effects
        scene.set_domain((0, 0, 0), (side,) * 3, periodic=(True, True, True), deformable=True)
    else:
        scene.add_box((0, 0, 0), (side,) * 3, "platen", specimen=True)
    return scene


def plot(rec, path, where="specimen box"):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no figure (pip install 'warpdem[plots]')")
        return
    ea = 100 * rec["axial_strain"]
    fig, ax = plt.subplots(2, 2, figsize=(9, 6.5), sharex=True)
    ax[0, 0].plot(ea, rec["q"] / rec["p"])
    ax[0, 0].set_ylabel("stress ratio q / p [-]")
    ax[0, 1].plot(ea, 100 * rec["volumetric_strain"])
    ax[0, 1].set_ylabel("volumetric strain [%] (compression +)")
    ax[1, 0].plot(ea, rec["coordination_number"], label="Z")
    ax[1, 0].plot(ea, rec["mechanical_coordination_number"], label="Z_m (no rattlers)")
    ax[1, 0].set_ylabel("coordination number [-]")
    ax[1, 0].legend()
    ax[1, 1].plot(ea, rec["fabric_anisotropy"], label="all contacts")
    ax[1, 1].plot(ea, rec["strong_fabric_anisotropy"], label="strong contacts")
    ax[1, 1].set_ylabel("fabric anisotropy [-]")
    ax[1, 1].legend()
    for a in ax[1]:
        a.set_xlabel("axial strain [%]")
    fig.suptitle(f"drained triaxial compression, sigma_3 = {rec['stress'][0, 0] / 1e3:.0f} kPa ({where})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scale", type=float, default=2.0, help="specimen volume factor (default 2: ~600 particles)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--p0", type=float, default=5e4, help="confining stress [Pa] (default 50 kPa)")
    p.add_argument("--strain", type=float, default=0.25, help="final axial strain (default 0.25)")
    p.add_argument("--rate", type=float, default=1.0, help="axial strain rate [1/s] (default 1)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--periodic", action="store_true", help="a deformable periodic cell instead of the walled box")
    p.add_argument("--output", default="triaxial", help="file stem of the .h5 and .png (default triaxial)")
    args = p.parse_args()
    t0 = time.perf_counter()
    sim = wd.Simulation(build(args.scale, args.seed, args.periodic), device=args.device)
    print(f"{sim.particle_count} particles, dt = {sim.dt:.3g} s")
    sim.set_friction(0.1)  # preparation friction: a denser specimen
    print("isotropic compression:", et.isotropic_compression(sim, args.p0, max_time=0.5))
    sim.set_friction(None)
    print("friction restored:", et.run_to_equilibrium(sim, max_time=0.1))
    state = et.specimen_state(sim)
    print(f"void ratio {state['void_ratio']:.3f}, Z = {state['coordination_number']:.2f}")
    rec = et.shear(sim, args.p0, args.rate, args.strain, records=50, progress=True)
    et.write_record(f"{args.output}.h5", rec)
    peak = int(np.argmax(rec["q"] / rec["p"]))
    print(f"peak q/p = {rec['q'][peak] / rec['p'][peak]:.3f} at {100 * rec['axial_strain'][peak]:.1f} % axial strain; "
          f"wrote {args.output}.h5 ({time.perf_counter() - t0:.0f} s)")
    plot(rec, f"{args.output}.png", "periodic cell" if args.periodic else "specimen box")


if __name__ == "__main__":
    main()
