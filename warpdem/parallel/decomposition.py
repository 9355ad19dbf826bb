"""Spatial decomposition of a scene into a grid of boxes, one per rank (slabs are a grid one
box thick along two axes).

A :class:`GridDecomposition` cuts each axis at its own increasing values: ``cuts[a]`` holds
k_a + 1 values for k_a sub-domains along axis a (the outer two are the domain's bounds there),
and the ranks are the k_x k_y k_z boxes, numbered in C order of their (i_x, i_y, i_z). Rank r
*owns* the particles whose centre lies in its box and integrates them; the first and last box
along a non-periodic axis extend to infinity, so a particle outside the bounds still has an
owner. A rank also holds *ghosts*: copies of other ranks' particles within ``halo`` (the
interaction range 2 r_max + skin) of its box, so that every pair it must compute has both
partners present. Each owner computes its own rows of the full neighbour list (both directions
of a pair are computed, by the two owners, as exact negatives), so the ghosts are read-only and
no force is ever sent back.

Periodic axes: along a periodic axis that is cut, a particle near one end is also a ghost of
the box at the other end, as its periodic image (a shift of one period); along a periodic axis
that is not cut, every box spans the whole period and the rank's own periodic domain finds the
images, so no image is sent.

Load balance: :meth:`GridDecomposition.balanced` puts each axis's cuts at quantiles of the
particles' coordinates along it (equal counts per layer of boxes, or equal weights), so a
deposition's dense bottom or a hopper's throat gets thin layers; a box narrower than the halo
is widened at its neighbours' expense; :meth:`imbalance` reports max / mean - 1 of the counts.
:func:`grid_shape` picks the grid for K ranks (least cut area).

Pure NumPy, no communication: the transport (MPI) sits on top of it. Positions in metres,
arrays of shape (N, 3).
"""

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridDecomposition:
    """Boxes between ``cuts`` (three increasing tuples, one per axis) [m]; ``periodic``: which
    axes wrap (period cuts[a][-1] - cuts[a][0]); ``halo`` [m]: ghost width."""

    cuts: tuple
    halo: float
    periodic: tuple = (False, False, False)

    def __post_init__(self):
        if len(self.cuts) != 3 or len(self.periodic) != 3:
            raise ValueError("cuts and periodic: one entry per axis (x, y, z)")
        if not self.halo > 0:
            raise ValueError(f"halo = {self.halo}: must be > 0 m")
        for axis, values in enumerate(self.cuts):
            cuts = np.asarray(values, dtype=np.float64)
            if cuts.ndim != 1 or len(cuts) < 2 or not np.all(np.diff(cuts) > 0):
                raise ValueError(f"cuts along {'xyz'[axis]} = {values}: need at least two strictly increasing values")
            widths = np.diff(cuts)
            if len(widths) > 1 and widths.min() < self.halo * (1.0 - 1e-12):
                # a ghost must come from a neighbouring box only
                k = int(np.argmin(widths))
                raise ValueError(f"box {k} along {'xyz'[axis]} is {widths[k]:.6g} m wide, less than the halo "
                                 f"{self.halo:.6g} m: use fewer ranks along this axis")
            if self.periodic[axis] and len(widths) == 2 and widths.sum() < 2 * self.halo:
                raise ValueError(f"a periodic axis ({'xyz'[axis]}) cut in two must be at least twice the halo long")

    @property
    def shape(self) -> tuple:
        """Boxes along x, y and z."""
        return tuple(len(c) - 1 for c in self.cuts)

    @property
    def ranks(self) -> int:
        return int(np.prod(self.shape))

    @property
    def length(self) -> np.ndarray:
        """The extent between the outer cuts along each axis (the period of a periodic one) [m], (3,)."""
        return np.array([c[-1] - c[0] for c in self.cuts], dtype=np.float64)

    @classmethod
    def balanced(cls, positions, shape, lo, hi, halo: float, periodic=(False, False, False),
                 weights=None) -> "GridDecomposition":
        """Cuts along each axis at the quantiles of the particles' coordinates (equal counts per
        layer of boxes, or equal sums of ``weights``), within [lo, hi] (3-vectors) [m]."""
        shape = tuple(int(k) for k in shape)
        if len(shape) != 3 or min(shape) < 1:
            raise ValueError(f"shape = {shape}: three box counts >= 1")
        x = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        w = np.ones(len(x)) if weights is None else np.asarray(weights, dtype=np.float64)
        cuts = tuple(_balanced_cuts(x[:, a], w, shape[a], float(lo[a]), float(hi[a]), halo) for a in range(3))
        return cls(cuts=cuts, halo=float(halo), periodic=tuple(bool(p) for p in periodic))

    def box_index(self, positions) -> np.ndarray:
        """(i_x, i_y, i_z) of the box each particle's centre lies in, shape (N, 3) (periodic
        axes wrap first; beyond a non-periodic axis's bounds: the end box)."""
        x = self.wrap(positions)
        return np.column_stack([
            np.clip(np.searchsorted(np.asarray(self.cuts[a]), x[:, a], side="right") - 1, 0, self.shape[a] - 1)
            for a in range(3)
        ])

    def owner(self, positions) -> np.ndarray:
        """The rank that owns each particle, shape (N,)."""
        return np.ravel_multi_index(self.box_index(positions).T, self.shape)

    def box(self, rank: int) -> tuple:
        """(lo, hi) of rank ``rank``'s box [m], each (3,); a non-periodic axis's end boxes reach
        to -inf / +inf."""
        index = np.unravel_index(rank, self.shape)
        lo, hi = np.empty(3), np.empty(3)
        for a in range(3):
            k, cuts = index[a], self.cuts[a]
            lo[a] = -np.inf if k == 0 and not self.periodic[a] else cuts[k]
            hi[a] = np.inf if k == self.shape[a] - 1 and not self.periodic[a] else cuts[k + 1]
        return lo, hi

    def ghosts(self, rank: int, positions) -> tuple:
        """(indices, shifts): the particles rank ``rank`` needs as ghosts - owned elsewhere and
        within the halo of its box - and the shift [m] to add to each, shape (M, 3) (a periodic
        image along a cut periodic axis: +-period, else 0). A particle can appear several times
        (its images) when the box touches both ends of a periodic axis."""
        x = self.wrap(positions)
        owners = self.owner(positions)
        lo, hi = self.box(rank)
        period = self.length
        imaged = [a for a in range(3) if self.periodic[a] and self.shape[a] > 1]
        indices, shifts = [], []
        for signs in itertools.product((0, -1, 1), repeat=len(imaged)):
            shift = np.zeros(3)
            for a, s in zip(imaged, signs):
                shift[a] = s * period[a]
            xs = x + shift
            near = np.all((xs >= lo - self.halo) & (xs < hi + self.halo), axis=1)
            if not any(signs):
                near &= owners != rank
            else:
                # an image across a seam is a ghost also when its owner is this rank (two boxes
                # along the axis): it must lie outside the box along every shifted axis
                for a, s in zip(imaged, signs):
                    if s:
                        near &= (xs[:, a] < lo[a]) | (xs[:, a] >= hi[a])
            idx = np.flatnonzero(near)
            indices.append(idx)
            shifts.append(np.tile(shift, (len(idx), 1)))
        return np.concatenate(indices), np.concatenate(shifts)

    def counts(self, positions) -> np.ndarray:
        """Owned particles per rank, shape (ranks,)."""
        return np.bincount(self.owner(positions), minlength=self.ranks)

    def imbalance(self, positions) -> float:
        """max / mean - 1 of the owned counts (0: perfectly balanced)."""
        c = self.counts(positions)
        return float(c.max() / c.mean() - 1.0) if c.sum() else 0.0

    def wrap(self, positions) -> np.ndarray:
        """Positions with each periodic axis wrapped into [cuts[0], cuts[-1]), (N, 3); a
        coordinate already inside keeps its bits."""
        x = np.array(positions, dtype=np.float64).reshape(-1, 3)
        for a in range(3):
            lo, hi = self.cuts[a][0], self.cuts[a][-1]
            outside = (x[:, a] < lo) | (x[:, a] >= hi)
            if self.periodic[a] and outside.any():
                x[outside, a] = lo + np.mod(x[outside, a] - lo, self.length[a])
        return x

    def describe(self) -> str:
        """``"2 x 1 x 3 boxes"`` or ``"slabs along z"``."""
        cut = [a for a in range(3) if self.shape[a] > 1]
        if len(cut) == 1:
            return f"slabs along {'xyz'[cut[0]]}"
        return " x ".join(str(k) for k in self.shape) + " boxes"


def _balanced_cuts(x: np.ndarray, w: np.ndarray, parts: int, lo: float, hi: float, halo: float) -> tuple:
    """``parts`` + 1 cuts in [lo, hi] at the weighted quantiles of ``x``, at least a halo apart."""
    if parts == 1:
        return (lo, hi)
    order = np.argsort(x, kind="stable")
    cumulative = np.cumsum(w[order])
    xs = x[order]
    if len(x) > 1:
        # cut midway between the last particle of a layer and the first of the next
        targets = cumulative[-1] * np.arange(1, parts) / parts
        k = np.clip(np.searchsorted(cumulative, targets, side="left") + 1, 1, len(x) - 1)
        inner = 0.5 * (xs[k - 1] + xs[k])
    else:
        inner = np.linspace(lo, hi, parts + 1)[1:-1]
    cuts = np.concatenate([[lo], inner, [hi]])
    # at least a halo between cuts: sweep up, then down from the top
    for k in range(1, parts):
        cuts[k] = max(cuts[k], cuts[k - 1] + halo)
    for k in range(parts - 1, 0, -1):
        cuts[k] = min(cuts[k], cuts[k + 1] - halo)
    return tuple(float(c) for c in cuts)


def slabs(ranks: int, axis: int) -> tuple:
    """The grid shape of ``ranks`` slabs along ``axis``."""
    shape = [1, 1, 1]
    shape[axis] = int(ranks)
    return tuple(shape)


def grid_shape(ranks: int, extent, halo: float) -> tuple:
    """The (k_x, k_y, k_z) with k_x k_y k_z = ``ranks`` that cuts the least area through a box
    of ``extent`` [m] (3,), each box at least ``halo`` wide; ties go to fewer cut axes, then to
    cutting the later axis (z before y before x)."""
    extent = np.asarray(extent, dtype=np.float64)
    best = None
    for kx in range(1, ranks + 1):
        for ky in range(1, ranks // kx + 1):
            if ranks % (kx * ky):
                continue
            shape = (kx, ky, ranks // (kx * ky))
            if any(k > 1 and e / k < halo for k, e in zip(shape, extent)):
                continue
            area = sum((k - 1) * np.prod(np.delete(extent, a)) for a, k in enumerate(shape))
            key = (round(area / np.prod(extent) * extent.max(), 9), sum(k > 1 for k in shape), shape)
            if best is None or key < best[0]:
                best = (key, shape)
    if best is None:
        raise ValueError(f"{ranks} ranks: no grid of boxes at least {halo:.6g} m wide fits in {extent.tolist()} m; "
                         "use fewer ranks")
    return best[1]


__all__ = ["GridDecomposition", "grid_shape", "slabs"]
