"""Runs over several ranks (MPI issue, docs/parallel.md): the decomposition into a grid of boxes, the
ghost exchange and migration over mpi4py, contact history by particle id, and the runner."""

from warpdem.parallel.decomposition import GridDecomposition, grid_shape
from warpdem.parallel.runner import DistributedSimulation

__all__ = ["DistributedSimulation", "GridDecomposition", "grid_shape"]
