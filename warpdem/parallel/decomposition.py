"""Spatial decomposition of a scene into slabs, one per rank (the MPI issue's first layer).

A slab decomposition cuts the domain along one axis at ``cuts`` (K + 1 increasing values for K
ranks; the outer two are the domain's bounds). Rank r *owns* the particles whose centre lies in
[cuts[r], cuts[r+1]) and integrates them; it also holds *ghosts*: copies of other ranks'
particles within ``halo`` (the interaction range 2 r_max + skin) of its slab, so that every
pair it must compute has both partners present. Each owner computes its own rows of the full
neighbour list (both directions of a pair are computed, by the two owners, as exact negatives),
so the ghosts are read-only and no force is ever sent back.

Load balance: :meth:`SlabDecomposition.balanced` puts the cuts at quantiles of the particles'
coordinates (equal counts per slab, or equal weights), so a deposition's dense bottom or a
hopper's throat gets narrow slabs; :meth:`imbalance` reports max / mean - 1 of the counts.

Pure NumPy, no communication: the transport (MPI) sits on top of it. Positions in metres,
arrays of shape (N, 3).
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SlabDecomposition:
    """Slabs along ``axis`` between ``cuts`` [m]; ``periodic``: the axis wraps (length
    cuts[-1] - cuts[0]); ``halo`` [m]: ghost width."""

    axis: int
    cuts: tuple
    halo: float
    periodic: bool = False

    def __post_init__(self):
        cuts = np.asarray(self.cuts, dtype=np.float64)
        if self.axis not in (0, 1, 2):
            raise ValueError(f"axis = {self.axis}: must be 0, 1 or 2")
        if cuts.ndim != 1 or len(cuts) < 2 or not np.all(np.diff(cuts) > 0):
            raise ValueError(f"cuts = {self.cuts}: need at least two strictly increasing values")
        if not self.halo > 0:
            raise ValueError(f"halo = {self.halo}: must be > 0 m")
        widths = np.diff(cuts)
        if len(widths) > 1 and widths.min() < self.halo * (1.0 - 1e-12):
            # a ghost must come from a neighbouring slab only (one exchange with each side)
            k = int(np.argmin(widths))
            raise ValueError(f"slab {k} is {widths[k]:.6g} m wide, less than the halo {self.halo:.6g} m: "
                             "use fewer ranks along this axis or a 3D decomposition")
        if self.periodic and len(widths) == 2 and widths.sum() < 2 * self.halo:
            raise ValueError("a periodic axis cut in two must be at least twice the halo long")

    @property
    def ranks(self) -> int:
        return len(self.cuts) - 1

    @property
    def length(self) -> float:
        return float(self.cuts[-1] - self.cuts[0])

    @classmethod
    def balanced(cls, positions, ranks: int, axis: int, lo: float, hi: float, halo: float,
                 periodic: bool = False, weights=None) -> "SlabDecomposition":
        """Cuts at the quantiles of the particles' coordinates along ``axis`` (equal counts per
        slab, or equal sums of ``weights``), within [lo, hi]; a slab narrower than the halo is
        widened at its neighbours' expense (the counts then differ: see :meth:`imbalance`)."""
        if ranks < 1:
            raise ValueError(f"ranks = {ranks}: must be >= 1")
        x = np.asarray(positions, dtype=np.float64)[:, axis]
        w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=np.float64)
        order = np.argsort(x, kind="stable")
        cumulative = np.cumsum(w[order])
        targets = cumulative[-1] * np.arange(1, ranks) / ranks
        xs = x[order]
        if len(x) > 1:
            # cut midway between the last particle of a slab and the first of the next
            k = np.clip(np.searchsorted(cumulative, targets, side="left") + 1, 1, len(x) - 1)
            inner = 0.5 * (xs[k - 1] + xs[k])
        else:
            inner = np.linspace(lo, hi, ranks + 1)[1:-1]
        cuts = np.concatenate([[lo], inner, [hi]])
        # at least a halo between cuts: sweep up, then down from the top
        for k in range(1, ranks):
            cuts[k] = max(cuts[k], cuts[k - 1] + halo)
        for k in range(ranks - 1, 0, -1):
            cuts[k] = min(cuts[k], cuts[k + 1] - halo)
        return cls(axis=axis, cuts=tuple(float(c) for c in cuts), halo=float(halo), periodic=periodic)

    def owner(self, positions) -> np.ndarray:
        """The rank that owns each particle, shape (N,) (a periodic axis wraps first)."""
        x = self.coordinate(positions)
        return np.clip(np.searchsorted(np.asarray(self.cuts), x, side="right") - 1, 0, self.ranks - 1)

    def ghosts(self, rank: int, positions) -> tuple:
        """(indices, shifts): the particles rank ``rank`` needs as ghosts - owned elsewhere and
        within the halo of its slab - and the shift [m] along the axis to add to each (a
        periodic image: +-length, else 0). A particle can appear twice (both images) when the
        slab touches both ends of a periodic axis."""
        x = self.coordinate(positions)
        owners = self.owner(positions)
        lo, hi = self.cuts[rank], self.cuts[rank + 1]
        images = [0.0] + ([-self.length, self.length] if self.periodic else [])
        indices, shifts = [], []
        for shift in images:
            xs = x + shift
            near = (xs >= lo - self.halo) & (xs < hi + self.halo) & ~((owners == rank) & (shift == 0.0))
            if shift != 0.0:
                # an image across the seam is a ghost also when its owner is this rank (one slab)
                near &= (xs < lo) | (xs >= hi)
            idx = np.flatnonzero(near)
            indices.append(idx)
            shifts.append(np.full(len(idx), shift))
        return np.concatenate(indices), np.concatenate(shifts)

    def counts(self, positions) -> np.ndarray:
        """Owned particles per rank, shape (ranks,)."""
        return np.bincount(self.owner(positions), minlength=self.ranks)

    def imbalance(self, positions) -> float:
        """max / mean - 1 of the owned counts (0: perfectly balanced)."""
        c = self.counts(positions)
        return float(c.max() / c.mean() - 1.0) if c.sum() else 0.0

    def coordinate(self, positions) -> np.ndarray:
        """The coordinate along the axis, wrapped into [cuts[0], cuts[-1]) on a periodic axis, (N,)."""
        x = np.asarray(positions, dtype=np.float64)[:, self.axis]
        if self.periodic:
            x = self.cuts[0] + np.mod(x - self.cuts[0], self.length)
        return x


__all__ = ["SlabDecomposition"]
