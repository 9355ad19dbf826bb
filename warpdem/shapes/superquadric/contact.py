"""Superquadric contact geometry as Warp functions: curvature, support with shape operator, and the
two-stage pair solve (superquadric-superquadric and superquadric-sphere).

**What is computed.** For convex bodies A and B with support functions h_A, h_B and centre
separation d = x_B - x_A, the overlap of their projections on a unit direction n is
delta(n) = h_A(n) + h_B(-n) - n.d. The bodies touch iff delta(n) > 0 for every n (separating
axis theorem); the overlap reported is the penetration depth min_n delta(n) and the contact normal
its minimiser (at which the two support points lie on a common normal line).

**Stage 1, midway point** (Podlozhnyuk, Pirker & Kloss 2017): the point x where the two bodies,
scaled by one factor about their centres, first touch: g_A(x) = g_B(x) and grad g_A + lam grad g_B
= 0, with g = F^(1/q) the gauge (degree-1 homogeneous form of the inside-outside function F).
min_x max(g_A, g_B) is convex, so x is unique and Newton on these four equations, backtracking on
their residual, converges from the centre-line start (closed form) or from last step's point
(warm start, kept in the contact history). The common gauge value tells contact (g < 1) from
none; x is the contact point, well defined even face to face.
**Stage 2, normal polish**: Newton on the unit sphere for min_n delta(n), started from the midway
normal grad g_A / |grad g_A|. With an orthonormal tangent basis (t1, t2), the gradient is
g = (t1.D, t2.D), D = p_A(n) - p_B(-n) (closed-form support points), and the Hessian
J = C_A + C_B - delta I, C = S^-1 the radius-of-curvature tensor of each body at its support point
(S: shape operator from the closed-form derivatives of F). Only steps that lower delta are taken.
On near-flat faces delta(n) has a kink (the support point jumps across the face) where |g| stays
finite; the polish then stops when no step down to ``NEWTON_TOLERANCE`` rad lowers delta.

Tolerances: ``MIDWAY_TOLERANCE`` on the midway residual, ``NEWTON_TOLERANCE`` = (decrease of delta
over r, turn of n in rad) for the polish; caps ``MIDWAY_MAX_EVALUATIONS`` and
``NEWTON_MAX_EVALUATIONS``. **Fallback**: a midway solve that hits its cap keeps its best point;
the polish can only lower delta from there, so delta stays an upper bound of the penetration
depth along a separating-axis estimate and the force stays bounded and repulsive. Such contacts
are counted (``status.NONCONVERGED``) and reported in the monitors.

**Hertz radius.** R* = 1 / sqrt(det(S_A + S_B)), the geometric mean of the principal radii of
relative curvature at the support points (exact for spheres: r_A r_B / (r_A + r_B)). A flat face
has S -> 0, outside Hertz theory; R* is capped at ``HERTZ_RADIUS_CAP`` times the bounding-sphere
value.
"""

import functools
from collections import namedtuple

import warp as wp

from warpdem.shapes.superquadric.surface import make_support_point

MIDWAY_MAX_EVALUATIONS = 30  # gauge-pair evaluations per contact and step
MIDWAY_TOLERANCE = {wp.float32: 1.0e-5, wp.float64: 1.0e-10}  # residual (gauge units) at convergence
NEWTON_MAX_EVALUATIONS = 12  # support-pair evaluations of the normal polish
# converged when the next Newton step would lower delta by < tol[0] x r and turn n by < tol[1] rad
NEWTON_TOLERANCE = {wp.float32: (1.0e-6, 1.0e-3), wp.float64: (1.0e-12, 1.0e-6)}
ACCEPT_NOISE = {wp.float32: 1.0e-6, wp.float64: 1.0e-13}  # delta may rise this much (x r) by round-off
CURVATURE_RADIUS_LIMIT = 1.0e3  # x bounding radius: the Newton matrix treats flatter as this flat
HERTZ_RADIUS_CAP = 10.0  # x the bounding-sphere effective radius
MAX_TURN = 0.5  # rad per Newton step


SuperquadricGeometry = namedtuple(
    "SuperquadricGeometry",
    "tangent_basis body_support midway_point_solve contact_normal_solve pair_midway pair_finish hertz_radius"
    " radius_of_curvature inscribed_gap",
)


@functools.cache
def make_superquadric_geometry(ft, ellipsoids: bool = False):
    """Warp functions for one float type, as a ``SuperquadricGeometry``: the tangent basis, the
    support point with its shape operator, the two solve stages, the pair solve as its two halves
    (``pair_midway``, then ``pair_finish`` from its results) and the Hertz radius (see the module
    docstring). ``ellipsoids``: every superquadric of the scene has
    eps1 = eps2 = 1; the inside-outside function is then a quadratic form and the gauge its
    square root, computed without a logarithm or exponential (the same solve, fewer registers)."""
    vec3 = wp.types.vector(3, ft)
    mat33 = wp.types.matrix((3, 3), ft)
    mat44 = wp.types.matrix((4, 4), ft)
    vec4 = wp.types.vector(4, ft)
    quat = wp.types.quaternion(ft)
    support_point = make_support_point(ft, ellipsoids)
    midway_tolerance = ft(MIDWAY_TOLERANCE[ft])
    tolerance_delta = ft(NEWTON_TOLERANCE[ft][0])
    tol_turn = ft(NEWTON_TOLERANCE[ft][1])
    accept_noise = ft(ACCEPT_NOISE[ft])

    @wp.func
    def sign_of(x: ft):
        if x < ft(0.0):
            return ft(-1.0)
        return ft(1.0)

    @wp.func
    def implicit_derivatives(x: vec3, half_axes: vec3, eps1: ft, eps2: ft, with_hessian: wp.bool):
        # F = G^(q/p) + |z/c|^q with G = |x/a|^p + |y/b|^p (p = 2/eps2, q = 2/eps1), its gradient
        # and Hessian at the body point x. Written in natural logarithms of |x/a|, |y/b|, |z/c| and
        # of the ratios rho_u = |x/a|^p / G, rho_v = 1 - rho_u: four logarithms and a dozen
        # exponentials instead of a dozen pow calls, nothing under- or overflows for p, q <= 20,
        # and every term is bounded for eps <= 1. |x/a| is floored at 1e-30 so that a zero power
        # of zero is 1 (a pole of an ellipsoid), not 0 * -inf.
        a = half_axes[0]
        b = half_axes[1]
        c = half_axes[2]
        if wp.static(ellipsoids):  # F = (x/a)^2 + (y/b)^2 + (z/c)^2
            u = vec3(x[0] / (a * a), x[1] / (b * b), x[2] / (c * c))
            hess_e = mat33(ft(0.0))
            if with_hessian:
                hess_e = mat33(
                    ft(2.0) / (a * a), ft(0.0), ft(0.0),
                    ft(0.0), ft(2.0) / (b * b), ft(0.0),
                    ft(0.0), ft(0.0), ft(2.0) / (c * c),
                )
            return ft(2.0) * u, hess_e, wp.dot(x, u)
        p = ft(2.0) / eps2
        q = ft(2.0) / eps1
        tiny = ft(1.0e-30)
        lu = p * wp.log(wp.max(wp.abs(x[0] / a), tiny))
        lv = p * wp.log(wp.max(wp.abs(x[1] / b), tiny))
        lw = wp.log(wp.max(wp.abs(x[2] / c), tiny))
        lg = wp.max(lu, lv) + wp.log(ft(1.0) + wp.exp(-wp.abs(lu - lv)))  # ln G
        lru = lu - lg
        lrv = lv - lg
        g1 = wp.exp((q - ft(1.0)) / p * lg)
        g2 = wp.exp((q - ft(2.0)) / p * lg)
        sx = sign_of(x[0])
        sy = sign_of(x[1])
        sz = sign_of(x[2])
        e1 = (p - ft(1.0)) / p
        e2 = ft(2.0) - ft(2.0) / p
        e3 = ft(1.0) - ft(2.0) / p
        grad = vec3(
            sx * q * g1 * wp.exp(e1 * lru) / a,
            sy * q * g1 * wp.exp(e1 * lrv) / b,
            sz * q * wp.exp((q - ft(1.0)) * lw) / c,
        )
        hess = mat33(ft(0.0))
        if with_hessian:
            fxx = q * g2 * ((q - p) * wp.exp(e2 * lru) + (p - ft(1.0)) * wp.exp(e3 * lru))
            fyy = q * g2 * ((q - p) * wp.exp(e2 * lrv) + (p - ft(1.0)) * wp.exp(e3 * lrv))
            fxy = sx * sy * q * (q - p) * g2 * wp.exp(e1 * (lru + lrv))
            fzz = q * (q - ft(1.0)) * wp.exp((q - ft(2.0)) * lw)
            hess = mat33(
                fxx / (a * a), fxy / (a * b), ft(0.0),
                fxy / (a * b), fyy / (b * b), ft(0.0),
                ft(0.0), ft(0.0), fzz / (c * c),
            )
        f = wp.exp(q / p * lg) + wp.exp(q * lw)
        return grad, hess, f

    @wp.func
    def tangent_basis(n: vec3):
        t1 = vec3(ft(0.0))
        if wp.abs(n[0]) < ft(0.9):
            t1 = wp.normalize(wp.cross(n, vec3(ft(1.0), ft(0.0), ft(0.0))))
        else:
            t1 = wp.normalize(wp.cross(n, vec3(ft(0.0), ft(1.0), ft(0.0))))
        return t1, wp.cross(n, t1)

    @wp.func
    def body_support(center: vec3, orientation: quat, shape: int, half_axes: vec3, eps1: ft, eps2: ft, radius: ft,
                     n: vec3, t1: vec3, t2: vec3):
        # The body's surface point farthest along the world direction n, and its shape operator in
        # the tangent basis (t1, t2) as (s11, s12, s22) [1/m]. shape < 0: a sphere of this radius.
        if shape < 0:
            inv_r = ft(1.0) / radius
            return center + radius * n, vec3(inv_r, ft(0.0), inv_r)
        m = wp.quat_rotate_inv(orientation, n)
        s = support_point(m, half_axes, eps1, eps2)
        grad, hess, unused_f = implicit_derivatives(s, half_axes, eps1, eps2, True)
        inv_g = ft(1.0) / wp.length(grad)
        b1 = wp.quat_rotate_inv(orientation, t1)
        b2 = wp.quat_rotate_inv(orientation, t2)
        h1 = hess * b1
        h2 = hess * b2
        return center + wp.quat_rotate(orientation, s), vec3(wp.dot(b1, h1) * inv_g, wp.dot(b1, h2) * inv_g,
                                                             wp.dot(b2, h2) * inv_g)

    @wp.func
    def radius_of_curvature(s: vec3, limit: ft):
        # (S + I/limit)^-1 as (c11, c12, c22): the curvature-radius tensor, no flatter than `limit`.
        k = ft(1.0) / limit
        a11 = s[0] + k
        a22 = s[2] + k
        det = a11 * a22 - s[1] * s[1]
        return vec3(a22 / det, -s[1] / det, a11 / det)

    @wp.func
    def evaluate(xa: vec3, qa: quat, shape_a: int, axes_a: vec3, ea1: ft, ea2: ft, ra: ft,
                 xb: vec3, qb: quat, shape_b: int, axes_b: vec3, eb1: ft, eb2: ft, rb: ft, n: vec3):
        t1, t2 = tangent_basis(n)
        pa, sa = body_support(xa, qa, shape_a, axes_a, ea1, ea2, ra, n, t1, t2)
        pb, sb = body_support(xb, qb, shape_b, axes_b, eb1, eb2, rb, -n, t1, t2)
        dd = pa - pb
        return wp.dot(n, dd), wp.dot(t1, dd), wp.dot(t2, dd), sa, sb, t1, t2

    @wp.func
    def contact_normal_solve(xa: vec3, qa: quat, shape_a: int, axes_a: vec3, ea1: ft, ea2: ft, ra: ft,
                             xb: vec3, qb: quat, shape_b: int, axes_b: vec3, eb1: ft, eb2: ft, rb: ft,
                             start: vec3):
        # Minimise delta(n) from the unit direction `start` (the midway-point normal). Returns
        # (n, delta, S_A + S_B as (s11, s12, s22), evaluations). Only steps that lower delta are
        # taken, so the result is never worse than the start.
        scale = wp.min(ra, rb)
        tol_delta = tolerance_delta * scale
        noise = accept_noise * scale
        n = vec3(start)
        evaluations = int(1)
        delta, g1, g2, sa, sb, t1, t2 = evaluate(xa, qa, shape_a, axes_a, ea1, ea2, ra, xb, qb, shape_b, axes_b, eb1,
                                                 eb2, rb, n)
        while evaluations < NEWTON_MAX_EVALUATIONS:
            ca = radius_of_curvature(sa, ft(CURVATURE_RADIUS_LIMIT) * ra)
            cb = radius_of_curvature(sb, ft(CURVATURE_RADIUS_LIMIT) * rb)
            c11 = ca[0] + cb[0]
            c12 = ca[1] + cb[1]
            c22 = ca[2] + cb[2]
            # J = C - shift I, kept positive definite (shift <= half the smaller eigenvalue of C)
            half_trace = ft(0.5) * (c11 + c22)
            lam_min = half_trace - wp.sqrt(wp.max(half_trace * half_trace - (c11 * c22 - c12 * c12), ft(0.0)))
            shift = wp.min(delta, ft(0.5) * lam_min)
            j11 = c11 - shift
            j22 = c22 - shift
            det = j11 * j22 - c12 * c12
            u1 = -(j22 * g1 - c12 * g2) / det
            u2 = -(j11 * g2 - c12 * g1) / det
            # converged: the Newton step would lower delta by less than tol_delta and turn n by
            # less than tol_turn
            decrement = -ft(0.5) * (u1 * g1 + u2 * g2)
            turn = wp.sqrt(u1 * u1 + u2 * u2)
            if decrement <= tol_delta and turn <= tol_turn:
                break
            if turn > ft(MAX_TURN):
                u1 = u1 * (ft(MAX_TURN) / turn)
                u2 = u2 * (ft(MAX_TURN) / turn)
                turn = ft(MAX_TURN)
            # backtrack by halves; no decrease down to a turn below tol_turn means delta is
            # minimal to the angular tolerance (at a kink, where |g| stays finite)
            accepted = int(0)
            while accepted == 0 and evaluations < NEWTON_MAX_EVALUATIONS and turn >= ft(0.1) * tol_turn:
                n_try = wp.normalize(n + u1 * t1 + u2 * t2)
                d_try, h1, h2, sa_t, sb_t, t1_t, t2_t = evaluate(
                    xa, qa, shape_a, axes_a, ea1, ea2, ra, xb, qb, shape_b, axes_b, eb1, eb2, rb, n_try)
                evaluations += 1
                if d_try <= delta + noise:
                    accepted = 1
                    n = n_try
                    delta = d_try
                    g1 = h1
                    g2 = h2
                    sa = sa_t
                    sb = sb_t
                    t1 = t1_t
                    t2 = t2_t
                else:
                    u1 = ft(0.5) * u1
                    u2 = ft(0.5) * u2
                    turn = ft(0.5) * turn
            if accepted == 0:  # minimal to the angular tolerance, or out of evaluations
                break
        return n, delta, sa + sb, evaluations

    @wp.func
    def gauge(x: vec3, center: vec3, orientation: quat, shape: int, half_axes: vec3, eps1: ft, eps2: ft, radius: ft,
              with_hessian: wp.bool):
        # The gauge g = F^(1/q) of the body about its centre (g = 1 on the surface, degree-1
        # homogeneous, convex), with its world gradient and (if asked) Hessian. Spheres: |x - c| / r.
        if shape < 0:
            r = x - center
            dist = wp.length(r)
            u = r / dist
            hess = mat33(ft(0.0))
            if with_hessian:
                hess = (wp.identity(3, ft) - wp.outer(u, u)) / (radius * dist)
            return dist / radius, u / radius, hess
        xb = wp.quat_rotate_inv(orientation, x - center)
        grad_f, hess_f, f = implicit_derivatives(xb, half_axes, eps1, eps2, with_hessian)
        q = ft(2.0) / eps1
        g = ft(0.0)
        if wp.static(ellipsoids):
            q = ft(2.0)
            g = wp.sqrt(f)
        else:
            g = wp.exp(wp.log(f) / q)
        k = g / (q * f)  # dg/dF
        grad_g = k * grad_f
        rot = wp.quat_to_matrix(orientation)
        hess_world = mat33(ft(0.0))
        if with_hessian:
            hess_g = k * hess_f + (ft(1.0) - q) / g * wp.outer(grad_g, grad_g)
            hess_world = rot * hess_g * wp.transpose(rot)
        return g, rot * grad_g, hess_world

    @wp.func
    def midway_point_solve(xa: vec3, qa: quat, shape_a: int, axes_a: vec3, ea1: ft, ea2: ft, ra: ft,
                           xb: vec3, qb: quat, shape_b: int, axes_b: vec3, eb1: ft, eb2: ft, rb: ft,
                           start: vec3, cold: wp.bool):
        # The point x where the bodies, scaled by one factor about their centres, first touch:
        # g_A(x) = g_B(x), grad g_A + lam grad g_B = 0 (Podlozhnyuk et al. 2017), by Newton on these
        # four equations with backtracking on their residual. min_x max(g_A, g_B) is a convex
        # problem, so the point is unique. `start`: warm start (a point), unless cold. Returns
        # (x, the unit normal grad g_A / |grad g_A|, the common gauge value g (< 1: overlapping),
        # evaluations, converged).
        d = xb - xa
        reach = ra + rb
        x = vec3(start)
        if cold:
            # on the centre line g_A = t g_A(d), g_B = (1 - t) g_B(-d): equal at this t
            ga_d, unused_ga1, unused_ga2 = gauge(xb, xa, qa, shape_a, axes_a, ea1, ea2, ra, False)
            gb_d, unused_gb1, unused_gb2 = gauge(xa, xb, qb, shape_b, axes_b, eb1, eb2, rb, False)
            x = xa + (gb_d / (ga_d + gb_d)) * d
        # first without Hessians: a warm start that already meets the tolerance needs none
        ga, dga, hga = gauge(x, xa, qa, shape_a, axes_a, ea1, ea2, ra, False)
        gb, dgb, hgb = gauge(x, xb, qb, shape_b, axes_b, eb1, eb2, rb, False)
        lam = wp.max(-wp.dot(dga, dgb) / wp.dot(dgb, dgb), ft(1.0e-3))
        r1 = dga + lam * dgb
        r2 = ga - gb
        merit = wp.dot(r1, r1) * ra * ra + r2 * r2
        tol = midway_tolerance * midway_tolerance
        if merit > tol:
            ga, dga, hga = gauge(x, xa, qa, shape_a, axes_a, ea1, ea2, ra, True)
            gb, dgb, hgb = gauge(x, xb, qb, shape_b, axes_b, eb1, eb2, rb, True)
        iterations = int(0)
        converged = int(0)
        while iterations < MIDWAY_MAX_EVALUATIONS:
            if merit <= tol:
                converged = 1
                break
            h = hga + lam * hgb
            jac = mat44(
                h[0, 0], h[0, 1], h[0, 2], dgb[0],
                h[1, 0], h[1, 1], h[1, 2], dgb[1],
                h[2, 0], h[2, 1], h[2, 2], dgb[2],
                dga[0] - dgb[0], dga[1] - dgb[1], dga[2] - dgb[2], ft(0.0),
            )
            # a small multiple of the identity on the x block keeps face-face contacts (singular
            # tangential Hessian) solvable: it picks the solution nearest the current point
            reg = ft(1.0e-6) / (ra * ra)
            jac[0, 0] = jac[0, 0] + reg
            jac[1, 1] = jac[1, 1] + reg
            jac[2, 2] = jac[2, 2] + reg
            step = wp.inverse(jac) * vec4(-r1[0], -r1[1], -r1[2], -r2)
            dx = vec3(step[0], step[1], step[2])
            dlam = step[3]
            limit = ft(0.5) * wp.min(ra, rb)
            length = wp.length(dx)
            if length > limit:
                dx = dx * (limit / length)
                dlam = dlam * (limit / length)
            accepted = int(0)
            tries = int(0)
            while accepted == 0 and tries < 10 and iterations < MIDWAY_MAX_EVALUATIONS:
                x_t = x + dx
                if wp.length_sq(x_t - xa) > reach * reach:  # outside any midway point's reach
                    dx = ft(0.5) * dx
                    dlam = ft(0.5) * dlam
                    tries += 1
                    continue
                lam_t = wp.max(lam + dlam, ft(1.0e-3) * lam)
                ga_t, dga_t, hga_t = gauge(x_t, xa, qa, shape_a, axes_a, ea1, ea2, ra, True)
                gb_t, dgb_t, hgb_t = gauge(x_t, xb, qb, shape_b, axes_b, eb1, eb2, rb, True)
                r1_t = dga_t + lam_t * dgb_t
                r2_t = ga_t - gb_t
                merit_t = wp.dot(r1_t, r1_t) * ra * ra + r2_t * r2_t
                iterations += 1
                tries += 1
                if merit_t < merit:
                    accepted = 1
                    x = x_t
                    lam = lam_t
                    ga = ga_t
                    gb = gb_t
                    dga = dga_t
                    dgb = dgb_t
                    hga = hga_t
                    hgb = hgb_t
                    r1 = r1_t
                    r2 = r2_t
                    merit = merit_t
                else:
                    dx = ft(0.5) * dx
                    dlam = ft(0.5) * dlam
            if accepted == 0:
                break
        return x, wp.normalize(dga), ga, iterations, converged != 0

    @wp.func
    def hertz_radius(s_sum: vec3, cap: ft):
        # 1 / sqrt(det(S_A + S_B)), at most `cap` [m]
        det = s_sum[0] * s_sum[2] - s_sum[1] * s_sum[1]
        if det * cap * cap <= ft(1.0):
            return cap
        return ft(1.0) / wp.sqrt(det)

    @wp.func
    def inscribed(shape: int, half_axes: vec3, radius: ft):
        # radius of a ball about the centre inside the body (eps <= 1: the smallest half-axis)
        if shape < 0:
            return radius
        return wp.min(wp.min(half_axes[0], half_axes[1]), half_axes[2])

    @wp.func
    def inscribed_gap(g: ft, converged: wp.bool, shape_a: int, axes_a: vec3, ra: ft, shape_b: int, axes_b: vec3,
                      rb: ft):
        # A lower bound of the distance of bodies apart at their midway point (g >= 1): scaled by g
        # about their centres they touch, and each contains the ball of its smallest half-axis, so
        # they are at least (g - 1)(in_a + in_b) apart; 0 if the midway solve did not converge
        gap = ft(0.0)
        if converged:
            gap = (g - ft(1.0)) * (inscribed(shape_a, axes_a, ra) + inscribed(shape_b, axes_b, rb))
        return gap

    @wp.func
    def pair_midway(xa: vec3, qa: quat, shape_a: int, axes_a: vec3, ea1: ft, ea2: ft, ra: ft,
                    xb: vec3, qb: quat, shape_b: int, axes_b: vec3, eb1: ft, eb2: ft, rb: ft, warm: vec3):
        # Stage 1 of the contact of A and B: (the midway point, its normal, the common gauge
        # value, evaluations, converged). `warm` = 0: cold start; a warm start beyond both bounding
        # spheres cannot be a midway point, so it starts cold too.
        reach = ra + rb
        cold = wp.length_sq(warm) == ft(0.0) or wp.length_sq(warm) > reach * reach
        return midway_point_solve(xa, qa, shape_a, axes_a, ea1, ea2, ra, xb, qb, shape_b, axes_b, eb1, eb2, rb,
                                  xa + warm, cold)

    @wp.func
    def pair_finish(xa: vec3, qa: quat, shape_a: int, axes_a: vec3, ea1: ft, ea2: ft, ra: ft,
                    xb: vec3, qb: quat, shape_b: int, axes_b: vec3, eb1: ft, eb2: ft, rb: ft,
                    x_mid: vec3, n_mid: vec3, g: ft, evals_mid: int, converged: wp.bool):
        # Stage 2 of the contact of A and B, from stage 1's results: apart (g >= 1) or the
        # normal polish. Returns (touching, n from A to B, overlap delta, contact point, S_A + S_B,
        # the midway point relative to x_A (next step's warm start), evaluations, converged).
        warm_next = vec3(ft(0.0))  # an unconverged point is not kept: the next step starts cold
        if converged:
            warm_next = x_mid - xa
        if g >= ft(1.0):  # the bodies must grow to touch: apart (the gap returned as -delta)
            gap = inscribed_gap(g, converged, shape_a, axes_a, ra, shape_b, axes_b, rb)
            return False, n_mid, -gap, x_mid, vec3(ft(0.0)), warm_next, evals_mid, converged
        n, delta, s_sum, evals_polish = contact_normal_solve(
            xa, qa, shape_a, axes_a, ea1, ea2, ra, xb, qb, shape_b, axes_b, eb1, eb2, rb, n_mid)
        return delta > ft(0.0), n, delta, x_mid, s_sum, warm_next, evals_mid + evals_polish, converged

    return SuperquadricGeometry(tangent_basis, body_support, midway_point_solve, contact_normal_solve, pair_midway,
                                pair_finish, hertz_radius, radius_of_curvature, inscribed_gap)


__all__ = ["make_superquadric_geometry", "NEWTON_MAX_EVALUATIONS", "NEWTON_TOLERANCE", "HERTZ_RADIUS_CAP"]
