"""The pore fluid of a run over MPI ranks: every rank holds the whole fluid grid and steps it.

Each rank deposits its own particles' solid volume and drag onto the grid; the deposits are int64
fixed point (:mod:`coupling.exchange`), so their sum over the ranks (``RankReducer``) is the same
bits in any order and equals what one rank deposits for the whole scene. With the same fields,
every rank then takes the same fluid step (JAX; same inputs, same bits), and each pushes its own
particles with it. The fluid is replicated, not split: its cost does not shrink with the rank
count (the fluid grid split across devices is still to come; docs/parallel.md).
"""

import numpy as np


class RankReducer:
    """Sums and maxima of device arrays over the ranks of ``comm`` (through the host; in place)."""

    def __init__(self, comm):
        from mpi4py import MPI

        self.comm, self._sum, self._max = comm, MPI.SUM, MPI.MAX

    def _reduce(self, array, op) -> None:
        local = np.ascontiguousarray(array.numpy())
        total = np.empty_like(local)
        self.comm.Allreduce(local, total, op=op)
        array.assign(total)

    def sum_int64(self, arrays) -> None:
        """Each int64 array summed over the ranks (exact: integers)."""
        for array in arrays:
            self._reduce(array, self._sum)

    def max_float64(self, array) -> None:
        """The float64 array's element-wise maximum over the ranks (exact in any order)."""
        self._reduce(array, self._max)


def replicated_fluid(comm, scene, dt: float, device):
    """The whole fluid of ``scene`` for one rank, summing deposits over ``comm`` (not yet started:
    attach the rank's Simulation, or None, then ``start``)."""
    from coupling.coupled import FluidCoupling

    return FluidCoupling(None, scene=scene, dt=dt, device=device, reducer=RankReducer(comm), start=False)


__all__ = ["RankReducer", "replicated_fluid"]
