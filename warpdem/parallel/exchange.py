"""Ghost exchange and migration between ranks over MPI (mpi4py), on a :class:`SlabDecomposition`.

Every rank holds only its own particles: a dict of per-particle NumPy arrays with at least
``"id"`` (global particle ids, int64) and ``"position"`` (N, 3) [m]. :func:`exchange_ghosts`
sends each neighbour the owned particles inside its halo (shifted by a periodic length where
the copy is an image across a seam) and returns what this rank received; :func:`migrate` hands
particles whose centre left this rank's slab to their new owner. Both are collective (every
rank calls them) and deterministic: received particles are ordered by (id, shift).

The transport is mpi4py's pickle-based ``alltoall`` (simple, fine for CPU ranks and modest
counts); the buffer-based ``Alltoallv`` and CUDA-aware transfers come with the distributed
runner. Host arrays only.
"""

import numpy as np

from .decomposition import SlabDecomposition


def _select(arrays: dict, index: np.ndarray) -> dict:
    return {name: value[index] for name, value in arrays.items()}


def _concatenate(parts: list, template: dict) -> dict:
    return {name: np.concatenate([p[name] for p in parts]) if parts else template[name][:0] for name in template}


def send_lists(decomposition: SlabDecomposition, rank: int, positions) -> list:
    """For each rank q, (indices into ``positions`` of this rank's particles that q needs as
    ghosts, the shift [m] along the axis of each copy)."""
    lists = []
    for q in range(decomposition.ranks):
        index, shift = decomposition.ghosts(q, positions)
        if q == rank:  # only images of one's own particles across a periodic seam
            keep = shift != 0.0
            index, shift = index[keep], shift[keep]
        lists.append((index, shift))
    return lists


def exchange_ghosts(comm, decomposition: SlabDecomposition, owned: dict, lists=None, shift: bool = True) -> dict:
    """The ghosts this rank needs from the others: the same fields as ``owned`` plus ``image``
    (-1, 0, +1: the periodic image, position shifted by image x length to lie next to this
    slab; ``shift=False``: left as the owner has it, for a receiver whose own minimum image
    finds the copy - the bits then stay the owner's), ordered by (id, image). ``lists``:
    :func:`send_lists` of ``owned`` (computed if None; pass the same lists to refresh the same
    ghosts with new states: they then arrive in the same order)."""
    size = comm.Get_size()
    if size != decomposition.ranks:
        raise ValueError(f"{size} MPI ranks for a decomposition into {decomposition.ranks} slabs")
    if lists is None:
        lists = send_lists(decomposition, comm.Get_rank(), owned["position"])
    outgoing = []
    for index, offset in lists:
        part = _select(owned, index)
        if shift:
            part["position"] = part["position"].copy()
            part["position"][:, decomposition.axis] += offset
        part["image"] = np.round(offset / decomposition.length).astype(np.int64)
        outgoing.append(part)
    received = comm.alltoall(outgoing)
    ghosts = _concatenate(received, {**owned, "image": np.zeros(0, np.int64)})
    order = np.lexsort((ghosts["image"], ghosts["id"]))
    return _select(ghosts, order)


def migrate(comm, decomposition: SlabDecomposition, owned: dict) -> dict:
    """This rank's particles after each went to the owner of its current position (a periodic
    axis wraps the position into the domain), ordered by id."""
    size = comm.Get_size()
    if size != decomposition.ranks:
        raise ValueError(f"{size} MPI ranks for a decomposition into {decomposition.ranks} slabs")
    owners = decomposition.owner(owned["position"])
    owned = dict(owned)
    if decomposition.periodic:
        wrapped = owned["position"].copy()
        wrapped[:, decomposition.axis] = decomposition.coordinate(wrapped)
        owned["position"] = wrapped
    received = comm.alltoall([_select(owned, np.flatnonzero(owners == q)) for q in range(size)])
    mine = _concatenate(received, owned)
    return _select(mine, np.argsort(mine["id"], kind="stable"))


__all__ = ["exchange_ghosts", "migrate", "send_lists"]
