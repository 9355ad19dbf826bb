"""Ghost exchange and migration between ranks over MPI (mpi4py), on a :class:`GridDecomposition`.

Every rank holds only its own particles: a dict of per-particle NumPy arrays with at least
``"id"`` (global particle ids, int64) and ``"position"`` (N, 3) [m]. :func:`exchange_ghosts`
sends each neighbour the owned particles inside its halo (shifted by a period where the copy is
an image across a seam) and returns what this rank received; :func:`migrate` hands
particles whose centre left this rank's slab to their new owner. Both are collective (every
rank calls them) and deterministic: received particles are ordered by (id, shift).

The transport is mpi4py's pickle-based ``alltoall`` at a decomposition and the buffer-based
``Alltoallv`` for the per-step refresh (:class:`GhostRefresh`); CUDA-aware transfers are still
to come. Host arrays only, except :class:`RankReducer`, which sums or maxes device arrays over
the ranks through the host (the fluid's and the specimen walls' fixed-point deposits).
"""

import numpy as np

from warpdem.parallel.decomposition import GridDecomposition


def _select(arrays: dict, index: np.ndarray) -> dict:
    return {name: value[index] for name, value in arrays.items()}


def _concatenate(parts: list, template: dict) -> dict:
    return {name: np.concatenate([p[name] for p in parts]) if parts else template[name][:0] for name in template}


def send_lists(decomposition: GridDecomposition, rank: int, positions) -> list:
    """For each rank q, (indices into ``positions`` of this rank's particles that q needs as
    ghosts, the shift [m] of each copy, (M, 3))."""
    lists = []
    for q in range(decomposition.ranks):
        index, shift = decomposition.ghosts(q, positions)
        if q == rank:  # only images of one's own particles across a periodic seam
            keep = np.any(shift != 0.0, axis=1)
            index, shift = index[keep], shift[keep]
        lists.append((index, shift))
    return lists


def exchange_ghosts(comm, decomposition: GridDecomposition, owned: dict, lists=None, shift: bool = True,
                    details: bool = False):
    """The ghosts this rank needs from the others: the same fields as ``owned`` plus ``image``
    ((M, 3) of -1, 0, +1: the periodic image along each axis, position shifted by image x period
    to lie next to this box; ``shift=False``: left as the owner has it, for a receiver whose own
    minimum image finds the copy - the bits then stay the owner's), ordered by (id, image).
    ``lists``: :func:`send_lists` of ``owned`` (computed if None; pass the same lists to refresh
    the same ghosts with new states: they then arrive in the same order). ``details``: also
    return the count received from each rank and the order applied to their concatenation (what
    :class:`GhostRefresh` needs)."""
    size = comm.Get_size()
    if size != decomposition.ranks:
        raise ValueError(f"{size} MPI ranks for a decomposition into {decomposition.ranks} boxes")
    if lists is None:
        lists = send_lists(decomposition, comm.Get_rank(), owned["position"])
    period = np.where(decomposition.length > 0, decomposition.length, 1.0)
    outgoing = []
    for index, offset in lists:
        part = _select(owned, index)
        if shift:
            part["position"] = part["position"] + offset
        part["image"] = np.round(offset / period).astype(np.int64).reshape(-1, 3)
        outgoing.append(part)
    received = comm.alltoall(outgoing)
    ghosts = _concatenate(received, {**owned, "image": np.zeros((0, 3), np.int64)})
    order = np.lexsort((*ghosts["image"].T[::-1], ghosts["id"]))
    if details:
        return _select(ghosts, order), np.array([len(part["id"]) for part in received]), order
    return _select(ghosts, order)


class GhostRefresh:
    """The per-step refresh of a fixed set of ghosts: the owners' new ``fields`` (default
    positions, velocities and angular velocities; superquadrics add orientations) in one
    buffer-based ``Alltoallv`` (no pickling), delivered in the order a first
    :func:`exchange_ghosts` gave them (``received``: its counts per source rank; ``pick``: the
    indices of the ghosts kept, into the concatenation of what arrives). Positions travel
    unshifted (the receiver's own minimum image finds a periodic copy)."""

    FIELDS = (("position", 3), ("velocity", 3), ("angular_velocity", 3))

    def __init__(self, comm, lists, received, pick, fields=FIELDS):
        self.comm = comm
        self.fields = tuple(fields)
        width = sum(w for _, w in self.fields)
        self.indices = [index for index, _ in lists]
        self.send_counts = np.array([len(index) for index in self.indices]) * width
        self.receive_counts = np.asarray(received) * width
        self.pick = np.asarray(pick)
        self.width = width

    @property
    def send_rows(self) -> np.ndarray:
        """The owned particles sent, in sending order (indices into the arrays the lists index)."""
        return np.concatenate(self.indices).astype(np.int64) if self.indices else np.zeros(0, np.int64)

    def __call__(self, owned: dict) -> dict:
        """The ghosts' fields from ``owned`` (this rank's particles, the arrays the lists index)."""
        everything = np.hstack([np.asarray(owned[name], dtype=np.float64).reshape(-1, w) for name, w in self.fields])
        return self.exchange(everything[self.send_rows])

    def exchange(self, send: np.ndarray) -> dict:
        """The ghosts' fields from ``send``: the rows :attr:`send_rows` names, packed (R, width)."""
        from mpi4py import MPI

        send = np.ascontiguousarray(send, dtype=np.float64)
        receive = np.empty(int(self.receive_counts.sum()), dtype=np.float64)
        self.comm.Alltoallv([send, self.send_counts, _displacements(self.send_counts), MPI.DOUBLE],
                            [receive, self.receive_counts, _displacements(self.receive_counts), MPI.DOUBLE])
        values = receive.reshape(-1, self.width)[self.pick]
        out, start = {}, 0
        for name, w in self.fields:
            out[name] = values[:, start:start + w]
            start += w
        return out


def _displacements(counts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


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


def migrate(comm, decomposition: GridDecomposition, owned: dict) -> dict:
    """This rank's particles after each went to the owner of its current position (periodic axes
    wrap the position into the domain), ordered by id."""
    size = comm.Get_size()
    if size != decomposition.ranks:
        raise ValueError(f"{size} MPI ranks for a decomposition into {decomposition.ranks} boxes")
    owners = decomposition.owner(owned["position"])
    owned = dict(owned)
    if any(decomposition.periodic):
        owned["position"] = decomposition.wrap(owned["position"])
    received = comm.alltoall([_select(owned, np.flatnonzero(owners == q)) for q in range(size)])
    mine = _concatenate(received, owned)
    return _select(mine, np.argsort(mine["id"], kind="stable"))


__all__ = ["GhostRefresh", "RankReducer", "exchange_ghosts", "migrate", "send_lists"]
