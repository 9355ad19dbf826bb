"""Host-side measures of a packing (float64)."""

from __future__ import annotations

import numpy as np


def sphere_cap_volume(r, h):
    """Volume of the cap of height h (0 <= h <= 2r) of a sphere of radius r [m^3]."""
    h = np.clip(h, 0.0, 2.0 * r)
    return np.pi * h * h * (3.0 * r - h) / 3.0


def packing_fraction_in_box(position, radius, lo, hi, samples: int = 200_000, seed: int = 0) -> float:
    """Solid fraction of the box [lo, hi] (Monte Carlo, ``samples`` points; error ~ 1/sqrt(samples)).

    Counts the parts of spheres inside the box exactly as they fall, so particles cut by the box
    boundary contribute only their inside part.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    rng = np.random.default_rng(seed)
    pts = rng.uniform(lo, hi, size=(samples, 3))
    rmax = float(np.max(radius))
    near = np.all((position > lo - rmax) & (position < hi + rmax), axis=1)
    x, r = position[near], radius[near]
    # bin the spheres on a coarse grid so each sample point tests only nearby spheres
    cell = 2.0 * rmax
    dims = np.maximum(1, np.ceil((hi - lo + 2 * rmax) / cell).astype(int))
    origin = lo - rmax
    keys = np.clip(((x - origin) / cell).astype(int), 0, dims - 1)
    lin = (keys[:, 2] * dims[1] + keys[:, 1]) * dims[0] + keys[:, 0]
    order = np.argsort(lin, kind="stable")
    lin_sorted = lin[order]
    inside = np.zeros(samples, dtype=bool)
    pk = np.clip(((pts - origin) / cell).astype(int), 0, dims - 1)
    for dz in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                c = pk + np.array([dx, dy, dz])
                ok = np.all((c >= 0) & (c < dims), axis=1)
                cl = (c[:, 2] * dims[1] + c[:, 1]) * dims[0] + c[:, 0]
                start = np.searchsorted(lin_sorted, cl, "left")
                end = np.searchsorted(lin_sorted, cl, "right")
                width = (end - start) * ok
                for k in range(int(width.max(initial=0))):
                    sel = np.flatnonzero(width > k)
                    s = order[start[sel] + k]
                    d2 = ((pts[sel] - x[s]) ** 2).sum(axis=1)
                    inside[sel] |= d2 < r[s] ** 2
    return float(inside.mean())
