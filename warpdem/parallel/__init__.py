"""Runs over several ranks (MPI issue, docs/parallel.md): the slab decomposition, the ghost
exchange and migration over mpi4py, contact history by particle id, and the first runner."""

from .decomposition import SlabDecomposition
from .runner import DistributedSimulation

__all__ = ["DistributedSimulation", "SlabDecomposition"]
