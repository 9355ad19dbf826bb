"""The pore fluid of a run over MPI ranks: every rank holds the whole fluid grid and steps it.

Each rank deposits its own particles' solid volume and drag onto the grid; the deposits are int64
fixed point (:mod:`coupling.exchange`), so their sum over the ranks (:class:`.exchange.RankReducer`) is the same
bits in any order and equals what one rank deposits for the whole scene. With the same fields,
every rank then takes the same fluid step (JAX; same inputs, same bits), and each pushes its own
particles with it. The fluid is replicated, not split: its cost does not shrink with the rank
count (the fluid grid split across devices is still to come; docs/parallel.md).
"""

from warpdem.parallel.exchange import RankReducer


def replicated_fluid(reducer: RankReducer, scene, dt: float, device):
    """The whole fluid of ``scene`` for one rank, summing deposits over the ``reducer``'s ranks
    (not yet started: attach the rank's Simulation, or None, then ``start``)."""
    from coupling.coupled import FluidCoupling

    return FluidCoupling(None, scene=scene, dt=dt, device=device, reducer=reducer, start=False)


__all__ = ["replicated_fluid"]
