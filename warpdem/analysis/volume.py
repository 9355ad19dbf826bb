"""Solid volume of spheres inside a box, exactly (float64, host): porosity and void ratio.

A sphere cut by a box [lo, hi] keeps the volume V = integral over z of A(z) dz, where A(z) is the
area of the disc of radius sqrt(r^2 - z^2) inside the box's rectangle. A(z) has a closed form
(inclusion-exclusion of disc-quadrant areas, below), smooth between the heights where the disc's
radius reaches an edge or a corner of the rectangle, except for a (z - z_k)^(3/2) corner at those
ends; Gauss-Legendre after a cosine change of variable on each piece integrates it to ~1e-11
relative (24 points against 200). So a particle cut by the box boundary counts with its inside
part, not by whether its centre is inside.
"""

from __future__ import annotations

import numpy as np

GAUSS_POINTS = 24  # per piece between kinks: ~1e-11 relative with the cosine substitution
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(GAUSS_POINTS)


def sphere_cap_volume(r, h):
    """Volume of the cap of height h (0 <= h <= 2r) of a sphere of radius r [m^3]."""
    h = np.clip(h, 0.0, 2.0 * r)
    return np.pi * h * h * (3.0 * r - h) / 3.0


def _chord_integral(x, rho):
    """Integral from -rho to x of sqrt(rho^2 - t^2) dt (x clipped to [-rho, rho])."""
    x = np.clip(x, -rho, rho)
    s = np.sqrt(np.maximum(rho * rho - x * x, 0.0))
    return 0.5 * (x * s + rho * rho * np.arcsin(np.clip(x / np.where(rho > 0, rho, 1.0), -1.0, 1.0))) + 0.25 * np.pi * rho * rho


def _disc_quadrant_area(a, b, rho):
    """Area of the disc |(x, y)| < rho (centre 0) with x < a and y < b."""
    a = np.clip(a, -rho, rho)
    full = 2.0 * _chord_integral(a, rho)  # the strip x < a, every y
    c = np.sqrt(np.maximum(rho * rho - b * b, 0.0))  # where the chord half-height equals |b|
    lo = np.minimum(-c, a)
    hi = np.minimum(c, a)
    # on |x| < c the half-height s(x) exceeds |b|: b >= 0 cuts s - b off the strip; b < 0 keeps s + b
    middle = _chord_integral(hi, rho) - _chord_integral(lo, rho)
    width = hi - lo
    cut_top = full - (middle - b * width)
    keep_bottom = middle + b * width
    return np.where(b >= rho, full, np.where(b <= -rho, 0.0, np.where(b >= 0.0, cut_top, keep_bottom)))


def disc_rectangle_area(rho, x0, x1, y0, y1):
    """Area of the disc of radius rho at the origin inside [x0, x1] x [y0, y1] (arrays broadcast)."""
    return (_disc_quadrant_area(x1, y1, rho) - _disc_quadrant_area(x0, y1, rho)
            - _disc_quadrant_area(x1, y0, rho) + _disc_quadrant_area(x0, y0, rho))


def sphere_box_volume(position, radius, lo, hi) -> np.ndarray:
    """Volume of each sphere inside the box [lo, hi] [m^3], shape (N,).

    position (N, 3) [m], radius (N,) or scalar [m]. Exact to round-off (see the module docstring).
    """
    x = np.atleast_2d(np.asarray(position, dtype=np.float64))
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(x),))
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    full = 4.0 / 3.0 * np.pi * r**3
    inside = np.all((x - r[:, None] >= lo) & (x + r[:, None] <= hi), axis=1)
    outside = np.any((x + r[:, None] <= lo) | (x - r[:, None] >= hi), axis=1)
    volume = np.where(inside, full, 0.0)
    cut = np.flatnonzero(~inside & ~outside)
    if len(cut) == 0:
        return volume
    xc, rc = x[cut], r[cut]
    rel_lo, rel_hi = lo - xc, hi - xc  # the box relative to each centre
    x0, x1, y0, y1 = rel_lo[:, 0], rel_hi[:, 0], rel_lo[:, 1], rel_hi[:, 1]
    z_lo = np.maximum(rel_lo[:, 2], -rc)
    z_hi = np.minimum(rel_hi[:, 2], rc)
    # heights where the slice's disc radius meets an edge line or a corner: A(z) has kinks there
    edges = np.stack([x0, x1, y0, y1], axis=1)
    corners = np.stack([np.hypot(x0, y0), np.hypot(x0, y1), np.hypot(x1, y0), np.hypot(x1, y1)], axis=1)
    dist = np.concatenate([np.abs(edges), corners], axis=1)
    kink = np.sqrt(np.maximum(rc[:, None] ** 2 - dist**2, 0.0))
    breaks = np.concatenate([z_lo[:, None], z_hi[:, None], kink, -kink], axis=1)
    breaks = np.sort(np.clip(breaks, z_lo[:, None], z_hi[:, None]), axis=1)
    total = np.zeros(len(cut))
    # on each piece z = a + (b - a)(1 - cos(pi s))/2: the area has a (z - z_kink)^(3/2) corner at
    # a piece's ends (a circular segment being born), which this change of variable makes smooth
    s = 0.5 * (_NODES + 1.0)
    shape, jacobian = 0.5 * (1.0 - np.cos(np.pi * s)), 0.25 * np.pi * np.sin(np.pi * s) * _WEIGHTS
    for k in range(breaks.shape[1] - 1):
        a, b = breaks[:, k], breaks[:, k + 1]
        z = a[:, None] + (b - a)[:, None] * shape[None, :]
        rho = np.sqrt(np.maximum(rc[:, None] ** 2 - z * z, 0.0))
        area = disc_rectangle_area(rho, x0[:, None], x1[:, None], y0[:, None], y1[:, None])
        total += (b - a) * (area * jacobian[None, :]).sum(axis=1)
    volume[cut] = total
    return volume


def solid_fraction(position, radius, lo, hi) -> float:
    """Solid fraction of the box [lo, hi] occupied by spheres (exact; overlaps counted twice)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    return float(sphere_box_volume(position, radius, lo, hi).sum() / np.prod(hi - lo))


def porosity(position, radius, lo, hi) -> float:
    """Porosity n = 1 - solid fraction of the box [lo, hi] (spheres, exact)."""
    return 1.0 - solid_fraction(position, radius, lo, hi)


def void_ratio(position, radius, lo, hi) -> float:
    """Void ratio e = n / (1 - n) of the box [lo, hi] (spheres, exact)."""
    phi = solid_fraction(position, radius, lo, hi)
    return (1.0 - phi) / phi


def packing_fraction_in_box(position, radius, lo, hi, samples: int = 200_000, seed: int = 0) -> float:
    """Solid fraction of the box [lo, hi] by Monte Carlo (``samples`` points; error ~ 1/sqrt(samples)).

    For any overlapping spheres it counts the union (a point inside two spheres counts once);
    :func:`solid_fraction` is exact but counts overlap volumes twice (negligible at DEM overlaps).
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
