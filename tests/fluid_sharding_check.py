"""Run with XLA_FLAGS=--xla_force_host_platform_device_count=4 (tests/test_coupling_sharding.py
starts it): a two-way coupled seepage column with its fluid split over 2 and 4 JAX CPU devices
against the same run with the fluid on one device."""

import os
import sys

os.environ.setdefault("JAX_ENABLE_X64", "1")

import numpy as np  # noqa: E402

import warpdem as wd  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from helpers import seepage_column  # noqa: E402


def run(devices: int, steps: int = 1500):
    scene = seepage_column()
    scene.fluid.devices = devices
    sim = wd.Simulation(scene, device="cpu", safety_warnings=False)
    sim.step(steps)
    return sim


def main() -> int:
    import warnings

    warnings.simplefilter("ignore")
    one = run(1)
    fields = one.fluid.fields()
    problems = []
    for devices in (2, 4):
        split = run(devices)
        shards = len(split.fluid.state.pressure.addressable_shards)
        if shards != devices:
            problems.append(f"devices = {devices}: the pressure is held in {shards} shards")
        for name, value in split.fluid.fields().items():
            scale = float(np.abs(fields[name]).max())
            error = float(np.abs(value - fields[name]).max())
            # The split solve sums in another order, so the particles part by round-off (1e-14 m
            # here) and a cell's solid volume sooner or later by one fixed-point quantum (2^-40 of
            # the largest sphere's volume, 1e-13 in porosity); divided by the fluid step in the
            # continuity source d(eps)/dt, one quantum moves this column's pressure by ~3e-7 Pa
            # (1e-8 of it, whatever the solver tolerance: measured at 1e-10 to 1e-13).
            pressure_like = name == "pressure" or name.startswith("boundary_pressure")  # the boundaries' from it
            if not error <= (1e-6 if pressure_like else 1e-9) * scale:
                problems.append(f"devices = {devices}: {name} differs from one device's by {error:.3e} (of {scale:.3e})")
        moved = float(np.abs(one.positions() - seepage_column().particles.position).max())
        dx = float(np.abs(split.positions() - one.positions()).max())
        if not (dx <= 1e-9 * moved and moved > 1e-4):
            problems.append(f"devices = {devices}: positions differ from one device's by {dx:.3e} m "
                            f"(the particles moved {moved:.3e} m)")
        print(f"devices = {devices}: {split.fluid.sharding.describe()}, max |dx| {dx:.3e} m of {moved:.3e} m moved")
    print("\n".join(problems) if problems else "ok")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
