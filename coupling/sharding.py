"""The fluid grid split over several JAX devices of this process (``add_fluid(devices=K)``).

The fluid's arrays live on a one-axis mesh of K devices, each holding a slab of cells along the
split axis (a ``NamedSharding``); the step is the one-device step of :mod:`coupling.fluid`, which
XLA partitions (GSPMD): each device updates its slab, and the pressure solve's dot products and
its preconditioner's transforms along the split axis exchange what they need between devices.
Face arrays one longer than the cells along the split axis (its walls' faces) are not split
but held whole by every device.

The particles stay on the Warp device: at each coupling step the deposits (porosity, K, Kv) move
from it onto the mesh, and the velocities and pressure gradients the Warp kernels read move back
to it — the same coupling as on one device. The fields agree with one device's to round-off
(the solve's sums run in another order), not bit for bit.
"""

from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def split_axis(dims, count: int) -> int:
    """The axis the fluid is split along: the one with the most cells among those ``count``
    divides (an error if none does)."""
    usable = [a for a in range(3) if dims[a] % count == 0 and dims[a] >= count]
    if not usable:
        raise ValueError(f"add_fluid devices = {count}: no axis of the {tuple(dims)} cells divides into {count} "
                         "equal slabs; choose cells per axis with a multiple of the device count")
    return max(usable, key=lambda a: (dims[a], -a))


def mesh_devices(home, count: int) -> list:
    """``count`` JAX devices of ``home``'s platform, ``home`` first."""
    devices = [d for d in jax.devices(home.platform)]
    if count > len(devices):
        hint = (" (on the CPU: XLA_FLAGS=--xla_force_host_platform_device_count=K before JAX starts)"
                if home.platform == "cpu" else "")
        raise ValueError(f"add_fluid devices = {count}: JAX sees {len(devices)} {home.platform} device(s){hint}")
    start = devices.index(home)
    return (devices[start:] + devices[:start])[:count]


class FluidSharding:
    """Where the fluid's arrays live: ``count`` devices starting at ``home`` (the Warp device's
    JAX device), split along :func:`split_axis`."""

    def __init__(self, dims, count: int, home):
        self.count, self.home = int(count), home
        self.axis = split_axis(dims, self.count)
        self.mesh = Mesh(np.array(mesh_devices(home, self.count)), ("fluid",))

    def spec(self, shape) -> PartitionSpec:
        """Split along the axis where it divides evenly, else whole on every device."""
        if len(shape) == 3 and shape[self.axis] % self.count == 0:
            parts = [None, None, None]
            parts[self.axis] = "fluid"
            return PartitionSpec(*parts)
        return PartitionSpec()

    def put(self, x):
        """``x`` on the mesh."""
        return jax.device_put(x, NamedSharding(self.mesh, self.spec(np.shape(x))))

    def put_all(self, tree):
        return jax.tree_util.tree_map(self.put, tree)

    def gather(self, x):
        """``x`` whole on the home device (what a Warp kernel reads)."""
        return jax.device_put(x, self.home)

    def describe(self) -> str:
        return f"split over {self.count} {self.home.platform} devices along {'xyz'[self.axis]}"


__all__ = ["FluidSharding", "mesh_devices", "split_axis"]
