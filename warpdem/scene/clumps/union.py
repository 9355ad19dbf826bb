"""The mass properties of a union of overlapping spheres (NumPy only).

The volume, centre of mass and inertia of a union of overlapping spheres are integrals over the
union; the divergence theorem turns each into an integral over the union's boundary, the parts of
the member spheres' surfaces that no other member covers:

    V = 1/3 ∮ x·n dS,   ∫ x_k dV = 1/4 ∮ x_k (x·n) dS,   ∫ x_k x_l dV = 1/5 ∮ x_k x_l (x·n) dS

(from div x = 3, div(x_k x) = 4 x_k, div(x_k x_l x) = 5 x_k x_l). On member i, in polar angles
(θ, φ) about z, another member j covers the cap n·d_j > h_j (d_j = c_j - c_i,
h_j = (r_i² + |d_j|² - r_j²) / (2 r_i)); on each circle of latitude that cap is one arc, found in
closed form, and the uncovered arcs are integrated with 20-point Gauss-Legendre (the integrand is a
trigonometric polynomial of degree 3 in φ: exact to round-off). In θ the integrand is smooth
between breakpoints (where a cap's circle starts or ends and where two caps' circles cross) and
has square-root ends there, which double-exponential (tanh-sinh) quadrature takes at full order;
the error estimate is the change from halving its step. Two equal spheres are within 1e-9 of
the closed-form lens volume and of an independent axial quadrature of their inertia
(tests/test_clumps.py).
"""

from dataclasses import dataclass

import numpy as np


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(20)
_TANH_SINH_STEP = 2.0 ** -3  # h; the error estimate uses 2h
_CHUNK_ELEMENTS = 2_000_000  # polar nodes x arcs x phi nodes evaluated at once
_TANH_SINH_REACH = 3.2  # |k h| <= reach: weights beyond it are below 1e-20


@dataclass(frozen=True)
class MassProperties:
    """Of a body of unit density: ``volume`` [m^3], ``center`` (3,) [m] (the input frame),
    ``inertia`` (3, 3) about the centre [m^5] (times the density: kg m^2), and ``error`` the
    quadrature's estimated relative error of the volume and the inertia."""

    volume: float
    center: np.ndarray
    inertia: np.ndarray
    error: float


def _tanh_sinh(step: float):
    k = np.arange(-int(_TANH_SINH_REACH / step), int(_TANH_SINH_REACH / step) + 1) * step
    u = 0.5 * np.pi * np.sinh(k)
    nodes = np.tanh(u)
    weights = 0.5 * np.pi * step * np.cosh(k) / np.cosh(u) ** 2
    return nodes, weights


def _theta_breakpoints(directions: np.ndarray, cos_alpha: np.ndarray) -> np.ndarray:
    """Polar angles in [0, pi] (sorted, with the ends) where the uncovered surface's outline can
    kink: the highest and lowest points of each cap's circle (axis u_j, cos alpha_j) and the
    points where two circles cross, each kept only where no third cap covers it."""
    def uncovered(n, skip):
        inside = n @ directions.T > cos_alpha + 1e-12
        inside[:, list(skip)] = False
        return ~inside.any(axis=1)

    points = [0.0, np.pi]
    alpha = np.arccos(np.clip(cos_alpha, -1.0, 1.0))
    for j, (u, a) in enumerate(zip(directions, alpha)):
        theta_u, phi_u = np.arccos(np.clip(u[2], -1.0, 1.0)), np.arctan2(u[1], u[0])
        meridian = np.array([np.cos(theta_u) * np.cos(phi_u), np.cos(theta_u) * np.sin(phi_u), -np.sin(theta_u)])
        extremes = np.array([np.cos(a) * u - np.sin(a) * meridian, np.cos(a) * u + np.sin(a) * meridian])
        keep = uncovered(extremes, [j])
        points += list(np.arccos(np.clip(extremes[keep, 2], -1.0, 1.0)))
    for j in range(len(directions)):
        for k in range(j + 1, len(directions)):
            uj, uk, cj, ck = directions[j], directions[k], cos_alpha[j], cos_alpha[k]
            g = float(uj @ uk)
            if abs(g) >= 1.0 - 1e-14:
                continue
            a, b = np.linalg.solve([[1.0, g], [g, 1.0]], [cj, ck])
            base = a * uj + b * uk
            rest = 1.0 - base @ base
            if rest < 0.0:
                continue
            axis = np.cross(uj, uk)
            axis /= np.linalg.norm(axis)
            crossings = np.array([base - np.sqrt(rest) * axis, base + np.sqrt(rest) * axis])
            keep = uncovered(crossings, [j, k])
            points += list(np.arccos(np.clip(crossings[keep, 2], -1.0, 1.0)))
    return np.unique(np.clip(np.array(points), 0.0, np.pi))


def _uncovered_arcs(theta: np.ndarray, offsets: np.ndarray, heights: np.ndarray):
    """Per polar angle (T,), the arcs in phi [0, 2 pi) of the circle of latitude not covered by
    any cap n·d_j > h_j: (start, length) arrays (T, S), length 0 for unused slots."""
    t_count = len(theta)
    if len(offsets) == 0:
        return np.zeros((t_count, 1)), np.full((t_count, 1), 2.0 * np.pi)
    s, c = np.sin(theta)[:, None], np.cos(theta)[:, None]
    radial = np.hypot(offsets[:, 0], offsets[:, 1])[None, :]
    amplitude = s * radial  # A cos(phi - phi0) > B on the circle
    threshold = heights[None, :] - c * offsets[None, :, 2]
    centre = np.broadcast_to(np.arctan2(offsets[:, 1], offsets[:, 0])[None, :], amplitude.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(amplitude > 0.0, threshold / amplitude, np.where(threshold < 0.0, -np.inf, np.inf))
    half = np.where(ratio <= -1.0, np.pi, np.where(ratio >= 1.0, 0.0, np.arccos(np.clip(ratio, -1.0, 1.0))))
    whole = (half >= np.pi).any(axis=1)
    # each covered arc [centre - half, centre + half] as up to two pieces inside [0, 2 pi)
    start = np.mod(centre - half, 2.0 * np.pi)
    end = start + 2.0 * half
    wraps = end > 2.0 * np.pi
    starts = np.concatenate([start, np.where(wraps, 0.0, 0.0)], axis=1)
    ends = np.concatenate([np.minimum(end, 2.0 * np.pi), np.where(wraps, end - 2.0 * np.pi, 0.0)], axis=1)
    live = ends > starts
    starts, ends = np.where(live, starts, 2.0 * np.pi), np.where(live, ends, 2.0 * np.pi)
    order = np.argsort(starts, axis=1)
    starts, ends = np.take_along_axis(starts, order, 1), np.take_along_axis(ends, order, 1)
    reach = np.maximum.accumulate(ends, axis=1)  # the covered extent up to each sorted arc
    previous = np.concatenate([np.zeros((t_count, 1)), reach[:, :-1]], axis=1)
    gap_start, gap_length = previous, np.maximum(starts - previous, 0.0)
    tail_start = reach[:, -1:]
    gap_start = np.concatenate([gap_start, tail_start], axis=1)
    gap_length = np.concatenate([gap_length, np.maximum(2.0 * np.pi - tail_start, 0.0)], axis=1)
    gap_length[whole] = 0.0
    return gap_start, gap_length


def _moments_of_member(center, radius, offsets, heights, theta_nodes, theta_weights):
    """The boundary integrals of one member's uncovered surface at the given polar nodes:
    (V, first moments (3,), second moments (3, 3))."""
    start, length = _uncovered_arcs(theta_nodes, offsets, heights)
    phi = start[..., None] + 0.5 * length[..., None] * (_GL_NODES + 1.0)  # (T, S, 20)
    w_phi = 0.5 * length[..., None] * _GL_WEIGHTS
    st = np.sin(theta_nodes)[:, None, None]
    n = np.stack([st * np.cos(phi), st * np.sin(phi), np.broadcast_to(np.cos(theta_nodes)[:, None, None],
                                                                    phi.shape)], axis=-1)
    x = center + radius * n
    x_dot_n = (n * x).sum(-1)
    w = (theta_weights[:, None, None] * w_phi * radius * radius * st * x_dot_n)  # dS (x·n)
    volume = w.sum() / 3.0
    first = np.einsum("tsq,tsqk->k", w, x) / 4.0
    second = np.einsum("tsq,tsqk,tsql->kl", w, x, x) / 5.0
    return volume, first, second


def union_mass_properties(centers, radii) -> MassProperties:
    """Volume, centre of mass and inertia (unit density) of the union of spheres ``centers``
    (M, 3) [m], ``radii`` (M,) or one radius [m] (see the module docstring)."""
    centers = np.asarray(centers, np.float64).reshape(-1, 3)
    radii = np.broadcast_to(np.asarray(radii, np.float64), (len(centers),)).copy() if np.ndim(radii) == 0 else \
        np.asarray(radii, np.float64).reshape(-1)
    if radii.shape != (len(centers),) or not (np.isfinite(centers).all() and np.isfinite(radii).all()) or \
            (radii <= 0.0).any():
        raise ValueError(f"union_mass_properties: {len(centers)} finite centres and as many radii > 0 m, "
                         f"got radii of shape {radii.shape}")
    results = []
    for step in (_TANH_SINH_STEP, 2.0 * _TANH_SINH_STEP):
        nodes, weights = _tanh_sinh(step)
        volume, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
        for i, (c, r) in enumerate(zip(centers, radii)):
            others = np.arange(len(radii)) != i
            d, rj = centers[others] - c, radii[others]
            dist = np.linalg.norm(d, axis=1)
            identical = (dist == 0.0) & (rj == r)
            inside = (dist + r <= rj) & ~identical
            if inside.any() or (identical & (np.flatnonzero(others) < i)).any():
                continue  # covered by another member (of identical ones the first is kept)
            near = (dist < r + rj) & ~identical
            d, rj, dist = d[near], rj[near], dist[near]
            heights = (r * r + dist * dist - rj * rj) / (2.0 * r)
            breaks = _theta_breakpoints(d / dist[:, None], heights / dist) if len(d) else np.array([0.0, np.pi])
            lo, hi = breaks[:-1], breaks[1:]
            keep = hi - lo > 1e-15
            lo, hi = lo[keep, None], hi[keep, None]
            theta = (0.5 * (hi + lo) + 0.5 * (hi - lo) * nodes).ravel()  # every sub-interval's nodes
            theta_weights = (0.5 * (hi - lo) * weights).ravel()
            chunk = max(1, _CHUNK_ELEMENTS // (20 * (2 * len(d) + 2)))
            for k in range(0, len(theta), chunk):
                v, f, s2 = _moments_of_member(c, r, d, heights, theta[k:k + chunk], theta_weights[k:k + chunk])
                volume, first, second = volume + v, first + f, second + s2
        results.append((volume, first, second))
    (volume, first, second), (coarse_volume, _, coarse_second) = results
    center = first / volume
    inertia = np.trace(second) * np.eye(3) - second  # about the origin
    offset = center @ center * np.eye(3) - np.outer(center, center)
    inertia_c = inertia - volume * offset  # parallel axis
    coarse_inertia = np.trace(coarse_second) * np.eye(3) - coarse_second
    error = max(abs(volume - coarse_volume) / volume,
                np.abs(inertia - coarse_inertia).max() / np.abs(inertia).max())
    return MassProperties(float(volume), center, inertia_c, float(error))


__all__ = ["MassProperties", "union_mass_properties"]
