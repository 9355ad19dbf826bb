"""Linear spring-dashpot against Hertz-Mindlin (accuracy-versus-speed issue).

    python examples/studies/contact_law.py [--out docs/img]

The reference is Hertz theory for elastic spheres: contact duration ~ v^-1/5, peak overlap ~
v^4/5. A linear law has one duration at every speed and an overlap ~ v, so a stiffness calibrated
to match Hertz at one impact speed (here the duration at 1 m/s, the usual choice) is off at the
others. The table gives both errors over 0.01-10 m/s (theory, both laws), one simulated check
per law at 1 m/s, and the cost (docs/performance.md: linear runs at 0.95 of Hertz on the CPU).
With --out: contact_law.png, the linear law's errors against the impact speed.
"""

from __future__ import annotations

import argparse
import math
import warnings

from plotting import figure, mark_default

import warpdem as wd
from warpdem.safety import _collision

R, E, NU, RHO = 0.002, 1e8, 0.3, 2500.0
E_STAR = E / (2 * (1 - NU**2))  # sphere-wall, equal materials
MASS = RHO * 4 / 3 * math.pi * R**3


def calibrated_stiffness(speed: float = 1.0) -> float:
    """The linear kn [N/m] whose contact lasts as long as Hertz's at ``speed`` (sphere on a wall)."""
    duration, unused = _collision("hertz_mindlin", E_STAR, MASS, R, speed)
    return MASS * (math.pi / duration) ** 2


def simulated(law: str, kn: float, speed: float = 1.0):
    """(duration [s], peak overlap [m]) of one elastic sphere-wall impact."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64", contact=law, clip_normal_force=False)
    # the wall's stiffness: for linear, normal_stiffness is a same-material contact's kn
    scene.add_material("m", density=RHO, young=E, poisson=NU, friction=0.0, restitution=1.0, normal_stiffness=kn)
    scene.add_spheres([[0, 0, R * 1.0001]], R, "m", velocities=[[0, 0, -speed]])
    scene.add_plane((0, 0, 0), (0, 0, 1), "m")
    sim = wd.Simulation(scene, device="cpu", dt_factor=0.02, safety_warnings=False)
    steps, deepest, touched = 0, 0.0, False
    while True:
        sim.step(1)
        c = sim.contacts()
        if len(c["i"]):
            touched, steps, deepest = True, steps + 1, max(deepest, float(c["overlap"][0]))
        elif touched:
            return steps * sim.dt, deepest


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="folder for contact_law.png")
    args = parser.parse_args()
    warnings.simplefilter("ignore", wd.NumericalSafetyWarning)
    kn = calibrated_stiffness()
    print(f"linear kn calibrated to Hertz's duration at 1 m/s: {kn:.4g} N/m (r = {R} m, E = {E:g} Pa)\n")
    print("| impact speed [m/s] | Hertz duration [s] | linear duration error | Hertz peak overlap [m] | linear overlap error |")
    print("|---|---|---|---|---|")
    speeds, errors = (0.01, 0.1, 0.3, 1.0, 3.0, 10.0), []
    for v in speeds:
        t_h, d_h = _collision("hertz_mindlin", E_STAR, MASS, R, v)
        t_l, d_l = _collision("linear", kn, MASS, R, v)
        errors.append((t_l / t_h - 1, d_l / d_h - 1))
        print(f"| {v:g} | {t_h:.3e} | {t_l / t_h - 1:+.1%} | {d_h:.3e} | {d_l / d_h - 1:+.1%} |")
    if args.out:
        with figure(f"{args.out}/contact_law.png") as (fig, ax):
            ax.semilogx(speeds, [100 * t for t, _ in errors], "o-", label="contact duration")
            ax.semilogx(speeds, [100 * d for _, d in errors], "s-", label="peak overlap")
            ax.axhline(0.0, color="black", lw=0.6)
            mark_default(ax, 1.0, "calibrated at 1 m/s")
            ax.set_xlabel("impact speed [m/s]")
            ax.set_ylabel("linear law against Hertz theory [%]")
            ax.set_title("linear law calibrated to Hertz at 1 m/s (cost: 0.95 of Hertz's per step, CPU)",
                         fontsize=9)
            ax.legend(fontsize=7)
    for law in ("hertz_mindlin", "linear"):
        t, d = simulated(law, kn)
        t_ref, d_ref = _collision(law, E_STAR if law == "hertz_mindlin" else kn, MASS, R, 1.0)
        print(f"\nsimulated {law} at 1 m/s: duration {t:.4e} s ({t / t_ref - 1:+.2%} of its theory), "
              f"overlap {d:.4e} m ({d / d_ref - 1:+.2%})")


if __name__ == "__main__":
    main()
