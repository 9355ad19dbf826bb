"""Superquadric shapes on the host: exponents, volume, principal inertia, inside test (float64).

Shape convention (body frame, half-axes a, b, c [m], exponents eps1 (along z) and eps2 (in xy)):

    (|x/a|^(2/eps2) + |y/b|^(2/eps2))^(eps2/eps1) + |z/c|^(2/eps1) <= 1.

eps = 1 is an ellipsoid, eps -> 0 a box, eps = 2 an octahedron-like body; the shape is convex for
eps <= 2. The "blockiness" form used by LIGGGHTS and others is n1 = 2/eps1, n2 = 2/eps2.

Closed forms (Jaklic, Leonardis & Solina 2000, "Segmentation and Recovery of Superquadrics",
ch. 2), with B the beta function:

    V    = 2 a b c eps1 eps2 B(eps1/2 + 1, eps1) B(eps2/2, eps2/2)
    I_xx = rho a b c eps1 eps2 / 2 [ b^2 B(3 eps2/2, eps2/2) B(eps1/2, 2 eps1 + 1)
                                     + 4 c^2 B(eps2/2, eps2/2 + 1) B(3 eps1/2, eps1 + 1) ]
    I_yy = same with a^2 in place of b^2
    I_zz = rho a b c eps1 eps2 / 2 (a^2 + b^2) B(3 eps2/2, eps2/2) B(eps1/2, 2 eps1 + 1)

The support function h(n) = max over the body of n.x has a closed form too (``support_point``):
it gives the exact superquadric-plane contact.

Supported exponents: 0.1 <= eps1, eps2 <= 1 (``EXPONENT_RANGE``). eps > 1 is convex up to 2, but the
surface then has ridges of infinite curvature along the coordinate planes (the second derivatives
of F diverge there), where the contact solver's Newton step and the curvature-based Hertz radius
are undefined; below 0.1 the faces are so flat and the edges so sharp that the curvature varies over
many decades across one edge and float32 cannot resolve it. The shapes of soil grains (elongated
and angular, not pointed) lie inside the supported range.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from warpdem.errors import check_positive

EXPONENT_RANGE = (0.1, 1.0)


def check_exponents(field: str, eps1: float, eps2: float) -> tuple[float, float]:
    """(eps1, eps2) as floats if both lie in EXPONENT_RANGE, else ValueError naming the range."""
    lo, hi = EXPONENT_RANGE
    out = []
    for name, e in (("eps1", eps1), ("eps2", eps2)):
        v = float(e)
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(
                f"{field} {name} = {v:g}: must lie in [{lo}, {hi}] (blockiness n = 2/eps in [{2 / hi:g}, {2 / lo:g}]); "
                "eps > 1 gives ridges of infinite curvature (convex up to 2, but no contact normal or Hertz "
                "radius there) and eps < 0.1 edges too sharp to resolve in float32"
            )
        out.append(v)
    return out[0], out[1]


@functools.lru_cache(maxsize=4096)
def bounding_radius(a: float, b: float, c: float, eps1: float, eps2: float) -> float:
    """Radius [m] of a sphere about the centre that contains the body (for the broad phase).

    Exact (max(a, b, c)) for the ellipsoid; otherwise the largest distance over a dense surface
    sampling, grown by 0.2 % (well above the sampling error, ~1e-4 relative) and capped by the
    box corner sqrt(a^2 + b^2 + c^2), which bounds every superquadric with eps <= 2.
    """
    corner = math.sqrt(a * a + b * b + c * c)
    if eps1 == 1.0 and eps2 == 1.0:
        return max(a, b, c)
    sampled = float(np.linalg.norm(surface_points(a, b, c, eps1, eps2, count=160), axis=1).max())
    return min(corner, sampled * 1.002)


def beta(x: float, y: float) -> float:
    """The beta function B(x, y) = Gamma(x) Gamma(y) / Gamma(x + y)."""
    return math.exp(math.lgamma(x) + math.lgamma(y) - math.lgamma(x + y))


def exponents_from_blockiness(n1: float, n2: float) -> tuple[float, float]:
    """(eps1, eps2) from blockiness (n1, n2) = (2/eps1, 2/eps2)."""
    return 2.0 / check_positive("n1", n1, "-"), 2.0 / check_positive("n2", n2, "-")


def volume(a: float, b: float, c: float, eps1: float, eps2: float) -> float:
    """Volume [m^3] of the superquadric with half-axes a, b, c [m] and exponents eps1, eps2."""
    return 2.0 * a * b * c * eps1 * eps2 * beta(0.5 * eps1 + 1.0, eps1) * beta(0.5 * eps2, 0.5 * eps2)


def principal_inertia(a: float, b: float, c: float, eps1: float, eps2: float, density: float) -> np.ndarray:
    """Principal moments of inertia (I_xx, I_yy, I_zz) [kg m^2] about the centre, body axes."""
    k = density * a * b * c * eps1 * eps2 / 2.0
    xy = beta(1.5 * eps2, 0.5 * eps2) * beta(0.5 * eps1, 2.0 * eps1 + 1.0)
    z = 4.0 * beta(0.5 * eps2, 0.5 * eps2 + 1.0) * beta(1.5 * eps1, eps1 + 1.0)
    return np.array([k * (b * b * xy + c * c * z), k * (a * a * xy + c * c * z), k * (a * a + b * b) * xy])


def inside(points: np.ndarray, a: float, b: float, c: float, eps1: float, eps2: float) -> np.ndarray:
    """Boolean mask of body-frame points (N, 3) [m] inside or on the superquadric."""
    x, y, z = np.abs(points[:, 0] / a), np.abs(points[:, 1] / b), np.abs(points[:, 2] / c)
    return (x ** (2.0 / eps2) + y ** (2.0 / eps2)) ** (eps2 / eps1) + z ** (2.0 / eps1) <= 1.0


def support_point(n: np.ndarray, a: float, b: float, c: float, eps1: float, eps2: float) -> np.ndarray:
    """Body-frame surface points (N, 3) [m] farthest along unit directions n (N, 3), 0 < eps < 2.

    Solves grad F(x) = lambda n in closed form. With p = 2/eps2, q = 2/eps1,
    alpha = |a n_x|, beta = |b n_y|, gamma = |c n_z| and M = alpha^(p/(p-1)) + beta^(p/(p-1)):
    x/a = t alpha^(1/(p-1)), y/b = t beta^(1/(p-1)), z/c = (lam gamma)^(1/(q-1)) (signs of n), where
    lam = t^(q-1) M^(q/p-1) and t = [M^(q/p) + M^((q/p-1) q/(q-1)) gamma^(q/(q-1))]^(-1/q) puts the
    point on the surface.
    """
    n = np.atleast_2d(np.asarray(n, dtype=np.float64))
    p, q = 2.0 / eps2, 2.0 / eps1
    alpha, beta_, gamma = np.abs(a * n[:, 0]), np.abs(b * n[:, 1]), np.abs(c * n[:, 2])
    m = alpha ** (p / (p - 1.0)) + beta_ ** (p / (p - 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = np.where(m > 0, m ** (q / p), 0.0) + np.where(
            m > 0, m ** ((q / p - 1.0) * q / (q - 1.0)), 0.0) * gamma ** (q / (q - 1.0))
        t = np.where(m > 0, inner ** (-1.0 / q), 0.0)
        lam = np.where(m > 0, t ** (q - 1.0) * m ** (q / p - 1.0), 0.0)
        w = np.where(m > 0, (lam * gamma) ** (1.0 / (q - 1.0)), 1.0)  # n along z only: the pole
    return np.stack([np.sign(n[:, 0]) * a * t * alpha ** (1.0 / (p - 1.0)),
                     np.sign(n[:, 1]) * b * t * beta_ ** (1.0 / (p - 1.0)),
                     np.sign(n[:, 2]) * c * w], axis=1)


def support_distance(n: np.ndarray, a: float, b: float, c: float, eps1: float, eps2: float) -> np.ndarray:
    """Support function h(n) = max over the body of n.x [m] for unit body-frame directions (N, 3)."""
    n = np.atleast_2d(np.asarray(n, dtype=np.float64))
    return (support_point(n, a, b, c, eps1, eps2) * n).sum(axis=1)


def surface_points(a: float, b: float, c: float, eps1: float, eps2: float, count: int = 400) -> np.ndarray:
    """A dense parametric sampling of the surface, (count^2, 3) [m] (for references and plots)."""
    eta = np.linspace(-np.pi / 2, np.pi / 2, count)
    omega = np.linspace(-np.pi, np.pi, 2 * count, endpoint=False)
    eta, omega = np.meshgrid(eta, omega, indexing="ij")

    def signed_power(x, e):
        return np.sign(x) * np.abs(x) ** e

    ce, se = signed_power(np.cos(eta), eps1), signed_power(np.sin(eta), eps1)
    cw, sw = signed_power(np.cos(omega), eps2), signed_power(np.sin(omega), eps2)
    return np.stack([a * ce * cw, b * ce * sw, c * se], axis=-1).reshape(-1, 3)
