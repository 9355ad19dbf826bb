"""Superquadric volume and principal inertia: closed forms against Monte Carlo (first part of the
superquadric issue). The tolerance is four standard errors of the seeded Monte Carlo estimate."""

import math

import numpy as np
import pytest

from warpdem import superquadric as sq

SHAPES = [  # a, b, c, eps1, eps2
    (1.0, 0.7, 0.4, 1.0, 1.0),  # ellipsoid
    (1.0, 1.0, 1.0, 0.5, 0.5),  # superball, blockiness 4
    (0.5, 0.8, 1.2, 0.2, 0.3),  # near box
    (1.0, 0.6, 0.5, 0.4, 1.3),  # mixed
    (0.8, 0.8, 0.6, 1.8, 1.6),  # towards the octahedron (convex up to eps = 2)
]


def _monte_carlo(a, b, c, eps1, eps2, n=2_000_000, seed=0):
    """(volume, its standard error, inertia (3,), their standard errors) for density 1."""
    rng = np.random.default_rng(seed)
    half = np.array([a, b, c])
    p = rng.uniform(-1.0, 1.0, (n, 3)) * half
    box = 8.0 * a * b * c
    mask = sq.inside(p, a, b, c, eps1, eps2).astype(float)
    vol, vol_err = box * mask.mean(), box * mask.std() / math.sqrt(n)
    x2, y2, z2 = (p**2).T
    integrands = np.stack([(y2 + z2) * mask, (x2 + z2) * mask, (x2 + y2) * mask])
    return vol, vol_err, box * integrands.mean(axis=1), box * integrands.std(axis=1) / math.sqrt(n)


@pytest.mark.parametrize("shape", SHAPES)
def test_volume_and_inertia_match_monte_carlo(shape):
    vol, vol_err, inertia, inertia_err = _monte_carlo(*shape)
    assert sq.volume(*shape) == pytest.approx(vol, abs=4 * vol_err)
    assert np.all(np.abs(sq.principal_inertia(*shape, density=1.0) - inertia) <= 4 * inertia_err)


def test_published_superball_volume_and_sphere_limit():
    assert sq.volume(1, 1, 1, 0.5, 0.5) == pytest.approx(6.481987, rel=1e-6)  # VALIDATION.md
    r, rho = 0.003, 2500.0
    mass = rho * 4 / 3 * math.pi * r**3
    assert sq.volume(r, r, r, 1, 1) == pytest.approx(4 / 3 * math.pi * r**3, rel=1e-12)
    assert sq.principal_inertia(r, r, r, 1, 1, rho) == pytest.approx([0.4 * mass * r**2] * 3, rel=1e-12)


def test_volume_formula_equals_validation_form():
    """VALIDATION.md writes V = 2abc e1 e2 B(e1/2, e1+1) B(e2/2, e2/2+1): the same number."""
    for a, b, c, e1, e2 in SHAPES:
        other = 2 * a * b * c * e1 * e2 * sq.beta(e1 / 2, e1 + 1) * sq.beta(e2 / 2, e2 / 2 + 1)
        assert sq.volume(a, b, c, e1, e2) == pytest.approx(other, rel=1e-12)


def test_blockiness_convention():
    assert sq.exponents_from_blockiness(4.0, 10.0) == (0.5, 0.2)
    with pytest.raises(ValueError, match="n1 = 0"):
        sq.exponents_from_blockiness(0, 2)
