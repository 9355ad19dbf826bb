"""Simple particle placement helpers (seeded): jittered lattices and random radii.

Full specimen generation (sieve curves, radius expansion, deposition control) belongs to the
element-test issue; these are what scenes, the demo and the benchmark need now.
"""

from __future__ import annotations

import numpy as np

from warpdem.budget import LATTICE_BYTES_PER_SITE, available_host_bytes, check_fits
from warpdem.errors import check_positive, check_range, check_vector3


def lattice_positions(lo, hi, spacing: float, jitter: float = 0.0, seed: int = 0, count: int | None = None) -> np.ndarray:
    """Centres on a simple cubic lattice filling [lo, hi] [m], shape (N, 3).

    Args:
        spacing: lattice constant [m]; the first centre sits spacing/2 inside ``lo``.
        jitter: random displacement of each centre, uniform in +-jitter/2 per axis [m].
        count: keep only the first ``count`` centres (filling z last), if given.
    """
    lo_v, hi_v = np.array(check_vector3("lattice lo", lo, "m")), np.array(check_vector3("lattice hi", hi, "m"))
    spacing = check_positive("lattice spacing", spacing, "m")
    check_range("lattice jitter", jitter, 0.0, spacing, "m")
    n_axis = np.floor((hi_v - lo_v) / spacing + 1e-9).astype(int)
    if (n_axis < 1).any():
        raise ValueError(f"lattice lo = {tuple(lo_v)}, hi = {tuple(hi_v)}: box smaller than spacing = {spacing} m")
    sites = int(np.prod(n_axis.astype(np.float64)))
    check_fits(f"a lattice of spacing {spacing} m in lo = {lo_v.tolist()}, hi = {hi_v.tolist()} ({sites:.3g} sites)",
               sites * LATTICE_BYTES_PER_SITE, available_host_bytes(), "this machine",
               "use a larger spacing or a smaller box")
    grid = np.stack(np.meshgrid(*[np.arange(k) for k in n_axis], indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[np.lexsort((grid[:, 0], grid[:, 1], grid[:, 2]))]  # x fastest, z slowest
    pos = lo_v + (grid + 0.5) * spacing
    if count is not None:
        if count > len(pos):
            raise ValueError(f"lattice count = {count}: only {len(pos)} sites fit in the box")
        pos = pos[:count]
    if jitter > 0:
        pos = pos + np.random.default_rng(seed).uniform(-0.5 * jitter, 0.5 * jitter, pos.shape)
    return pos


def uniform_radii(count: int, radius_min: float, radius_max: float, seed: int = 0) -> np.ndarray:
    """Radii uniform in [radius_min, radius_max] [m], shape (count,)."""
    check_positive("radius_min", radius_min, "m")
    if radius_max < radius_min:
        raise ValueError(f"radius_max = {radius_max}: must be >= radius_min = {radius_min} [m]")
    return np.random.default_rng(seed).uniform(radius_min, radius_max, int(count))


def volume_uniform_radii(count: int, radius_min: float, radius_max: float, seed: int = 0) -> np.ndarray:
    """Radii in [radius_min, radius_max] [m] uniform by volume: every radius interval holds the same
    solid volume (number density ~ r^-3, the small ones far more numerous), shape (count,)."""
    check_positive("radius_min", radius_min, "m")
    if radius_max < radius_min:
        raise ValueError(f"radius_max = {radius_max}: must be >= radius_min = {radius_min} [m]")
    u = np.random.default_rng(seed).uniform(0.0, 1.0, int(count))
    return (radius_min**-2 - u * (radius_min**-2 - radius_max**-2)) ** -0.5


def random_orientations(count: int, seed: int = 0) -> np.ndarray:
    """Uniformly random unit quaternions (w, x, y, z), shape (count, 4) (normalised Gaussians)."""
    q = np.random.default_rng(seed).normal(size=(count, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)
