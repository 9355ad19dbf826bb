"""Superquadric geometry as Warp functions (superquadric issue, part 3; not in the step kernel yet).

Same conventions and formulas as :mod:`warpdem.superquadric` (its NumPy twin is the reference in
the tests). Exponents must lie in (0, 2): eps = 2 would need the octahedral limit of the formula.
"""

import functools

import warp as wp


@functools.cache
def make_support_point(ft, ellipsoids: bool = False):
    """Build ``support_point(n, half_axes, eps1, eps2) -> vec3``: the body-frame surface point
    farthest along the unit body-frame direction ``n`` (closed form, see superquadric.py).
    ``ellipsoids``: every body has eps1 = eps2 = 1, where the formula is A^2 n / |A n| (A the
    diagonal of half-axes): no powers (the exponents are then not read)."""
    vec3 = wp.types.vector(3, ft)

    @wp.func
    def signed(x: ft, magnitude: ft):
        if x < ft(0.0):
            return -magnitude
        return magnitude

    @wp.func
    def support_point(n: vec3, half_axes: vec3, eps1: ft, eps2: ft):
        if wp.static(ellipsoids):
            an = wp.cw_mul(half_axes, n)
            return wp.cw_mul(half_axes, an) / wp.length(an)
        p = ft(2.0) / eps2
        q = ft(2.0) / eps1
        alpha = wp.abs(half_axes[0] * n[0])
        beta = wp.abs(half_axes[1] * n[1])
        gamma = wp.abs(half_axes[2] * n[2])
        m = wp.pow(alpha, p / (p - ft(1.0))) + wp.pow(beta, p / (p - ft(1.0)))
        if m <= ft(0.0):  # n along the z axis: the pole
            return vec3(ft(0.0), ft(0.0), signed(n[2], half_axes[2]))
        r = q / p
        inner = wp.pow(m, r) + wp.pow(m, (r - ft(1.0)) * q / (q - ft(1.0))) * wp.pow(gamma, q / (q - ft(1.0)))
        t = wp.pow(inner, ft(-1.0) / q)
        lam = wp.pow(t, q - ft(1.0)) * wp.pow(m, r - ft(1.0))
        return vec3(
            signed(n[0], half_axes[0] * t * wp.pow(alpha, ft(1.0) / (p - ft(1.0)))),
            signed(n[1], half_axes[1] * t * wp.pow(beta, ft(1.0) / (p - ft(1.0)))),
            signed(n[2], half_axes[2] * wp.pow(lam * gamma, ft(1.0) / (q - ft(1.0)))),
        )

    return support_point


@functools.cache
def make_plane_contact(ft):
    """Build ``plane_contact(center, orientation, half_axes, eps1, eps2, plane_point, plane_normal)``.

    Exact superquadric-plane contact through the support function: the deepest point of the body
    below the plane is the support point along -normal. Returns ``(overlap, contact_point)``
    (overlap <= 0: no contact) [m], with the contact point half-way through the overlap.
    """
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)
    support_point = make_support_point(ft)

    @wp.func
    def plane_contact(center: vec3, orientation: quat, half_axes: vec3, eps1: ft, eps2: ft, plane_point: vec3,
                      plane_normal: vec3):
        direction = wp.quat_rotate_inv(orientation, -plane_normal)
        deepest = center + wp.quat_rotate(orientation, support_point(direction, half_axes, eps1, eps2))
        overlap = -wp.dot(deepest - plane_point, plane_normal)
        return overlap, deepest + (ft(0.5) * overlap) * plane_normal

    return plane_contact
