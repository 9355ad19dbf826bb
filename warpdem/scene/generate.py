"""Specimen generation: particle size distributions and overlap-free random placement (host,
seeded NumPy RNG everywhere).

Size distributions return **diameters** [m]:

- :func:`sieve_curve_diameters`: a sieve curve, sizes with percent passing *by mass* (the lab's
  form). Between sieve sizes the mass is spread uniformly in log(d) (the usual semi-log reading of
  a grading curve), so the number density there goes as d^-4; sampling is stratified, so even a
  few thousand particles reproduce the curve closely.
- :func:`lognormal_diameters`: log-normal *by number* (median d50 and the standard deviation of
  ln d), truncated to [d_min, d_max].
- :func:`uniform_diameters`: uniform *by number* on [d_min, d_max].

:func:`random_packing` places spheres without overlaps in a box, largest first (random sequential
addition with a cell grid), to a count or a target porosity. Random addition jams at a solid
fraction near 0.38 (porosity 0.62): denser specimens are made from this cloud by compressing it
(``Simulation.specimen``, ``element_tests.isotropic_compression``) or by gravity deposition.
"""

from __future__ import annotations

from math import erf, pi, sqrt

import numpy as np

from warpdem.errors import check_positive


def _stratified_uniform(count: int, rng) -> np.ndarray:
    """``count`` values in (0, 1), one in each of ``count`` equal strata, shuffled."""
    u = (np.arange(count) + rng.uniform(size=count)) / count
    rng.shuffle(u)
    return u


def sieve_curve_diameters(sizes, percent_passing, count: int, seed: int = 0) -> np.ndarray:
    """``count`` diameters [m] whose mass distribution follows a sieve curve.

    sizes: sieve openings [m], increasing; percent_passing: percent of the mass finer than each
    size, non-decreasing, from 0 at the smallest size to 100 at the largest (the particles lie
    between the first and the last size)."""
    d = np.asarray(sizes, dtype=np.float64)
    p = np.asarray(percent_passing, dtype=np.float64)
    if d.ndim != 1 or len(d) < 2 or d.shape != p.shape:
        raise ValueError("sieve curve: sizes and percent_passing must be 1-D of the same length >= 2")
    if np.any(d <= 0) or np.any(np.diff(d) <= 0):
        raise ValueError(f"sieve curve sizes = {d.tolist()}: must be positive and increasing [m]")
    if np.any(np.diff(p) < 0) or p[0] != 0.0 or p[-1] != 100.0:
        raise ValueError(f"sieve curve percent_passing = {p.tolist()}: must rise from 0 to 100 [%] "
                         "(0 at the smallest size: no particle finer; 100 at the largest)")
    count = int(check_positive("count", count, "-"))
    rng = np.random.default_rng(seed)
    mass = np.diff(p) / 100.0  # mass fraction of each bin [d_k, d_k+1]
    lo, hi = d[:-1], d[1:]
    # mass log-uniform in a bin: number density ~ d^-4; number per unit mass there is
    # the mean of 1/d^3 over the bin's mass, (1/3)(lo^-3 - hi^-3) / ln(hi/lo)
    number = mass * (lo**-3 - hi**-3) / (3.0 * np.log(hi / lo))
    cumulative = np.concatenate([[0.0], np.cumsum(number)]) / number.sum()
    u = _stratified_uniform(count, rng)
    k = np.clip(np.searchsorted(cumulative, u, side="right") - 1, 0, len(lo) - 1)
    # inverse of the d^-4 number CDF inside bin k
    w = (u - cumulative[k]) / np.where(cumulative[k + 1] > cumulative[k], cumulative[k + 1] - cumulative[k], 1.0)
    return (lo[k] ** -3 - w * (lo[k] ** -3 - hi[k] ** -3)) ** (-1.0 / 3.0)


def lognormal_diameters(d50: float, sigma: float, count: int, d_min: float | None = None, d_max: float | None = None,
                        seed: int = 0) -> np.ndarray:
    """``count`` diameters [m], log-normal by number (median ``d50`` [m], ``sigma`` the standard
    deviation of ln d), truncated to [d_min, d_max] (default: d50 e^(-+3 sigma))."""

    d50 = check_positive("d50", d50, "m")
    sigma = check_positive("sigma", sigma, "-")
    d_min = d50 * np.exp(-3 * sigma) if d_min is None else check_positive("d_min", d_min, "m")
    d_max = d50 * np.exp(3 * sigma) if d_max is None else check_positive("d_max", d_max, "m")
    if not d_min < d50 < d_max:
        raise ValueError(f"lognormal: need d_min < d50 < d_max, got {d_min:g} < {d50:g} < {d_max:g} [m]")
    rng = np.random.default_rng(seed)
    cdf = lambda d: 0.5 * (1.0 + erf(np.log(d / d50) / (sigma * sqrt(2.0))))  # noqa: E731
    u = cdf(d_min) + _stratified_uniform(int(check_positive("count", count, "-")), rng) * (cdf(d_max) - cdf(d_min))
    return d50 * np.exp(sigma * np.sqrt(2.0) * _erfinv(2.0 * u - 1.0))


def uniform_diameters(d_min: float, d_max: float, count: int, seed: int = 0) -> np.ndarray:
    """``count`` diameters [m], uniform by number on [d_min, d_max]."""
    d_min, d_max = check_positive("d_min", d_min, "m"), check_positive("d_max", d_max, "m")
    if d_max < d_min:
        raise ValueError(f"uniform: d_max = {d_max:g} m is below d_min = {d_min:g} m")
    rng = np.random.default_rng(seed)
    return d_min + (d_max - d_min) * _stratified_uniform(int(check_positive("count", count, "-")), rng)


def _erfinv(y: np.ndarray) -> np.ndarray:
    """Inverse error function (Giles' single-precision start, polished by two Newton steps)."""

    y = np.clip(np.asarray(y, np.float64), -1 + 1e-15, 1 - 1e-15)
    w = -np.log((1.0 - y) * (1.0 + y))
    x = np.where(w < 5.0, _poly_small(w - 2.5), _poly_large(np.sqrt(w) - 3.0)) * y
    erf_v = np.vectorize(erf)
    for _ in range(2):
        x -= (erf_v(x) - y) / (2.0 / sqrt(pi) * np.exp(-x * x))
    return x


def _poly_small(w):
    p = 2.81022636e-08
    for c in (3.43273939e-07, -3.5233877e-06, -4.39150654e-06, 0.00021858087, -0.00125372503, -0.00417768164,
              0.246640727, 1.50140941):
        p = c + p * w
    return p


def _poly_large(w):
    p = -0.000200214257
    for c in (0.000100950558, 0.00134934322, -0.00367342844, 0.00573950773, -0.0076224613, 0.00943887047,
              1.00167406, 2.83297682):
        p = c + p * w
    return p


def mass_passing(diameters, sizes) -> np.ndarray:
    """Percent of the sample's mass finer than each size (the sample's sieve curve)."""
    d = np.asarray(diameters, np.float64)
    m = d**3
    return np.array([100.0 * m[d < s].sum() / m.sum() for s in np.asarray(sizes, np.float64)])


def subsample_to_porosity(diameters, volume: float, porosity: float) -> np.ndarray:
    """The fewest of ``diameters`` [m] whose spheres fill ``volume`` [m^3] to 1 - ``porosity``,
    picked evenly across the sorted sizes (the k-th of K at the quantile (k + 1/2) / K of the
    sample): a stratified subsample, which keeps the sample's grading at any count (a prefix of a
    shuffled sample does not: at ~600 grains its sieve curve missed the sample's by 2 points
    in the median). Returned sorted, smallest first."""
    d = np.sort(np.asarray(diameters, np.float64))
    porosity = float(porosity)
    if not 0.0 < porosity < 1.0:
        raise ValueError(f"random_packing porosity = {porosity!r}: must lie in (0, 1) [-]")
    target = (1.0 - porosity) * float(volume)
    sphere = np.pi / 6.0 * d**3
    if sphere.sum() < target:
        raise ValueError(f"random_packing porosity = {porosity:g}: the given diameters fill only "
                         f"{sphere.sum() / volume:.3f} of the box; pass more (or larger) diameters")

    def pick(count):
        return np.minimum(((np.arange(count) + 0.5) * len(d) / count).astype(np.int64), len(d) - 1)

    count = min(len(d), max(1, int(np.ceil(target / sphere.mean()))))
    while count > 1 and sphere[pick(count - 1)].sum() >= target:  # the fewest that reach the target
        count -= 1
    while count < len(d) and sphere[pick(count)].sum() < target:
        count += 1
    return d[pick(count)]


def random_packing(lo, hi, diameters, porosity: float | None = None, seed: int = 0,
                   attempts_per_particle: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """Place spheres without overlaps in the box [lo, hi] [m], largest first.

    diameters: the diameters [m] (e.g. from a size distribution), all placed, in decreasing order;
    with ``porosity``, only as many of them as fill the box to that porosity (spheres whole inside
    the box), taken evenly across their sorted sizes (:func:`subsample_to_porosity`), so that the
    specimen keeps the sample's grading whatever its count. Each sphere gets up to ``attempts_per_particle`` uniform random tries;
    raises ValueError if the box is too full (random addition jams near porosity 0.62).
    Returns (positions (N, 3), radii (N,)) [m].
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if np.any(hi <= lo):
        raise ValueError(f"random_packing box: hi {hi.tolist()} must exceed lo {lo.tolist()} [m]")
    radii = np.asarray(diameters, np.float64) / 2.0
    volume = float(np.prod(hi - lo))
    if porosity is not None:
        radii = subsample_to_porosity(2.0 * radii, volume, porosity) / 2.0
    radii = np.sort(radii)[::-1]  # largest first
    if np.any(2 * radii[0] >= hi - lo):
        raise ValueError(f"random_packing: the largest diameter {2 * radii[0]:g} m does not fit in the box {hi - lo} m")
    rng = np.random.default_rng(seed)
    cell = 2.0 * radii[0]
    dims = np.maximum(1, np.floor((hi - lo) / cell).astype(int))
    cell_size = (hi - lo) / dims
    grid: dict[tuple, list[int]] = {}
    pos = np.zeros((len(radii), 3))
    for k, r in enumerate(radii):
        placed = False
        for _ in range(attempts_per_particle):
            x = rng.uniform(lo + r, hi - r)
            c = tuple(np.minimum(((x - lo) / cell_size).astype(int), dims - 1))
            ok = True
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        for j in grid.get((c[0] + dx, c[1] + dy, c[2] + dz), ()):
                            d = pos[j] - x
                            if d @ d < (r + radii[j]) ** 2:
                                ok = False
                                break
                        if not ok:
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                pos[k] = x
                grid.setdefault(c, []).append(k)
                placed = True
                break
        if not placed:
            phi = float(np.sum(4.0 / 3.0 * np.pi * radii[:k] ** 3)) / volume
            raise ValueError(
                f"random_packing: no room for sphere {k + 1} of {len(radii)} (d = {2 * r:g} m) after "
                f"{attempts_per_particle} tries at solid fraction {phi:.3f}; random addition jams near 0.38 in "
                "bulk and lower in a box only a few diameters wide: use a larger box or a higher porosity, "
                "then compress the specimen"
            )
    return pos, radii
