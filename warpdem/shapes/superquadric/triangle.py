"""Superquadric-triangle contact geometry (Warp functions): which face, edge or corner of a triangle
a convex superquadric touches, and the overlap along the direction that separates them fastest.

For a convex body S (centre x, support function h(m) = max over y in S of m.(y - x)) and a
triangle T, the overlap along a unit direction m (from the body towards the triangle) is

    delta(m) = h(m) - min over y in T of m.(y - x) = max over corners v of delta_v(m),
    delta_v(m) = h(m) - m.(v - x),

and the penetration depth is min over m of delta(m) (separating axis theorem). At the minimiser
one, two or three corners are active:

- face: m is the triangle's normal (towards it); exact when the body's support point p(m)
  projects into the triangle: the plane contact of the triangle's plane, the same arithmetic as
  ``superquadric_forces.wall_contact``, so a flat mesh is its plane;
- edge (a, b): the minimum of delta_a over the directions perpendicular to the edge (Newton in
  the angle); valid when p projects onto the edge between a and b;
- corner v: the minimum of delta_v over all directions (Newton on the sphere): the depth of the
  point v inside S; valid when no other corner lies deeper along m.

An active-set loop starts at the face and moves to the feature each check points to (at most
three solves). Newton uses the support point's radius-of-curvature tensor C: on the tangent plane
delta_v has gradient (p - v) and Hessian C - delta I, as in the pair solver's normal polish
(``superquadric_contact``), whose tolerances and caps it shares. Only steps that lower delta are
taken.
"""

import functools

import warp as wp

from warpdem.shapes.superquadric.contact import (ACCEPT_NOISE, CURVATURE_RADIUS_LIMIT, MAX_TURN, NEWTON_MAX_EVALUATIONS,
                                                 NEWTON_TOLERANCE, make_superquadric_geometry)
from warpdem.walls.mesh.geometry import EDGE_AB, EDGE_BC, EDGE_CA, FACE, VERTEX_A, VERTEX_B, make_mesh_contact

NO_FEATURE = -1


@functools.cache
def make_superquadric_triangle(ft):
    """``triangle_contact(x, q, shape, axes, exps, r, a, b, c)`` for float type ``ft``: returns
    (touching, m (unit, from the body to the triangle), overlap [m], support point p, its shape
    operator (s11, s12, s22) [1/m], the contact point on the triangle, evaluations)."""
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)
    geometry = make_superquadric_geometry(ft)
    tangent_basis, body_support = geometry.tangent_basis, geometry.body_support
    radius_of_curvature = geometry.radius_of_curvature
    closest_point_on_triangle, unused_distance, unused_keep = make_mesh_contact(ft)
    tol_delta = ft(NEWTON_TOLERANCE[ft][0])
    tol_turn = ft(NEWTON_TOLERANCE[ft][1])
    noise = ft(ACCEPT_NOISE[ft])

    @wp.func
    def corner(k: int, a: vec3, b: vec3, c: vec3):
        if k == 0:
            return a
        if k == 1:
            return b
        return c

    @wp.func
    def support(x: vec3, q: quat, shape: int, axes: vec3, exps: vec3, r: ft, m: vec3):
        t1, t2 = tangent_basis(m)
        p, s = body_support(x, q, shape, axes, exps[0], exps[1], r, m, t1, t2)
        return p, s, t1, t2

    @wp.func
    def point_solve(x: vec3, q: quat, shape: int, axes: vec3, exps: vec3, r: ft, v: vec3, start: vec3):
        # min over unit m of delta_v(m) = m.(p(m) - v): (m, delta, p, shape operator, evaluations)
        m = vec3(start)
        p, s, t1, t2 = support(x, q, shape, axes, exps, r, m)
        delta = wp.dot(m, p - v)
        evaluations = int(1)
        while evaluations < NEWTON_MAX_EVALUATIONS:
            g1 = wp.dot(t1, p - v)
            g2 = wp.dot(t2, p - v)
            cc = radius_of_curvature(s, ft(CURVATURE_RADIUS_LIMIT) * r)
            half_trace = ft(0.5) * (cc[0] + cc[2])
            lam_min = half_trace - wp.sqrt(wp.max(half_trace * half_trace - (cc[0] * cc[2] - cc[1] * cc[1]), ft(0.0)))
            shift = wp.min(delta, ft(0.5) * lam_min)
            j11 = cc[0] - shift
            j22 = cc[2] - shift
            det = j11 * j22 - cc[1] * cc[1]
            u1 = -(j22 * g1 - cc[1] * g2) / det
            u2 = -(j11 * g2 - cc[1] * g1) / det
            decrement = -ft(0.5) * (u1 * g1 + u2 * g2)
            turn = wp.sqrt(u1 * u1 + u2 * u2)
            if decrement <= tol_delta * r and turn <= tol_turn:
                break
            if turn > ft(MAX_TURN):
                u1 = u1 * (ft(MAX_TURN) / turn)
                u2 = u2 * (ft(MAX_TURN) / turn)
                turn = ft(MAX_TURN)
            accepted = int(0)
            while accepted == 0 and evaluations < NEWTON_MAX_EVALUATIONS and turn >= ft(0.1) * tol_turn:
                m_try = wp.normalize(m + u1 * t1 + u2 * t2)
                p_try, s_try, t1_try, t2_try = support(x, q, shape, axes, exps, r, m_try)
                d_try = wp.dot(m_try, p_try - v)
                evaluations += 1
                if d_try <= delta + noise * r:
                    accepted = 1
                    m = m_try
                    p = p_try
                    s = s_try
                    t1 = t1_try
                    t2 = t2_try
                    delta = d_try
                else:
                    u1 = ft(0.5) * u1
                    u2 = ft(0.5) * u2
                    turn = ft(0.5) * turn
            if accepted == 0:
                break
        return m, delta, p, s, evaluations

    @wp.func
    def line_solve(x: vec3, q: quat, shape: int, axes: vec3, exps: vec3, r: ft, a: vec3, u: vec3, start: vec3):
        # min over unit m perpendicular to the unit edge direction u of m.(p(m) - a), by Newton in
        # the angle phi of m = cos(phi) w1 + sin(phi) w2: (m, delta, p, shape operator, evaluations)
        w1 = wp.normalize(start - wp.dot(start, u) * u)
        w2 = wp.cross(u, w1)
        phi = ft(0.0)
        m = w1
        p, s, t1, t2 = support(x, q, shape, axes, exps, r, m)
        delta = wp.dot(m, p - a)
        evaluations = int(1)
        while evaluations < NEWTON_MAX_EVALUATIONS:
            dm = -wp.sin(phi) * w1 + wp.cos(phi) * w2
            slope = wp.dot(dm, p - a)
            cc = radius_of_curvature(s, ft(CURVATURE_RADIUS_LIMIT) * r)
            d1 = wp.dot(dm, t1)
            d2 = wp.dot(dm, t2)
            bend = cc[0] * d1 * d1 + ft(2.0) * cc[1] * d1 * d2 + cc[2] * d2 * d2
            curvature = wp.max(bend - delta, ft(0.5) * bend)
            step = -slope / curvature
            if wp.abs(step) <= tol_turn and ft(0.5) * wp.abs(step * slope) <= tol_delta * r:
                break
            step = wp.clamp(step, -ft(MAX_TURN), ft(MAX_TURN))
            accepted = int(0)
            while accepted == 0 and evaluations < NEWTON_MAX_EVALUATIONS and wp.abs(step) >= ft(0.1) * tol_turn:
                m_try = wp.cos(phi + step) * w1 + wp.sin(phi + step) * w2
                p_try, s_try, t1_try, t2_try = support(x, q, shape, axes, exps, r, m_try)
                d_try = wp.dot(m_try, p_try - a)
                evaluations += 1
                if d_try <= delta + noise * r:
                    accepted = 1
                    phi = phi + step
                    m = m_try
                    p = p_try
                    s = s_try
                    t1 = t1_try
                    t2 = t2_try
                    delta = d_try
                else:
                    step = ft(0.5) * step
            if accepted == 0:
                break
        return m, delta, p, s, evaluations

    @wp.func
    def triangle_contact(x: vec3, q: quat, shape: int, axes: vec3, exps: vec3, r: ft, a: vec3, b: vec3, c: vec3):
        # the face first: the plane contact of the triangle's plane, the body on the side of its centre
        face_normal = wp.normalize(wp.cross(b - a, c - a))
        if wp.dot(x - a, face_normal) < ft(0.0):
            face_normal = -face_normal
        m = -face_normal
        p, s, t1, t2 = support(x, q, shape, axes, exps, r, m)
        delta = -wp.dot(p - a, face_normal)
        evaluations = int(1)
        if delta <= ft(0.0):  # not even the plane is reached
            return False, m, delta, p, s, a, evaluations
        point, feature = closest_point_on_triangle(p, a, b, c)
        if feature == FACE:
            return True, m, delta, p, s, point, evaluations
        # an edge (first, second) or a corner (first; second = NO_FEATURE)
        first = int(0)
        second = int(NO_FEATURE)
        if feature == EDGE_AB:
            second = 1
        elif feature == EDGE_BC:
            first = 1
            second = 2
        elif feature == EDGE_CA:
            first = 2
        elif feature == VERTEX_B:
            first = 1
        elif feature != VERTEX_A:
            first = 2
        passes = int(0)
        done = int(0)
        while done == 0 and passes < 3:
            passes += 1
            v = corner(first, a, b, c)
            if second != NO_FEATURE:
                w = corner(second, a, b, c)
                length = wp.length(w - v)
                u = (w - v) / length
                m, delta, p, s, count = line_solve(x, q, shape, axes, exps, r, v, u, m)
                evaluations += count
                along = wp.dot(p - v, u)
                point = v + wp.clamp(along, ft(0.0), length) * u
                if along < ft(0.0):
                    second = NO_FEATURE
                elif along > length:
                    first = second
                    second = NO_FEATURE
                else:
                    done = 1
            else:
                m, delta, p, s, count = point_solve(x, q, shape, axes, exps, r, v, m)
                evaluations += count
                point = v
                # a deeper corner along m: the edge towards the deepest one is active
                deepest = int(NO_FEATURE)
                lowest = ft(0.0)
                for k in range(3):
                    if k != first:
                        below = wp.dot(m, corner(k, a, b, c) - v)
                        if below < lowest:
                            lowest = below
                            deepest = k
                if deepest == NO_FEATURE:
                    done = 1
                else:
                    second = deepest
        return delta > ft(0.0), m, delta, p, s, point, evaluations

    return triangle_contact
