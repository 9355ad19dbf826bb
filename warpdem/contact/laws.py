"""Contact laws as Warp functions, built per scene (law, rolling model, clipping, precision).

Conventions for one contact seen from body i (the other body is a particle j or a wall):

- ``n``: unit normal from i towards the other body; ``delta`` > 0: overlap [m].
- ``v_rel``: velocity of i's contact point relative to the other body's [m/s], so
  ``dot(v_rel, n) > 0`` means approaching.
- ``spring``: the tangential spring, i.e. the cumulative tangential displacement [m] of the
  contact, kept between steps and across neighbour-list rebuilds, rotated into the current tangent
  plane every step. Seen from j it is exactly ``-spring``.
- Returned forces and torques act on i.

The normal law and the tangential and rolling sub-laws are separate functions combined by
:func:`make_contact_law`; a scene that uses none of a feature compiles none of its code.
"""


import functools
from dataclasses import dataclass

import warp as wp

from warpdem.constants import (PAIR_DAMPING, PAIR_FRICTION, PAIR_PARAM_COUNT, PAIR_ROLLING_FRICTION,
                               PAIR_STIFFNESS_NORMAL, PAIR_STIFFNESS_TANGENTIAL)

# the share of the one-step stopping torque a rolling contact may apply at low speed: 1 / the
# densest coordination (12), so that all of a grain's contacts together cannot reverse its rotation
# (with the full torque on each contact a dense packing chatters: docs/physics.md, rolling resistance)
ROLLING_STOP_SHARE = 1.0 / 12.0


@dataclass(frozen=True)
class KernelConfig:
    """What a scene's contact kernels are specialised on (the cache key of every factory)."""

    float_type: type  # wp.float32 or wp.float64
    law: str  # "hertz_mindlin" or "linear"
    rolling: str  # "none" or "constant_torque"
    clip_normal_force: bool
    friction: bool  # False when no material pair has friction: no tangential history at all
    periodic: tuple  # (bool, bool, bool)
    local_damping: bool = False  # Cundall local damping compiled in
    superquadrics: bool = False  # superquadric particles present: orientation, angular momentum, narrow phase
    ellipsoids_only: bool = False  # every superquadric is an ellipsoid (eps1 = eps2 = 1): closed-form geometry
    wall_loads: bool = False  # a specimen box: the step sums its walls' loads for the wall servo
    deforming_cell: bool = False  # a deformable periodic cell: lengths and strain rates read from a device array
    external_force: bool = False  # a per-particle force held between coupling steps (the fluid's), scene order
    meshes: bool = False  # triangle-mesh walls: per-particle candidate triangles and mesh contact slots
    moving_meshes: bool = False  # some mesh moves: particles are taken into each mesh's frame at the step time
    one_particle_material: bool = False  # every particle has the same material (walls may differ)
    fixed_particles: bool = False  # some particle material is fixed: its particles are not integrated
    ghosts: bool = False  # the last particles are ghosts: read-only copies, not integrated (warpdem.parallel)


def hertz_elastic(ft, params_t):
    """Hertz-Mindlin (warpdem.contact.law.hertz_mindlin): F = 4/3 E* sqrt(R* delta) delta,
    k_n = 2 E* sqrt(R* delta), k_t = 8 G* sqrt(R* delta)."""

    @wp.func
    def elastic(delta: ft, r_eff: ft, p: params_t):
        root = wp.sqrt(r_eff * delta)
        e_star = p[PAIR_STIFFNESS_NORMAL]
        return (
            ft(4.0 / 3.0) * e_star * root * delta,
            ft(2.0) * e_star * root,
            ft(8.0) * p[PAIR_STIFFNESS_TANGENTIAL] * root,
        )

    return elastic


def linear_elastic(ft, params_t):
    """Linear spring (warpdem.contact.law.linear): F = k_n delta, k_n, k_t."""

    @wp.func
    def elastic(delta: ft, r_eff: ft, p: params_t):
        kn = p[PAIR_STIFFNESS_NORMAL]
        return kn * delta, kn, p[PAIR_STIFFNESS_TANGENTIAL]

    return elastic


# each law's elastic force as a Warp function, by the name of its host module in contact/law/
ELASTIC = {"hertz_mindlin": hertz_elastic, "linear": linear_elastic}


def make_contact_law(cfg: KernelConfig):
    """Build ``contact(n, delta, r_eff, m_eff, i_eff, v_rel, w_rel, spring, params, dt)``.

    Returns ``(fn, f_t, t_roll, spring_new)``: normal force magnitude fn >= 0 (if clipped) [N] acting
    along -n on i, tangential force on i [N], rolling torque on i [N m], updated spring [m].
    """
    ft = cfg.float_type
    vec3 = wp.types.vector(3, ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    constant_torque = cfg.rolling == "constant_torque"
    stiffnesses = ELASTIC[cfg.law](ft, params_t)  # (elastic normal force, normal stiffness, tangential stiffness)

    @wp.func
    def tangential(n: vec3, v_t: vec3, spring: vec3, kt: ft, ct: ft, fn: ft, mu: ft, dt: ft):
        # Rotate the old spring into the current tangent plane, keeping its length.
        old_len2 = wp.dot(spring, spring)
        s = spring - wp.dot(spring, n) * n
        new_len2 = wp.dot(s, s)
        if new_len2 > ft(0.0):
            s = s * wp.sqrt(old_len2 / new_len2)
        s = s + v_t * dt
        f_t = -kt * s - ct * v_t
        f_len = wp.length(f_t)
        cap = mu * fn
        if f_len > cap:
            # Coulomb slip: scale the force to the cone and the spring to match it.
            if f_len > ft(0.0):
                f_t = f_t * (cap / f_len)
            if kt > ft(0.0):
                s = -(f_t + ct * v_t) / kt
        return f_t, s

    @wp.func
    def rolling_torque(w_rel: vec3, fn: ft, r_eff: ft, i_eff: ft, mu_r: ft, dt: ft):
        # Constant directional torque mu_r R* Fn against the relative rotation, limited to the
        # ROLLING_STOP_SHARE of the torque that would stop the relative rotation within one step:
        # DENSE_COORDINATION contacts together can at most stop a grain's rotation, never reverse
        # it (no chatter at rest, also in a dense packing).
        w_len = wp.length(w_rel)
        if w_len <= ft(0.0):
            return vec3(ft(0.0))
        magnitude = wp.min(mu_r * r_eff * fn, ft(ROLLING_STOP_SHARE) * i_eff * w_len / dt)
        return -(magnitude / w_len) * w_rel

    @wp.func
    def contact(
        n: vec3, delta: ft, r_eff: ft, m_eff: ft, i_eff: ft, v_rel: vec3, w_rel: vec3, spring: vec3, p: params_t, dt: ft
    ):
        f_el, kn, kt = stiffnesses(delta, r_eff, p)
        damping = p[PAIR_DAMPING]
        v_n = wp.dot(v_rel, n)
        fn = f_el + damping * wp.sqrt(kn * m_eff) * v_n
        if wp.static(cfg.clip_normal_force):
            fn = wp.max(fn, ft(0.0))
        f_t = vec3(ft(0.0))
        s = spring
        if wp.static(cfg.friction):
            v_t = v_rel - v_n * n
            f_t, s = tangential(n, v_t, spring, kt, damping * wp.sqrt(kt * m_eff), fn, p[PAIR_FRICTION], dt)
        t_roll = vec3(ft(0.0))
        if wp.static(constant_torque):
            t_roll = rolling_torque(w_rel, wp.max(fn, ft(0.0)), r_eff, i_eff, p[PAIR_ROLLING_FRICTION], dt)
        return fn, f_t, t_roll, s

    return contact


def make_minimum_image(ft, periodic):
    """Build ``minimum_image(d, box_length)``: the shortest periodic image of a separation [m]."""
    vec3 = wp.types.vector(3, ft)
    px, py, pz = periodic

    @wp.func
    def minimum_image(d: vec3, box_length: vec3):
        r = d
        if wp.static(px):
            r[0] = r[0] - box_length[0] * wp.round(r[0] / box_length[0])
        if wp.static(py):
            r[1] = r[1] - box_length[1] * wp.round(r[1] / box_length[1])
        if wp.static(pz):
            r[2] = r[2] - box_length[2] * wp.round(r[2] / box_length[2])
        return r

    return minimum_image


@functools.cache
def make_moved_past_skin(ft, periodic, deforming: bool):
    """Build ``moved_past_skin(x, reference, lo, box_now, reference_box, reach, half_skin_squared)``:
    whether a particle at ``x`` [m] moved so far from where the last rebuild saw it
    (``reference``) that the neighbour list must be rebuilt. In a fixed box: more than skin / 2.
    In a deforming periodic cell (lengths ``box_now``, and ``reference_box`` at the last rebuild)
    the list stays valid under the homogeneous part of the motion up to the strain's change of
    the pair distances (<= strain * ``reach``, the interaction range); the rest is the particle's
    own, so: own displacement + strain * reach > skin / 2."""
    vec3 = wp.types.vector(3, ft)
    minimum_image = make_minimum_image(ft, periodic)

    @wp.func
    def moved_past_skin(x: vec3, reference: vec3, lo: vec3, box_now: vec3, reference_box: vec3, reach: ft,
                        half_skin_squared: ft):
        if wp.static(not deforming):
            moved = minimum_image(x - reference, box_now)
            return wp.dot(moved, moved) > half_skin_squared
        scale = wp.cw_div(box_now, reference_box)
        own = minimum_image(x - lo - wp.cw_mul(reference - lo, scale), box_now)
        strain = wp.max(wp.max(wp.abs(scale[0] - ft(1.0)), wp.abs(scale[1] - ft(1.0))), wp.abs(scale[2] - ft(1.0)))
        return wp.length(own) + strain * reach > wp.sqrt(half_skin_squared)

    return moved_past_skin
