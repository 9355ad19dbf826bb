"""Superquadric shape functions (first part of the superquadric issue): volume and principal
inertia against seeded Monte Carlo (tolerance: four standard errors of the estimate), and the
closed-form support function against dense surface sampling."""

import math

import numpy as np
import pytest

from warpdem.shapes.superquadric import shape as sq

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


@pytest.mark.parametrize("shape", SHAPES)
def test_support_function_against_dense_surface_sampling(shape):
    """The closed-form support point lies on the surface, and no sampled surface point lies
    farther along n (the sampling, 600 x 1200 points, undershoots the true maximum by < 1e-5)."""
    a, b, c, e1, e2 = shape
    rng = np.random.default_rng(7)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    x = sq.support_point(n, *shape)
    f = (np.abs(x[:, 0] / a) ** (2 / e2) + np.abs(x[:, 1] / b) ** (2 / e2)) ** (e2 / e1) + np.abs(x[:, 2] / c) ** (2 / e1)
    assert np.abs(f - 1).max() < 1e-12
    h = sq.support_distance(n, *shape)
    sampled = (n @ sq.surface_points(*shape, count=600).T).max(axis=1)
    assert (h - sampled).min() > -1e-12
    assert (h - sampled).max() < 1e-5
    axes = sq.support_distance(np.eye(3), *shape)
    assert axes == pytest.approx([a, b, c], rel=1e-12)


def test_support_function_sphere_limit():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1)[:, None]
    assert sq.support_distance(n, 0.2, 0.2, 0.2, 1.0, 1.0) == pytest.approx(np.full(50, 0.2), rel=1e-12)


@pytest.mark.parametrize("ellipsoids", [False, True], ids=["general", "ellipsoid closed form"])
@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_warp_support_point_matches_numpy(precision, ellipsoids):
    import warp as wp

    from warpdem.shapes.superquadric.surface import make_support_point

    ft = wp.float32 if precision == "float32" else wp.float64
    vec3 = wp.types.vector(3, ft)
    support_point = make_support_point(ft, ellipsoids)

    @wp.kernel(module="unique")
    def evaluate(n: wp.array(dtype=vec3), half_axes: vec3, eps1: ft, eps2: ft, out: wp.array(dtype=vec3)):
        i = wp.tid()
        out[i] = support_point(n[i], half_axes, eps1, eps2)

    rng = np.random.default_rng(11)
    n = rng.normal(size=(300, 3))
    n[:3] = np.eye(3)  # the axes, the pole included
    n /= np.linalg.norm(n, axis=1)[:, None]
    np_type = np.float32 if precision == "float32" else np.float64
    tolerance = 2e-5 if precision == "float32" else 1e-12
    for a, b, c, e1, e2 in SHAPES:
        if ellipsoids and (e1, e2) != (1.0, 1.0):
            continue
        out = wp.zeros(len(n), dtype=vec3, device="cpu")
        wp.launch(evaluate, len(n), inputs=[wp.array(n.astype(np_type), dtype=vec3, device="cpu"), vec3(a, b, c),
                                            ft(e1), ft(e2)], outputs=[out], device="cpu")
        reference = sq.support_point(n, a, b, c, e1, e2)
        assert np.abs(out.numpy() - reference).max() < tolerance * max(a, b, c)


def test_warp_plane_contact_overlap_is_support_distance():
    """A body at height h(n) above a plane touches it (overlap 0) for any orientation; lowered by
    d it overlaps by exactly d, with the contact point under the deepest surface point."""
    import warp as wp

    from warpdem.shapes.superquadric.surface import make_plane_contact

    plane_contact = make_plane_contact(wp.float64)

    @wp.kernel(module="unique")
    def evaluate(center: wp.array(dtype=wp.vec3d), q: wp.array(dtype=wp.quatd), half_axes: wp.vec3d,
                 eps1: wp.float64, eps2: wp.float64, overlap: wp.array(dtype=wp.float64),
                 point: wp.array(dtype=wp.vec3d)):
        i = wp.tid()
        o, p = plane_contact(center[i], q[i], half_axes, eps1, eps2, wp.vec3d(0.0, 0.0, 0.0),
                             wp.vec3d(0.0, 0.0, 1.0))
        overlap[i] = o
        point[i] = p

    rng = np.random.default_rng(5)
    count = 200
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    for a, b, c, e1, e2 in SHAPES:
        # the plane normal (0, 0, -1) in each body frame: rotate by the inverse orientation
        u, w = -q[:, :3], q[:, 3:4]
        down = np.tile([0.0, 0.0, -1.0], (count, 1))
        t = 2 * np.cross(u, down)
        n_body = down + w * t + np.cross(u, t)
        height = sq.support_distance(n_body, a, b, c, e1, e2)
        depth = rng.uniform(0.0, 0.1 * min(a, b, c), count)
        centers = np.stack([rng.uniform(-1, 1, count), rng.uniform(-1, 1, count), height - depth], axis=1)
        overlap = wp.zeros(count, dtype=wp.float64, device="cpu")
        point = wp.zeros(count, dtype=wp.vec3d, device="cpu")
        wp.launch(evaluate, count, inputs=[wp.array(centers, dtype=wp.vec3d, device="cpu"),
                                           wp.array(q, dtype=wp.quatd, device="cpu"), wp.vec3d(a, b, c), e1, e2],
                  outputs=[overlap, point], device="cpu")
        assert overlap.numpy() == pytest.approx(depth, abs=1e-12)
        assert point.numpy()[:, 2] == pytest.approx(-0.5 * depth, abs=1e-12)
