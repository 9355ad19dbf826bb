"""What a run will cost, told before it starts: its steps and wall time (a run beyond
LONG_RUN_STEPS needs a yes), and its memory, estimated before anything is allocated, so that a
scene too large for the machine is refused with its numbers instead of being killed by the
operating system minutes later.

The per-particle figures are what a sphere Simulation allocates, measured by summing its arrays
(tests/test_memory.py re-measures them and fails when they drift by more than 10 %): a base of
state, grid and masks, a neighbour slot per capacity entry (indices, springs, pair force and
torque, twice where a rebuild double-buffers them) and the wall springs and masks per plane.
Superquadrics, meshes and the fluid add to it: the estimate is a lower bound, and only a run
whose lower bound exceeds the free memory is refused.
"""

from __future__ import annotations

import os

import numpy as np
import warp as wp

LONG_RUN_STEPS = 100_000_000  # a run above this many steps needs --yes (it says how long it would take)
# for the estimate shown with the refusal (docs/performance.md: one H100, one CPU core)
GPU_RATE, CPU_CORE_RATE = 3.0e9, 3.5e6  # particle-steps/s
# bytes: (per particle, per particle and neighbour slot, per particle and wall), by precision
SIMULATION_BYTES = {"float32": (225, 56, 33), "float64": (381, 100, 65)}
LATTICE_BYTES_PER_SITE = 4 * 3 * 8  # the index grid, its sorted copy, the centres and a jittered copy (float64 x 3)


def simulation_bytes(count: int, precision: str, neighbor_capacity: int = 16, walls: int = 0) -> int:
    """Lower bound of the device memory of a sphere Simulation of ``count`` particles [bytes]."""
    base, slot, wall = SIMULATION_BYTES[precision]
    return int(count) * (base + neighbor_capacity * slot + walls * wall)


def available_bytes(device=None) -> int | None:
    """Free memory of a Warp device [bytes]: a GPU's free memory, or for the CPU the host's
    available memory (Linux: MemAvailable); None where it cannot be told."""
    if device is not None and getattr(device, "is_cuda", False):
        return int(device.free_memory)
    return available_host_bytes()


def available_host_bytes() -> int | None:
    """The host's available memory [bytes] (MemAvailable on Linux, free pages elsewhere), or None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def human_bytes(count: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{int(count)} B"


def check_fits(what: str, needed: int, available: int | None, where: str, remedy: str) -> None:
    """Raise ValueError naming ``what``, the memory it needs and what ``where`` has free, when
    ``needed`` exceeds ``available`` (nothing when the free memory cannot be told)."""
    if available is not None and needed > available:
        raise ValueError(f"{what} needs at least {human_bytes(needed)} of memory; {where} has {human_bytes(available)} "
                         f"free: {remedy}")


def check_simulation_memory(scene, device, neighbor_capacity: int = 16) -> int:
    """Refuse, before allocating, a Simulation of ``scene`` on ``device`` whose lower-bound
    estimate exceeds the device's free memory; returns the estimate [bytes]."""

    dev = wp.get_device(device)
    count = scene.particles.count
    needed = simulation_bytes(count, scene.precision, neighbor_capacity, len(scene.planes))
    check_fits(f"a simulation of {count} particles ({scene.precision}, {neighbor_capacity} neighbours a particle)",
               needed, available_bytes(dev), f"device {dev.alias}",
               "use fewer particles (a larger spacing, a smaller box), float32, or a device with more memory")
    return needed


def human_time(seconds: float) -> str:
    for unit, size in (("years", 3.15e7), ("days", 86400.0), ("hours", 3600.0), ("minutes", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def check_run_length(scene, dt: float, total: int, yes: bool, option: str = "--yes") -> None:
    """Refuse a step that the precision cannot hold, and (without ``yes``) a run of more than
    LONG_RUN_STEPS steps, naming its length and what it would take."""

    if not np.isfinite(dt) or dt <= 0.0 or (scene.precision == "float32" and float(np.float32(dt)) == 0.0):
        raise ValueError(f"time step dt = {dt!r} s: not a positive step in {scene.precision} (usually the stiffness "
                         "or a tiny particle: check young / normal_stiffness and the radii)")
    if total > LONG_RUN_STEPS and not yes:
        work = float(total) * max(scene.particles.count, 1)
        raise ValueError(
            f"the run is {total:.4g} steps of dt = {dt:.4g} s ({total * dt:.4g} s of simulated time, {work:.3g} "
            f"particle-steps): about {human_time(work / GPU_RATE)} on one GPU, {human_time(work / CPU_CORE_RATE)} "
            f"on one CPU core. More than {LONG_RUN_STEPS:.0e} steps needs {option}; or shorten the duration, or "
            "check what sets dt (the stiffest material, the smallest particle)")
