"""Warp kernels of one time step: contact forces gathered per particle, fused with integration.

Time integration is leapfrog (velocity Verlet in kick-drift form), second order for translation
and rotation: with forces F(x_n, v_{n-1/2}),

    v_{n+1/2} = v_{n-1/2} + dt F / m,   w_{n+1/2} = w_{n-1/2} + dt T / I,   x_{n+1} = x_n + dt v_{n+1/2}.

Stored velocities are therefore half-step velocities. One kernel does the whole step for a
particle: it reads the current state of its neighbours (``*_in``) and writes its own next state
(``*_out``), so there are no float atomics and a run is bitwise reproducible (the loads on a
specimen box's walls are summed with integer atomics in fixed point, exact in any order). The contact
computation seen from j is the exact negative of the one seen from i (same operations on negated
operands), so pair forces are equal and opposite to the last bit. ``evaluate_contacts`` computes
the same forces without committing anything, for reports.

With superquadrics (``cfg.superquadrics``) every particle also has a shape (-1: sphere); pairs of
two spheres keep the sphere path in the step kernel. Every other pair is solved once per step by
the pair pass of :mod:`warpdem.shapes.superquadric.pair_pass`, launched before the step kernel, which writes
both rows' force, torque, spring and warm start (the step kernel sums them); superquadric-wall contacts go through
:mod:`warpdem.shapes.superquadric.forces` in the step kernel, and superquadrics rotate by their angular
momentum. Sphere-only scenes compile none of it.
"""


import functools

import warp as wp

from warpdem.constants import PAIR_PARAM_COUNT, SPHERE_INERTIA_FACTOR
from warpdem.contact.funcs import make_contact_funcs
from warpdem.contact.laws import KernelConfig, make_minimum_image, make_moved_past_skin
from warpdem.contact.masks import mask_bit, spring_may_be_set
from warpdem.engine import status as st
from warpdem.engine.tuning import StepTuning, make_packed_load, make_packed_store
from warpdem.shapes.superquadric.forces import make_superquadric_forces
from warpdem.walls.mesh.kernels import MESH_SLOTS, make_mesh_contacts


@functools.cache
def step_kernels(cfg: KernelConfig, tuning: StepTuning = StepTuning()):
    """The step and evaluate kernels for one scene configuration (the step compiled as ``tuning``
    says: see :mod:`warpdem.engine.tuning`)."""
    ft = cfg.float_type
    vec3 = wp.types.vector(3, ft)
    vec4 = wp.types.vector(4, ft)
    packed = tuning.packed_gather
    packed_motion = tuning.packed_motion
    load_packed, store_packed = make_packed_load(ft), make_packed_store(ft)
    hoist = tuning.hoist_material and cfg.one_particle_material
    step_options = {"module": "unique", "enable_backward": False, "grid_stride": not tuning.lean_launch}
    if tuning.register_cap(ft):
        step_options["cuda_max_registers"] = tuning.register_cap(ft)
    if tuning.fast_math:
        step_options["module_options"] = {"fast_math": True}
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    minimum_image = make_minimum_image(ft, cfg.periodic)
    moved_past_skin = make_moved_past_skin(ft, cfg.periodic, cfg.deforming_cell)
    quat = wp.types.quaternion(ft)
    sq = cfg.superquadrics
    sq_rotate = make_superquadric_forces(cfg).rotate
    _, _, _, clear_slots, mesh_travel_exceeds = make_mesh_contacts(ft, cfg.moving_meshes)

    funcs = make_contact_funcs(cfg)
    sphere_mass, pair_contact = funcs.sphere_mass, funcs.pair_contact
    cell_now, add_affine, wrap_periodic, local_damping = (funcs.cell_now, funcs.add_affine, funcs.wrap_periodic,
                                                          funcs.local_damping)
    superquadric_body, particle_pair, contact_stiffness_damping = (funcs.superquadric_body, funcs.particle_pair,
                                                                   funcs.contact_stiffness_damping)
    add_wall_load, wall_touch, mesh_candidate_contact = (funcs.add_wall_load, funcs.wall_touch,
                                                         funcs.mesh_candidate_contact)

    @wp.kernel(**step_options)
    def step(
        position_in: wp.array(dtype=vec3),
        velocity_in: wp.array(dtype=vec3),
        angular_velocity_in: wp.array(dtype=vec3),
        orientation_in: wp.array(dtype=quat),
        angular_momentum_in: wp.array(dtype=vec3),
        radius: wp.array(dtype=ft),
        material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32),
        shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3),
        warm_start: wp.array2d(dtype=vec3),
        pair_force: wp.array2d(dtype=vec3),
        pair_torque: wp.array2d(dtype=vec3),
        contact_mask: wp.array(dtype=wp.uint32),
        wall_origin: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_velocity: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        wall_spring: wp.array2d(dtype=vec3),
        wall_contact_mask: wp.array(dtype=wp.uint32),
        wall_slot: wp.array(dtype=wp.int32),
        wall_load: wp.array2d(dtype=wp.int64),
        inverse_load_units: wp.vec3d,
        mesh_candidate_count: wp.array(dtype=wp.int32),
        mesh_candidate: wp.array2d(dtype=wp.int32),
        mesh_triangles: wp.array2d(dtype=vec3),
        triangle_mesh: wp.array(dtype=wp.int32),
        mesh_center: wp.array(dtype=vec3),
        mesh_velocity: wp.array(dtype=vec3),
        mesh_angular_velocity: wp.array(dtype=vec3),
        mesh_material: wp.array(dtype=wp.int32),
        mesh_reach: wp.array(dtype=ft),
        mesh_rebuild_time: wp.array(dtype=wp.float64),
        mesh_trigger: ft,
        pair_params: wp.array2d(dtype=params_t),
        material_density: wp.array(dtype=ft),
        material_fixed: wp.array(dtype=wp.int32),
        shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3),
        shape_volume: wp.array(dtype=ft),
        shape_inertia: wp.array(dtype=vec3),
        gravity: vec3,
        external_force: wp.array(dtype=vec3),
        alpha_local: ft,
        domain_lo: vec3,
        box_length: vec3,
        cell: wp.array(dtype=vec3),
        cell_load: wp.array2d(dtype=vec3),
        cell_reach: ft,
        reference_position: wp.array(dtype=vec3),
        half_skin_squared: ft,
        clock: wp.array(dtype=wp.float64),
        dt: ft,
        block_step: int,
        status: wp.array(dtype=wp.int32),
        rebuild_flag: wp.array(dtype=wp.int32),
        ghost_start: int,
        packed_in: wp.array(dtype=vec4),
        motion_in: wp.array(dtype=vec4),
        position_out: wp.array(dtype=vec3),
        velocity_out: wp.array(dtype=vec3),
        angular_velocity_out: wp.array(dtype=vec3),
        orientation_out: wp.array(dtype=quat),
        angular_momentum_out: wp.array(dtype=vec3),
        packed_out: wp.array(dtype=vec4),
        motion_out: wp.array(dtype=vec4),
    ):
        i = wp.tid()
        if status[st.FROZEN] != 0:
            return
        if wp.static(cfg.ghosts):
            if particle_id[i] >= ghost_start:
                # another rank's particle: carried over as it is (the host sets it each step)
                position_out[i] = position_in[i]
                velocity_out[i] = velocity_in[i]
                angular_velocity_out[i] = angular_velocity_in[i]
                if wp.static(sq):
                    orientation_out[i] = orientation_in[i]
                    angular_momentum_out[i] = angular_momentum_in[i]
                if wp.static(packed):
                    store_packed(packed_out, i, load_packed(packed_in, i))
                if wp.static(packed_motion):
                    store_packed(motion_out, 2 * i, load_packed(motion_in, 2 * i))
                    store_packed(motion_out, 2 * i + 1, load_packed(motion_in, 2 * i + 1))
                return
        xi = position_in[i]
        vi = velocity_in[i]
        wi = angular_velocity_in[i]
        ri = radius[i]
        mat_i = material[i]
        density_i = material_density[mat_i]
        mi = sphere_mass(ri, density_i)
        inertia_i = vec3(ft(0.0))
        shape_i = int(-1)
        qi = quat()
        axes_i = vec3(ft(0.0))
        exps_i = vec3(ft(0.0))
        if wp.static(sq):
            shape_i, mi, inertia_i, qi, axes_i, exps_i = superquadric_body(
                i, ri, material_density[mat_i], shape, orientation_in, shape_half_axes, shape_exponents, shape_volume,
                shape_inertia)
        force = mi * gravity
        if wp.static(cfg.external_force):
            force = force + external_force[particle_id[i]]
        torque = vec3(ft(0.0))
        box, rate = cell_now(box_length, cell)
        load_stress = vec3(ft(0.0))
        load_stiffness = vec3(ft(0.0))
        load_damping = vec3(ft(0.0))
        # which springs can be non-zero: see contact/masks.py
        was = wp.uint32(0)
        now = wp.uint32(0)
        if wp.static(cfg.friction):
            was = contact_mask[i]
        same_params = params_t()
        if wp.static(hoist):  # every partner has i's material
            same_params = pair_params[mat_i, mat_i]
        for k in range(neighbor_count[i]):
            j = neighbor[k, i]
            if wp.static(sq):
                if shape_i >= 0 or shape[j] >= 0:
                    # solved by the pair pass (shapes/superquadric/pair_pass.py) for both rows; its spring is already written
                    force = force + pair_force[k, i]
                    torque = torque + pair_torque[k, i]
                    if wp.static(cfg.friction):
                        if wp.length_sq(spring[k, i]) > ft(0.0):
                            now = now | mask_bit(k)
                    continue
            xj = vec3()
            rj = ft(0.0)
            if wp.static(packed):
                xr = load_packed(packed_in, j)
                xj = vec3(xr[0], xr[1], xr[2])
                rj = xr[3]
            else:
                xj = position_in[j]
                rj = radius[j]
            d = minimum_image(xj - xi, box)
            dist2 = wp.dot(d, d)
            touching = dist2 < (ri + rj) * (ri + rj)
            mat_j = int(0)
            s = vec3(ft(0.0))
            n = vec3(ft(0.0))
            delta = ft(0.0)
            fn = ft(0.0)
            f = vec3(ft(0.0))
            t = vec3(ft(0.0))
            s_new = vec3(ft(0.0))
            lever = vec3(ft(0.0))
            if touching:
                p = same_params
                mj = ft(0.0)
                if wp.static(hoist):
                    mj = sphere_mass(rj, density_i)
                else:
                    mat_j = material[j]
                    p = pair_params[mat_i, mat_j]
                    mj = sphere_mass(rj, material_density[mat_j])
                if wp.static(cfg.friction):
                    s = spring[k, i]
                vj = vec3()
                wj = vec3()
                if wp.static(packed_motion):
                    vw = load_packed(motion_in, 2 * j)
                    ww = load_packed(motion_in, 2 * j + 1)
                    vj = vec3(vw[0], vw[1], vw[2])
                    wj = vec3(vw[3], ww[0], ww[1])
                else:
                    vj = velocity_in[j]
                    wj = angular_velocity_in[j]
                n, delta, fn, f, t, s_new, lever = pair_contact(
                    d, dist2, ri, rj, mi, mj, vi, add_affine(vj, rate, d), wi, wj, s, p, dt,
                )
                if wp.static(cfg.deforming_cell):
                    stiffness, damping = contact_stiffness_damping(fn, delta, mi * mj / (mi + mj), p)
                    geometry = wp.cw_div(wp.cw_mul(wp.cw_mul(d, d), wp.cw_mul(d, d)), vec3(dist2))
                    load_stress = load_stress + wp.cw_mul(d, f)
                    load_stiffness = load_stiffness + stiffness * geometry
                    load_damping = load_damping + damping * geometry
            if not touching:
                if wp.static(cfg.friction):
                    if spring_may_be_set(was, k):
                        if wp.length_sq(spring[k, i]) > ft(0.0):
                            spring[k, i] = vec3(ft(0.0))  # history dropped at separation
                continue
            if wp.static(cfg.friction):
                spring[k, i] = s_new
                now = now | mask_bit(k)
            force = force + f
            torque = torque + t
        if wp.static(cfg.friction):
            if now != was:
                contact_mask[i] = now
        t_now = ft((clock[0] + wp.float64(block_step)) * wp.float64(dt))
        was_wall = wp.uint32(0)
        now_wall = wp.uint32(0)
        if wp.static(cfg.friction):
            was_wall = wall_contact_mask[i]
        for w in range(wall_normal.shape[0]):
            touching, n, delta, fn, f, t, s_new, lever = wall_touch(
                w, i, t_now, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, mat_i, wall_origin,
                wall_normal, wall_velocity, wall_material, wall_spring, pair_params, dt)
            if not touching:
                if wp.static(cfg.friction):
                    if spring_may_be_set(was_wall, w):
                        if wp.length_sq(wall_spring[w, i]) > ft(0.0):
                            wall_spring[w, i] = vec3(ft(0.0))
                continue
            if wp.static(cfg.friction):
                wall_spring[w, i] = s_new
                now_wall = now_wall | mask_bit(w)
            if wp.static(cfg.wall_loads):
                slot = wall_slot[w]
                if slot >= 0:
                    add_wall_load(wall_load, slot, fn, delta, mi, pair_params[mat_i, wall_material[w]], inverse_load_units)
            force = force + f
            torque = torque + t
        if wp.static(cfg.friction):
            if now_wall != was_wall:
                wall_contact_mask[i] = now_wall
        if wp.static(cfg.meshes):
            t64 = (clock[0] + wp.float64(block_step)) * wp.float64(dt)
            first_row = wall_normal.shape[0]  # the mesh slots' rows in wall_spring
            used = int(0)
            count = mesh_candidate_count[i]
            for k in range(count):
                kept, n, delta, fn, f, t, s_new, lever, slot, key = mesh_candidate_contact(
                    k, i, used, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, mat_i, count,
                    mesh_candidate, mesh_triangles, triangle_mesh, t64, mesh_center, mesh_velocity,
                    mesh_angular_velocity, mesh_material, wall_spring, first_row, pair_params, dt)
                if not kept:
                    continue
                if wp.static(cfg.friction):
                    if slot >= 0:
                        wall_spring[first_row + slot, i] = s_new
                        wall_spring[first_row + MESH_SLOTS + slot, i] = key
                        used = used | (1 << slot)
                force = force + f
                torque = torque + t
            if wp.static(cfg.friction):
                clear_slots(i, used, wall_spring, first_row)
            if wp.static(cfg.moving_meshes):
                if i == 0:
                    if mesh_travel_exceeds(t64 + wp.float64(dt), mesh_rebuild_time, mesh_trigger, mesh_velocity,
                                           mesh_angular_velocity, mesh_reach):
                        rebuild_flag[0] = 1
        if wp.static(cfg.local_damping):
            force = local_damping(force, vi, alpha_local)
            torque = local_damping(torque, wi, alpha_local)
        v_new = vi + (dt / mi) * force
        w_new = wi + (dt / (ft(SPHERE_INERTIA_FACTOR) * mi * ri * ri)) * torque
        if wp.static(sq):
            q_new = qi
            momentum = inertia_i[0] * w_new  # a sphere's, for reports
            if shape_i >= 0:
                momentum = angular_momentum_in[i] + dt * torque
                q_new, w_new = sq_rotate(qi, momentum, inertia_i, dt)
            orientation_out[i] = q_new
            angular_momentum_out[i] = momentum
        if wp.static(cfg.fixed_particles):
            if material_fixed[mat_i] != 0:  # held still: its loads were summed above, for reports
                v_new = vec3(ft(0.0))
                w_new = vec3(ft(0.0))
                if wp.static(sq):
                    orientation_out[i] = qi
                    angular_momentum_out[i] = vec3(ft(0.0))
        box_new = box
        if wp.static(cfg.deforming_cell):
            box_new = wp.cw_mul(box, vec3(ft(1.0)) + dt * rate)
            cell_load[0, i] = load_stress
            cell_load[1, i] = load_stiffness
            cell_load[2, i] = load_damping
        x_new = wrap_periodic(xi + dt * add_affine(v_new, rate, xi - domain_lo), domain_lo, box_new)
        if not (wp.isfinite(x_new) and wp.isfinite(v_new) and wp.isfinite(w_new)):
            wp.atomic_min(status, st.BAD_STEP, block_step)
            wp.atomic_min(status, st.BAD_PARTICLE, particle_id[i])
            status[st.FROZEN] = 1
        position_out[i] = x_new
        velocity_out[i] = v_new
        angular_velocity_out[i] = w_new
        if wp.static(packed):
            store_packed(packed_out, i, vec4(x_new[0], x_new[1], x_new[2], ri))
        if wp.static(packed_motion):
            store_packed(motion_out, 2 * i, vec4(v_new[0], v_new[1], v_new[2], w_new[0]))
            store_packed(motion_out, 2 * i + 1, vec4(w_new[1], w_new[2], ft(0.0), ft(0.0)))
        if moved_past_skin(x_new, reference_position[i], domain_lo, box_new, cell[2], cell_reach, half_skin_squared):
            rebuild_flag[0] = 1

    @wp.kernel(module="unique", enable_backward=False)
    def evaluate_contacts(
        position: wp.array(dtype=vec3),
        velocity: wp.array(dtype=vec3),
        angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat),
        radius: wp.array(dtype=ft),
        material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32),
        row_key: wp.array(dtype=wp.int32),
        shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32),
        neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3),
        warm_start: wp.array2d(dtype=vec3),
        wall_origin: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_velocity: wp.array(dtype=vec3),
        wall_material: wp.array(dtype=wp.int32),
        wall_spring: wp.array2d(dtype=vec3),
        pair_params: wp.array2d(dtype=params_t),
        material_density: wp.array(dtype=ft),
        shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3),
        shape_volume: wp.array(dtype=ft),
        shape_inertia: wp.array(dtype=vec3),
        box_length: vec3,
        cell: wp.array(dtype=vec3),
        time: ft,
        dt: ft,
        contact_overlap: wp.array2d(dtype=ft),
        contact_normal: wp.array2d(dtype=vec3),
        contact_normal_force: wp.array2d(dtype=ft),
        contact_tangential_force: wp.array2d(dtype=vec3),
        contact_lever: wp.array2d(dtype=vec3),
        contact_evaluations: wp.array2d(dtype=wp.int32),
        wall_overlap: wp.array2d(dtype=ft),
        wall_normal_force: wp.array2d(dtype=ft),
        wall_tangential_force: wp.array2d(dtype=vec3),
        wall_lever: wp.array2d(dtype=vec3),
        mesh_candidate_count: wp.array(dtype=wp.int32),
        mesh_candidate: wp.array2d(dtype=wp.int32),
        mesh_triangles: wp.array2d(dtype=vec3),
        triangle_mesh: wp.array(dtype=wp.int32),
        mesh_center: wp.array(dtype=vec3),
        mesh_velocity: wp.array(dtype=vec3),
        mesh_angular_velocity: wp.array(dtype=vec3),
        mesh_material: wp.array(dtype=wp.int32),
        mesh_time: wp.float64,
        mesh_overlap: wp.array2d(dtype=ft),
        mesh_normal: wp.array2d(dtype=vec3),
        mesh_normal_force: wp.array2d(dtype=ft),
        mesh_tangential_force: wp.array2d(dtype=vec3),
        mesh_lever: wp.array2d(dtype=vec3),
        mesh_torque: wp.array2d(dtype=vec3),
    ):
        # The forces the next step would apply, per list entry and per wall; overlap 0: no
        # contact. Levers: contact point minus the particle centre [m]. Evaluations: the
        # superquadric solver's (0 for spheres; negative: the solve did not converge).
        i = wp.tid()
        xi = position[i]
        vi = velocity[i]
        wi = angular_velocity[i]
        ri = radius[i]
        mat_i = material[i]
        mi = sphere_mass(ri, material_density[mat_i])
        inertia_i = vec3(ft(0.0))
        shape_i = int(-1)
        qi = quat()
        axes_i = vec3(ft(0.0))
        exps_i = vec3(ft(0.0))
        id_i = int(0)
        if wp.static(sq):
            shape_i, mi, inertia_i, qi, axes_i, exps_i = superquadric_body(
                i, ri, material_density[mat_i], shape, orientation, shape_half_axes, shape_exponents, shape_volume,
                shape_inertia)
            id_i = row_key[particle_id[i]]  # a pair's canonical order: by id in the whole scene
        zero = vec3(ft(0.0))
        box, rate = cell_now(box_length, cell)
        for k in range(neighbor_count[i]):
            j = neighbor[k, i]
            d = minimum_image(position[j] - xi, box)
            dist2 = wp.dot(d, d)
            rj = radius[j]
            contact_overlap[k, i] = ft(0.0)
            contact_normal_force[k, i] = ft(0.0)
            contact_tangential_force[k, i] = zero
            contact_normal[k, i] = zero
            contact_lever[k, i] = zero
            contact_evaluations[k, i] = 0
            touching = dist2 < (ri + rj) * (ri + rj)
            if touching:
                mat_j = material[j]
                s = zero
                if wp.static(cfg.friction):
                    s = spring[k, i]
                n = vec3(ft(0.0))
                delta = ft(0.0)
                fn = ft(0.0)
                f = vec3(ft(0.0))
                t = vec3(ft(0.0))
                s_new = vec3(ft(0.0))
                lever = vec3(ft(0.0))
                if wp.static(not sq):
                    n, delta, fn, f, t, s_new, lever = pair_contact(
                        d, dist2, ri, rj, mi, sphere_mass(rj, material_density[mat_j]), vi,
                        add_affine(velocity[j], rate, d), wi, angular_velocity[j], s, pair_params[mat_i, mat_j], dt,
                    )
                else:
                    warm = vec3(ft(0.0))
                    evaluations = int(0)
                    converged = bool(True)
                    touching, n, delta, fn, f, t, s_new, warm, lever, evaluations, converged = particle_pair(
                        d, dist2, id_i, row_key[particle_id[j]], mat_i, mat_j, qi, shape_i, axes_i, exps_i, ri, mi,
                        inertia_i, vi, wi, orientation[j], shape[j], rj, velocity[j], angular_velocity[j], s,
                        warm_start[k, i], pair_params, material_density, shape_half_axes, shape_exponents, shape_volume,
                        shape_inertia, dt,
                    )
                    contact_evaluations[k, i] = wp.where(converged, evaluations, -evaluations)
                if touching:
                    contact_overlap[k, i] = delta
                    contact_normal[k, i] = n
                    contact_normal_force[k, i] = fn
                    contact_tangential_force[k, i] = f + fn * n
                    contact_lever[k, i] = lever
        for w in range(wall_normal.shape[0]):
            touching, n, delta, fn, f, t, s_new, lever = wall_touch(
                w, i, time, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, mat_i, wall_origin,
                wall_normal, wall_velocity, wall_material, wall_spring, pair_params, dt)
            wall_overlap[w, i] = ft(0.0)
            wall_normal_force[w, i] = ft(0.0)
            wall_tangential_force[w, i] = zero
            wall_lever[w, i] = zero
            if touching:
                wall_overlap[w, i] = delta
                wall_normal_force[w, i] = fn
                wall_tangential_force[w, i] = f + fn * n
                wall_lever[w, i] = lever
        if wp.static(cfg.meshes):
            # per candidate k: the contact the step would apply (overlap 0: none); the torque on i
            # (for the mesh's moment: -(x_i - pivot) x f - torque)
            first_row = wall_normal.shape[0]
            used = int(0)
            count = mesh_candidate_count[i]
            for k in range(count):
                mesh_overlap[k, i] = ft(0.0)
                kept, n, delta, fn, f, t, s_new, lever, slot, key = mesh_candidate_contact(
                    k, i, used, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, mat_i, count,
                    mesh_candidate, mesh_triangles, triangle_mesh, mesh_time, mesh_center, mesh_velocity,
                    mesh_angular_velocity, mesh_material, wall_spring, first_row, pair_params, dt)
                if kept:
                    if slot >= 0:
                        used = used | (1 << slot)
                    mesh_overlap[k, i] = delta
                    mesh_normal[k, i] = n
                    mesh_normal_force[k, i] = fn
                    mesh_tangential_force[k, i] = f + fn * n
                    mesh_lever[k, i] = lever
                    mesh_torque[k, i] = t

    return step, evaluate_contacts
