"""Runs over several ranks (MPI issue): the spatial decomposition first; the transport and the
distributed runner build on it."""

from .decomposition import SlabDecomposition

__all__ = ["SlabDecomposition"]
