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

This module is the first part of the superquadric issue; the engine does not simulate
superquadrics yet.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import check_positive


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
