"""Contact forces and rotation of superquadric particles (Warp functions for the step kernels).

A pair is always computed in a canonical order, A = the particle with the lower id, so that any
evaluation of one contact (the step's pair pass, or a report from either row of the neighbour
list) does exactly the same operations and the forces are equal and opposite to the last bit, as
for spheres. Both rows hold the same warm start (the midway point relative to x_A) and the spring
as seen from their own particle (-spring from B).

Rotation: the integrator's variable is the space-frame angular momentum L. A step kicks it,
L_{n+1/2} = L_{n-1/2} + dt T_n, then rotates the body freely for dt with the DLM splitting of
:mod:`warpdem.shapes.rotation` (body-frame momentum R^T L, gyroscopic term included), which keeps
L, so a torque-free body conserves L exactly and its energy to O(dt^2) without drift. The stored
angular velocity is w = R I^-1 R^T L at the new orientation.
"""

import functools
from collections import namedtuple

import warp as wp

from warpdem.constants import PAIR_PARAM_COUNT, SPHERE_INERTIA_FACTOR, SPHERE_VOLUME_FACTOR
from warpdem.contact.laws import KernelConfig, make_contact_law
from warpdem.shapes.rotation import make_free_rotation
from warpdem.shapes.superquadric.contact import HERTZ_RADIUS_CAP, make_superquadric_geometry

SuperquadricForces = namedtuple(
    "SuperquadricForces", "mass_and_inertia wall_contact rotate support_contact pair_midway pair_finish")


@functools.cache
def make_superquadric_forces(cfg: KernelConfig):
    """The Warp functions of superquadric bodies for one configuration, as ``SuperquadricForces``
    (a pair's contact is pair_midway then pair_finish: a GPU pass may run the two as separate
    kernels)."""
    ft = cfg.float_type
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    geometry = make_superquadric_geometry(ft, cfg.ellipsoids_only)
    body_support = geometry.body_support
    hertz_radius = geometry.hertz_radius
    contact = make_contact_law(cfg)
    free_rotation = make_free_rotation(ft)

    @wp.func
    def mass_and_inertia(shape: int, radius: ft, density: ft, shape_volume: wp.array(dtype=ft),
                         shape_inertia: wp.array(dtype=vec3)):
        # (mass [kg], principal moments [kg m^2]); shape < 0: a sphere
        if shape < 0:
            m = density * ft(SPHERE_VOLUME_FACTOR) * radius * radius * radius
            return m, vec3(ft(SPHERE_INERTIA_FACTOR) * m * radius * radius)
        return density * shape_volume[shape], density * shape_inertia[shape]

    @wp.func
    def smallest(v: vec3):
        return wp.min(wp.min(v[0], v[1]), v[2])

    @wp.func
    def canonical_pair(
        d: vec3, swap: wp.bool, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft,
        qj: quat, shape_j: int, axes_j: vec3, exps_j: vec3, rj: ft,
    ):
        # The pair as (A, B): B's centre relative to A's, then A's and B's orientation, shape,
        # half-axes, exponents and bounding radius; A = j if swap, else i.
        if swap:
            return -d, qj, qi, shape_j, shape_i, axes_j, axes_i, exps_j, exps_i, rj, ri
        return d, qi, qj, shape_i, shape_j, axes_i, axes_j, exps_i, exps_j, ri, rj

    @wp.func
    def pair_midway(
        d: vec3, id_i: int, id_j: int, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft,
        qj: quat, shape_j: int, axes_j: vec3, exps_j: vec3, rj: ft, warm: vec3,
    ):
        # Stage 1 of a pair's contact, in the canonical order: (midway point relative to A, normal
        # from A, gauge value, evaluations, converged).
        d_ab, qa, qb, shape_a, shape_b, axes_a, axes_b, ea, eb, ra, rb = canonical_pair(
            d, id_j < id_i, qi, shape_i, axes_i, exps_i, ri, qj, shape_j, axes_j, exps_j, rj)
        return geometry.pair_midway(vec3(ft(0.0)), qa, shape_a, axes_a, ea[0], ea[1], ra, d_ab, qb, shape_b, axes_b,
                                    eb[0], eb[1], rb, warm)

    @wp.func
    def pair_finish(
        d: vec3, id_i: int, id_j: int,
        qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft, inertia_i: vec3, vi: vec3, wi: vec3,
        qj: quat, shape_j: int, axes_j: vec3, exps_j: vec3, rj: ft, mj: ft, inertia_j: vec3, vj: vec3, wj: vec3,
        spring: vec3, p: params_t, dt: ft, x_mid: vec3, n_mid: vec3, g: ft, evals_mid: int, converged: wp.bool,
    ):
        # Stage 2 of a pair's contact from stage 1's results: the normal polish and the law.
        # d = x_j - x_i (minimum image). Returns (touching, normal from i to j, overlap, normal
        # force magnitude, force on i, torque on i, torque on j, i's new spring, new warm start,
        # lever arm of i [m], solver evaluations, converged).
        swap = id_j < id_i
        d_ab, qa, qb, shape_a, shape_b, axes_a, axes_b, ea, eb, ra, rb = canonical_pair(
            d, swap, qi, shape_i, axes_i, exps_i, ri, qj, shape_j, axes_j, exps_j, rj)
        s_a = spring
        if swap:
            s_a = -spring
        touching, n, delta, point, s_sum, warm_new, evaluations, converged_out = geometry.pair_finish(
            vec3(ft(0.0)), qa, shape_a, axes_a, ea[0], ea[1], ra, d_ab, qb, shape_b, axes_b, eb[0], eb[1], rb,
            x_mid, n_mid, g, evals_mid, converged)
        zero = vec3(ft(0.0))
        if not touching:  # delta <= 0: minus a lower bound of the distance
            return False, zero, delta, ft(0.0), zero, zero, zero, spring, warm_new, zero, evaluations, converged_out
        # the contact law, seen from A
        va = vi
        vb = vj
        wa = wi
        wb = wj
        if swap:
            va = vj
            vb = vi
            wa = wj
            wb = wi
        lever_a = point
        lever_b = point - d_ab
        v_rel = (va + wp.cross(wa, lever_a)) - (vb + wp.cross(wb, lever_b))
        r_eff = hertz_radius(s_sum, ft(HERTZ_RADIUS_CAP) * ra * rb / (ra + rb))
        ia = smallest(inertia_i)
        ib = smallest(inertia_j)
        fn, f_t, t_roll, s_new = contact(n, delta, r_eff, mi * mj / (mi + mj), ia * ib / (ia + ib), v_rel, wa - wb,
                                         s_a, p, dt)
        force_a = f_t - fn * n
        torque_a = wp.cross(lever_a, force_a) + t_roll
        torque_b = wp.cross(lever_b, -force_a) - t_roll
        if swap:
            return (True, -n, delta, fn, -force_a, torque_b, torque_a, -s_new, warm_new, lever_b, evaluations,
                    converged_out)
        return True, n, delta, fn, force_a, torque_a, torque_b, s_new, warm_new, lever_a, evaluations, converged_out

    @wp.func
    def support_contact(
        xi: vec3, n: vec3, delta: ft, deepest: vec3, s_body: vec3, ri: ft, mi: ft, inertia_i: vec3, vi: vec3,
        wi: vec3, wall_velocity: vec3, spring: vec3, p: params_t, dt: ft,
    ):
        # The law for a superquadric touching a rigid surface with overlap delta > 0 along n (from
        # the particle to the surface) at its support point ``deepest`` (shape operator s_body).
        # Returns (normal force magnitude, force, torque, new spring, lever arm [m]).
        lever = deepest - (ft(0.5) * delta) * n - xi
        v_rel = vi + wp.cross(wi, lever) - wall_velocity
        r_eff = hertz_radius(s_body, ft(HERTZ_RADIUS_CAP) * ri)
        fn, f_t, t_roll, s_new = contact(n, delta, r_eff, mi, smallest(inertia_i), v_rel, wi, spring, p, dt)
        force = f_t - fn * n
        return fn, force, wp.cross(lever, force) + t_roll, s_new, lever

    @wp.func
    def wall_contact(
        xi: vec3, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft, inertia_i: vec3, vi: vec3,
        wi: vec3, plane_point: vec3, normal: vec3, wall_velocity: vec3, spring: vec3, p: params_t, dt: ft,
    ):
        # A superquadric and a plane, exact through the support point. Returns (touching, normal
        # from the particle to the wall, overlap, normal force magnitude, force, torque, new
        # spring, lever arm [m]).
        n = -normal
        t1, t2 = geometry.tangent_basis(n)
        deepest, s_body = body_support(xi, qi, shape_i, axes_i, exps_i[0], exps_i[1], ri, n, t1, t2)
        delta = -wp.dot(deepest - plane_point, normal)
        zero = vec3(ft(0.0))
        if delta <= ft(0.0):
            return False, n, ft(0.0), ft(0.0), zero, zero, spring, zero
        fn, force, torque, s_new, lever = support_contact(xi, n, delta, deepest, s_body, ri, mi, inertia_i, vi, wi,
                                                          wall_velocity, spring, p, dt)
        return True, n, delta, fn, force, torque, s_new, lever

    @wp.func
    def rotate(q: quat, angular_momentum: vec3, inertia: vec3, dt: ft):
        # One step of free rotation with L already kicked: returns (orientation, angular velocity).
        q_new, pi_new = free_rotation(q, wp.quat_rotate_inv(q, angular_momentum), inertia, dt)
        return q_new, wp.quat_rotate(q_new, wp.cw_div(pi_new, inertia))

    return SuperquadricForces(mass_and_inertia, wall_contact, rotate, support_contact, pair_midway, pair_finish)


__all__ = ["SuperquadricForces", "make_superquadric_forces"]
