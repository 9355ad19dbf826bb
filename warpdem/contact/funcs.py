"""The per-contact Warp functions of one scene configuration, shared by the kernels of
:mod:`warpdem.step_kernels` (the step, the superquadric pair pass and the report kernel).

Sphere-sphere and sphere-wall contacts through the scene's law (:mod:`warpdem.laws`), a list
entry whose bounding spheres overlap (sphere or superquadric pair), a particle near a wall or a
mesh candidate triangle, the specimen walls' fixed-point loads, and the small pieces of state
the kernels share (wall positions at a time, the periodic cell, affine velocities, wrapping,
Cundall damping). Conventions: :mod:`warpdem.laws`.
"""

import functools
from collections import namedtuple

import warp as wp

from warpdem.constants import PAIR_DAMPING, PAIR_PARAM_COUNT, SPHERE_INERTIA_FACTOR, SPHERE_VOLUME_FACTOR
from warpdem.contact.law import law_of
from warpdem.contact.laws import KernelConfig, make_contact_law
from warpdem.shapes.superquadric.forces import make_superquadric_forces
from warpdem.walls.mesh.kernels import make_mesh_contacts

ContactFuncs = namedtuple("ContactFuncs", "sphere_mass pair_contact wall_contact shape_of wall_state cell_now add_affine wrap_periodic local_damping superquadric_body superquadric_pair superquadric_midway superquadric_finish particle_pair contact_stiffness_damping add_wall_load particle_wall wall_touch mesh_candidate_contact")


@functools.cache
def make_contact_funcs(cfg: KernelConfig) -> ContactFuncs:
    """The shared Warp functions for one scene configuration (see the module docstring)."""
    ft = cfg.float_type
    vec3 = wp.types.vector(3, ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    quat = wp.types.quaternion(ft)
    servo_factor = law_of(cfg.law).servo_stiffness_factor  # dF/d delta = factor x F / delta
    contact = make_contact_law(cfg)
    px, py, pz = cfg.periodic
    sq = cfg.superquadrics
    sq_forces = make_superquadric_forces(cfg)
    mass_and_inertia, sq_wall_contact, sq_support_contact = (sq_forces.mass_and_inertia, sq_forces.wall_contact,
                                                             sq_forces.support_contact)
    mesh_touch, sq_mesh_touch, match_slot, clear_slots, mesh_travel_exceeds = make_mesh_contacts(ft, cfg.moving_meshes)

    @wp.func
    def sphere_mass(r: ft, density: ft):
        return density * ft(SPHERE_VOLUME_FACTOR) * r * r * r

    @wp.func
    def pair_contact(
        d: vec3, dist2: ft, ri: ft, rj: ft, mi: ft, mj: ft, vi: vec3, vj: vec3, wi: vec3, wj: vec3,
        spring: vec3, p: params_t, dt: ft,
    ):
        # Two touching spheres; d = x_j - x_i (minimum image). Returns the normal, the overlap,
        # the normal force magnitude, the force and torque on i, and the new spring.
        dist = wp.sqrt(dist2)
        n = d / dist
        rsum = ri + rj
        delta = rsum - dist
        lever_i = (ri - ft(0.5) * delta) * n
        lever_j = -((rj - ft(0.5) * delta) * n)
        v_rel = (vi + wp.cross(wi, lever_i)) - (vj + wp.cross(wj, lever_j))
        m_eff = mi * mj / (mi + mj)
        ii = ft(SPHERE_INERTIA_FACTOR) * mi * ri * ri
        ij = ft(SPHERE_INERTIA_FACTOR) * mj * rj * rj
        fn, f_t, t_roll, s = contact(
            n, delta, ri * rj / rsum, m_eff, ii * ij / (ii + ij), v_rel, wi - wj, spring, p, dt
        )
        return n, delta, fn, f_t - fn * n, wp.cross(lever_i, f_t) + t_roll, s, lever_i

    @wp.func
    def wall_contact(
        signed_distance: ft, normal: vec3, wall_velocity: vec3, ri: ft, mi: ft, vi: vec3, wi: vec3,
        spring: vec3, p: params_t, dt: ft,
    ):
        # A sphere touching a plane (normal points to the particle side).
        n = -normal
        delta = ri - signed_distance
        lever = (ri - ft(0.5) * delta) * n
        v_rel = vi + wp.cross(wi, lever) - wall_velocity
        ii = ft(SPHERE_INERTIA_FACTOR) * mi * ri * ri
        fn, f_t, t_roll, s = contact(n, delta, ri, mi, ii, v_rel, wi, spring, p, dt)
        return n, delta, fn, f_t - fn * n, wp.cross(lever, f_t) + t_roll, s, lever

    @wp.func
    def shape_of(shape: int, table: wp.array(dtype=vec3)):
        if shape < 0:
            return vec3(ft(0.0))
        return table[shape]

    @wp.func
    def wall_state(t: ft, w: int, wall_origin: wp.array(dtype=vec3), wall_velocity: wp.array(dtype=vec3)):
        return wall_origin[w] + t * wall_velocity[w]

    @wp.func
    def cell_now(box_length: vec3, cell: wp.array(dtype=vec3)):
        # (periodic lengths [m], strain rates dL/dt / L [1/s]) this step: the launch constant and
        # no rate, or a deforming cell's device values
        if wp.static(cfg.deforming_cell):
            return cell[0], cell[1]
        return box_length, vec3(ft(0.0))

    @wp.func
    def add_affine(v: vec3, rate: vec3, offset: vec3):
        # in a deforming cell velocities are relative to the affine field rate * (x - lo): add the
        # field's velocity at ``offset`` (a partner's image at d from i moves with it by rate * d;
        # a particle drifts by rate * (x - lo)); nothing otherwise
        if wp.static(cfg.deforming_cell):
            return v + wp.cw_mul(rate, offset)
        return v

    @wp.func
    def wrap_periodic(x: vec3, lo: vec3, box_length: vec3):
        r = x
        if wp.static(px):
            r[0] = r[0] - box_length[0] * wp.floor((r[0] - lo[0]) / box_length[0])
        if wp.static(py):
            r[1] = r[1] - box_length[1] * wp.floor((r[1] - lo[1]) / box_length[1])
        if wp.static(pz):
            r[2] = r[2] - box_length[2] * wp.floor((r[2] - lo[2]) / box_length[2])
        return r

    @wp.func
    def local_damping(f: vec3, v: vec3, alpha: ft):
        # Cundall: each component reduced by alpha |f| in the direction of motion.
        r = f
        for c in range(3):
            r[c] = f[c] - alpha * wp.abs(f[c]) * wp.sign(v[c])
        return r

    @wp.func
    def superquadric_body(i: int, radius_i: ft, density: ft, shape: wp.array(dtype=wp.int32),
                          orientation: wp.array(dtype=quat), shape_half_axes: wp.array(dtype=vec3),
                          shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft),
                          shape_inertia: wp.array(dtype=vec3)):
        # What the kernels need of particle i in a superquadric scene: (shape, mass, principal
        # moments, orientation, half-axes, exponents).
        shape_i = shape[i]
        mi, inertia_i = mass_and_inertia(shape_i, radius_i, density, shape_volume, shape_inertia)
        return (shape_i, mi, inertia_i, orientation[i], shape_of(shape_i, shape_half_axes),
                shape_of(shape_i, shape_exponents))

    @wp.func
    def superquadric_midway(
        d: vec3, id_i: int, id_j: int, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft,
        qj: quat, shape_j: int, rj: ft, warm: vec3, shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3),
    ):
        # Stage 1 of superquadric_pair (superquadric_forces.pair_midway), j's shape looked up.
        return sq_forces.pair_midway(d, id_i, id_j, qi, shape_i, axes_i, exps_i, ri, qj, shape_j,
                                     shape_of(shape_j, shape_half_axes), shape_of(shape_j, shape_exponents), rj, warm)

    @wp.func
    def superquadric_finish(
        d: vec3, id_i: int, id_j: int, mat_j: int,
        qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft, inertia_i: vec3, vi: vec3, wi: vec3,
        qj: quat, shape_j: int, rj: ft, vj: vec3, wj: vec3, spring: vec3, p: params_t,
        material_density: wp.array(dtype=ft), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3),
        dt: ft, x_mid: vec3, n_mid: vec3, g: ft, evals_mid: int, converged: wp.bool,
    ):
        # Stage 2 of superquadric_pair (superquadric_forces.pair_finish), j's shape and mass looked up.
        mj, inertia_j = mass_and_inertia(shape_j, rj, material_density[mat_j], shape_volume, shape_inertia)
        return sq_forces.pair_finish(
            d, id_i, id_j, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, qj, shape_j,
            shape_of(shape_j, shape_half_axes), shape_of(shape_j, shape_exponents), rj, mj, inertia_j, vj, wj,
            spring, p, dt, x_mid, n_mid, g, evals_mid, converged,
        )

    @wp.func
    def superquadric_pair(
        d: vec3, id_i: int, id_j: int, mat_j: int,
        qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft, inertia_i: vec3, vi: vec3, wi: vec3,
        qj: quat, shape_j: int, rj: ft, vj: vec3, wj: vec3, spring: vec3, warm: vec3, p: params_t,
        material_density: wp.array(dtype=ft), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3),
        dt: ft,
    ):
        # A pair with a superquadric (d = x_j - x_i, the minimum image): superquadric_midway then
        # superquadric_finish. Returns (touching, normal from i to j, overlap, normal force
        # magnitude, force on i, torque on i, torque on j, i's new spring, new warm start, lever
        # arm of i [m], solver evaluations, converged).
        x_mid, n_mid, g, evals_mid, converged = superquadric_midway(d, id_i, id_j, qi, shape_i, axes_i, exps_i, ri, qj,
                                                                    shape_j, rj, warm, shape_half_axes, shape_exponents)
        return superquadric_finish(d, id_i, id_j, mat_j, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, qj,
                                   shape_j, rj, vj, wj, spring, p, material_density, shape_half_axes, shape_exponents,
                                   shape_volume, shape_inertia, dt, x_mid, n_mid, g, evals_mid, converged)

    @wp.func
    def particle_pair(
        d: vec3, dist2: ft, id_i: int, id_j: int, mat_i: int, mat_j: int,
        qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft, inertia_i: vec3, vi: vec3, wi: vec3,
        qj: quat, shape_j: int, rj: ft, vj: vec3, wj: vec3, spring: vec3, warm: vec3,
        pair_params: wp.array2d(dtype=params_t), material_density: wp.array(dtype=ft),
        shape_half_axes: wp.array(dtype=vec3), shape_exponents: wp.array(dtype=vec3),
        shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3), dt: ft,
    ):
        # One list entry whose bounding spheres overlap: (touching, normal, overlap, normal force,
        # force, torque, new spring, new warm start, lever arm, solver evaluations, converged).
        p = pair_params[mat_i, mat_j]
        if shape_i < 0 and shape_j < 0:
            n, delta, fn, f, t, s_new, lever = pair_contact(
                d, dist2, ri, rj, mi, sphere_mass(rj, material_density[mat_j]), vi, vj, wi, wj, spring, p, dt)
            return True, n, delta, fn, f, t, s_new, warm, lever, 0, True
        touching, n, delta, fn, f, t, unused_t_j, s_new, warm_new, lever, evaluations, converged = superquadric_pair(
            d, id_i, id_j, mat_j, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, qj, shape_j, rj, vj, wj,
            spring, warm, p, material_density, shape_half_axes, shape_exponents, shape_volume, shape_inertia, dt)
        return touching, n, delta, fn, f, t, s_new, warm_new, lever, evaluations, converged

    @wp.func
    def contact_stiffness_damping(fn: ft, delta: ft, m_eff: ft, p: params_t):
        # A contact's normal stiffness dF/d(delta) (Hertz 1.5 F/delta, linear F/delta) and damping
        # coefficient: what the servos' gains need.
        stiffness = ft(0.0)
        if delta > ft(0.0):
            stiffness = wp.max(fn, ft(0.0)) / delta
            if wp.static(servo_factor != 1.0):
                stiffness = ft(servo_factor) * stiffness
        return stiffness, p[PAIR_DAMPING] * wp.sqrt(stiffness * m_eff)

    @wp.func
    def add_wall_load(wall_load: wp.array2d(dtype=wp.int64), slot: int, fn: ft, delta: ft, mi: ft, p: params_t,
                      inverse_units: wp.vec3d):
        # A specimen wall's load, in fixed point (model.LOAD_FRACTION_BITS): the normal force, the
        # contact stiffness and damping, and the contact count. Integer atomics: the same sum in
        # any order.
        stiffness, damping = contact_stiffness_damping(fn, delta, mi, p)
        wp.atomic_add(wall_load, slot, 0, wp.int64(wp.float64(fn) * inverse_units[0]))
        wp.atomic_add(wall_load, slot, 1, wp.int64(wp.float64(stiffness) * inverse_units[1]))
        wp.atomic_add(wall_load, slot, 2, wp.int64(wp.float64(damping) * inverse_units[2]))
        wp.atomic_add(wall_load, slot, 3, wp.int64(1))

    @wp.func
    def particle_wall(
        h: ft, xi: vec3, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft, inertia_i: vec3,
        vi: vec3, wi: vec3, plane_point: vec3, normal: vec3, wall_velocity: vec3, spring: vec3, p: params_t, dt: ft,
    ):
        # A particle within its bounding radius of a wall: (touching, normal, overlap, normal
        # force, force, torque, new spring, lever arm).
        if shape_i < 0:
            n, delta, fn, f, t, s_new, lever = wall_contact(h, normal, wall_velocity, ri, mi, vi, wi, spring, p, dt)
            return True, n, delta, fn, f, t, s_new, lever
        return sq_wall_contact(xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, plane_point, normal,
                               wall_velocity, spring, p, dt)

    @wp.func
    def wall_touch(
        w: int, i: int, t: ft, xi: vec3, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft,
        inertia_i: vec3, vi: vec3, wi: vec3, mat_i: int, wall_origin: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3), wall_velocity: wp.array(dtype=vec3), wall_material: wp.array(dtype=wp.int32),
        wall_spring: wp.array2d(dtype=vec3), pair_params: wp.array2d(dtype=params_t), dt: ft,
    ):
        # Particle i against plane w at time t, as the step applies it and evaluate_contacts reports
        # it (one function: the two agree by construction): (touching, normal, overlap, normal
        # force, force, torque, new spring, lever arm); i's spring with w read, not written.
        normal = wall_normal[w]
        plane_point = wall_state(t, w, wall_origin, wall_velocity)
        h = wp.dot(xi - plane_point, normal)
        touching = h < ri
        n = vec3(ft(0.0))
        delta = ft(0.0)
        fn = ft(0.0)
        f = vec3(ft(0.0))
        torque = vec3(ft(0.0))
        s_new = vec3(ft(0.0))
        lever = vec3(ft(0.0))
        if touching:
            s = vec3(ft(0.0))
            if wp.static(cfg.friction):
                s = wall_spring[w, i]
            p = pair_params[mat_i, wall_material[w]]
            if wp.static(not sq):
                n, delta, fn, f, torque, s_new, lever = wall_contact(h, normal, wall_velocity[w], ri, mi, vi, wi, s, p,
                                                                     dt)
            else:
                touching, n, delta, fn, f, torque, s_new, lever = particle_wall(
                    h, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, plane_point, normal,
                    wall_velocity[w], s, p, dt,
                )
        return touching, n, delta, fn, f, torque, s_new, lever

    @wp.func
    def mesh_candidate_contact(
        k: int, i: int, used: int, xi: vec3, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, mi: ft,
        inertia_i: vec3, vi: vec3, wi: vec3, p_row: int, count: int, candidate: wp.array2d(dtype=wp.int32),
        mesh_triangles: wp.array2d(dtype=vec3), triangle_mesh: wp.array(dtype=wp.int32), t: wp.float64,
        mesh_center: wp.array(dtype=vec3), mesh_velocity: wp.array(dtype=vec3),
        mesh_angular_velocity: wp.array(dtype=vec3), mesh_material: wp.array(dtype=wp.int32),
        slots: wp.array2d(dtype=vec3), first_row: int, pair_params: wp.array2d(dtype=params_t), dt: ft,
    ):
        # Mesh candidate k of particle i (material row p_row): (kept, normal from i to the mesh,
        # overlap, normal force, force, torque, new spring, lever, history slot (-1: none), the
        # normal from the mesh to i that keys the slot). ``used``: slots already taken this step.
        zero = vec3(ft(0.0))
        kept = bool(False)
        normal = vec3(ft(0.0))  # from the mesh to the particle
        distance = ft(0.0)
        delta = ft(0.0)
        deepest = vec3(ft(0.0))
        shape_operator = vec3(ft(0.0))
        surface_velocity = vec3(ft(0.0))
        m = int(0)
        if shape_i < 0:
            kept, normal, distance, surface_velocity, m = mesh_touch(
                k, i, xi, ri, count, candidate, mesh_triangles, triangle_mesh, t, mesh_center, mesh_velocity,
                mesh_angular_velocity)
        elif wp.static(sq):
            to_mesh = vec3(ft(0.0))
            kept, to_mesh, delta, deepest, shape_operator, surface_velocity, m = sq_mesh_touch(
                k, i, xi, qi, shape_i, axes_i, exps_i, ri, count, candidate, mesh_triangles, triangle_mesh, t,
                mesh_center, mesh_velocity, mesh_angular_velocity)
            normal = -to_mesh
        if not kept:
            return False, zero, ft(0.0), ft(0.0), zero, zero, zero, zero, int(-1), zero
        spring = vec3(ft(0.0))
        slot = int(-1)
        if wp.static(cfg.friction):
            inherits = bool(False)
            slot, inherits = match_slot(i, normal, used, slots, first_row)
            if inherits:
                spring = slots[first_row + slot, i]
        p = pair_params[p_row, mesh_material[m]]
        if shape_i < 0:
            n, delta_s, fn, f, torque, s_new, lever = wall_contact(
                distance, normal, surface_velocity, ri, mi, vi, wi, spring, p, dt)
            return True, n, delta_s, fn, f, torque, s_new, lever, slot, normal
        fn, f, torque, s_new, lever = sq_support_contact(
            xi, -normal, delta, deepest, shape_operator, ri, mi, inertia_i, vi, wi, surface_velocity, spring, p, dt)
        return True, -normal, delta, fn, f, torque, s_new, lever, slot, normal

    return ContactFuncs(sphere_mass, pair_contact, wall_contact, shape_of, wall_state, cell_now, add_affine, wrap_periodic, local_damping, superquadric_body, superquadric_pair, superquadric_midway, superquadric_finish, particle_pair, contact_stiffness_damping, add_wall_load, particle_wall, wall_touch, mesh_candidate_contact)


__all__ = ["ContactFuncs", "make_contact_funcs"]
