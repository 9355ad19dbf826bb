"""Warp kernels of one time step: contact forces gathered per particle, fused with integration.

Time integration is leapfrog (velocity Verlet in kick-drift form), second order for translation
and rotation: with forces F(x_n, v_{n-1/2}),

    v_{n+1/2} = v_{n-1/2} + dt F / m,   w_{n+1/2} = w_{n-1/2} + dt T / I,   x_{n+1} = x_n + dt v_{n+1/2}.

Stored velocities are therefore half-step velocities. One kernel does the whole step for a
particle: it reads the current state of its neighbours (``state``) and writes its own next state
(``out``), so there are no float atomics and a run is bitwise reproducible (the loads on a
specimen box's walls are summed with integer atomics in fixed point, exact in any order). The contact
computation seen from j is the exact negative of the one seen from i (same operations on negated
operands), so pair forces are equal and opposite to the last bit.

One contact sweep: the step and ``evaluate_contacts`` (the forces the next step applies, per
entry, wall and mesh candidate, nothing committed, for reports) are two compilations of one
kernel, :func:`_sweep_kernel` with ``report`` off or on, walking the same pair, wall and mesh
functions; a report is therefore the force a step applies, by construction. Kernel arguments
come in the named groups of :mod:`warpdem.engine.groups`.

With superquadrics (``cfg.superquadrics``) every particle also has a shape (-1: sphere); pairs of
two spheres keep the sphere path. Every other pair is solved once per step by the pair pass of
:mod:`warpdem.shapes.superquadric.pair_pass`, launched before the step kernel, which writes both
rows' force, torque, spring and warm start (the step sums them; a report solves the pair with the
pass's function, committing nothing); superquadric-wall contacts go through
:mod:`warpdem.shapes.superquadric.forces`, and superquadrics rotate by their angular momentum.
Sphere-only scenes compile none of it.
"""


import functools

import warp as wp

from warpdem.constants import PAIR_PARAM_COUNT, SPHERE_INERTIA_FACTOR
from warpdem.contact.funcs import make_contact_funcs
from warpdem.contact.laws import KernelConfig, make_minimum_image, make_moved_past_skin
from warpdem.contact.masks import mask_bit, spring_may_be_set
from warpdem.engine import status as st
from warpdem.engine.groups import kernel_groups
from warpdem.engine.tuning import StepTuning, make_packed_load, make_packed_store
from warpdem.shapes.superquadric.forces import make_superquadric_forces
from warpdem.walls.mesh.kernels import MESH_SLOTS, make_mesh_contacts


@functools.cache
def step_kernels(cfg: KernelConfig, tuning: StepTuning = StepTuning()):
    """(step, evaluate_contacts) for one scene configuration, the step compiled as ``tuning``
    says (:mod:`warpdem.engine.tuning`). Both take ``(state, attributes, neighbors, walls,
    meshes, materials, shapes, domain, settings, block_step, out, outputs, reports)``; the step
    leaves ``reports`` alone, the evaluation ``out`` and ``outputs``."""
    return _sweep_kernel(cfg, tuning, report=False), _sweep_kernel(cfg, tuning, report=True)


def _sweep_kernel(cfg: KernelConfig, tuning: StepTuning, report: bool):
    ft = cfg.float_type
    G = kernel_groups(ft)
    vec3 = wp.types.vector(3, ft)
    vec4 = wp.types.vector(4, ft)
    quat = wp.types.quaternion(ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    sq = cfg.superquadrics
    friction = cfg.friction
    packed = tuning.packed_gather and not report  # a report reads the arrays the packed copies hold
    packed_motion = tuning.packed_motion and not report
    hoist = tuning.hoist_material and cfg.one_particle_material
    load_packed, store_packed = make_packed_load(ft), make_packed_store(ft)
    minimum_image = make_minimum_image(ft, cfg.periodic)
    moved_past_skin = make_moved_past_skin(ft, cfg.periodic, cfg.deforming_cell)
    sq_rotate = make_superquadric_forces(cfg).rotate
    _, _, _, clear_slots, mesh_travel_exceeds = make_mesh_contacts(ft, cfg.moving_meshes)
    funcs = make_contact_funcs(cfg)
    sphere_mass, pair_contact, cell_now, add_affine = funcs.sphere_mass, funcs.pair_contact, funcs.cell_now, \
        funcs.add_affine

    @wp.func
    def carry_ghost(i: int, state: G.ParticleState, out: G.ParticleState):
        # another rank's particle: carried over as it is (the host sets it each step)
        out.position[i] = state.position[i]
        out.velocity[i] = state.velocity[i]
        out.angular_velocity[i] = state.angular_velocity[i]
        if wp.static(sq):
            out.orientation[i] = state.orientation[i]
            out.angular_momentum[i] = state.angular_momentum[i]
        if wp.static(packed):
            store_packed(out.packed, i, load_packed(state.packed, i))
        if wp.static(packed_motion):
            store_packed(out.motion, 2 * i, load_packed(state.motion, 2 * i))
            store_packed(out.motion, 2 * i + 1, load_packed(state.motion, 2 * i + 1))

    @wp.func
    def particle_body(i: int, state: G.ParticleState, attrs: G.ParticleAttributes, materials: G.Materials,
                      shapes: G.Shapes):
        # What the sweep needs of particle i: (x, v, w, r, material, density, mass, principal
        # moments, shape, orientation, half-axes, exponents); the last five for superquadrics only
        ri = attrs.radius[i]
        mat_i = attrs.material[i]
        density_i = materials.density[mat_i]
        mi = sphere_mass(ri, density_i)
        inertia_i = vec3(ft(0.0))
        shape_i = int(-1)
        qi = quat()
        axes_i = vec3(ft(0.0))
        exps_i = vec3(ft(0.0))
        if wp.static(sq):
            shape_i, mi, inertia_i, qi, axes_i, exps_i = funcs.superquadric_body(
                i, ri, materials.density[mat_i], attrs.shape, state.orientation, shapes.half_axes, shapes.exponents,
                shapes.volume, shapes.inertia)
        return (state.position[i], state.velocity[i], state.angular_velocity[i], ri, mat_i, density_i, mi, inertia_i,
                shape_i, qi, axes_i, exps_i)

    @wp.func
    def sphere_entry(k: int, i: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: ft, mat_i: int, density_i: ft,
                     same_params: params_t, state: G.ParticleState, attrs: G.ParticleAttributes,
                     nbrs: G.Neighbors, materials: G.Materials, box: vec3, rate: vec3, dt: ft):
        # Entry k of row i, two spheres: (touching, d = x_j - x_i, |d|^2, normal, overlap, normal
        # force, force, torque, new spring, lever, j's mass, the pair's parameters)
        j = nbrs.neighbor[k, i]
        xj = vec3()
        rj = ft(0.0)
        if wp.static(packed):
            xr = load_packed(state.packed, j)
            xj = vec3(xr[0], xr[1], xr[2])
            rj = xr[3]
        else:
            xj = state.position[j]
            rj = attrs.radius[j]
        d = minimum_image(xj - xi, box)
        dist2 = wp.dot(d, d)
        touching = dist2 < (ri + rj) * (ri + rj)
        n = vec3(ft(0.0))
        delta = ft(0.0)
        fn = ft(0.0)
        f = vec3(ft(0.0))
        t = vec3(ft(0.0))
        s_new = vec3(ft(0.0))
        lever = vec3(ft(0.0))
        p = same_params
        mj = ft(0.0)
        if touching:
            if wp.static(hoist):
                mj = sphere_mass(rj, density_i)
            else:
                mat_j = attrs.material[j]
                p = materials.pair_params[mat_i, mat_j]
                mj = sphere_mass(rj, materials.density[mat_j])
            s = vec3(ft(0.0))
            if wp.static(friction):
                s = nbrs.spring[k, i]
            vj = vec3()
            wj = vec3()
            if wp.static(packed_motion):
                vw = load_packed(state.motion, 2 * j)
                ww = load_packed(state.motion, 2 * j + 1)
                vj = vec3(vw[0], vw[1], vw[2])
                wj = vec3(vw[3], ww[0], ww[1])
            else:
                vj = state.velocity[j]
                wj = state.angular_velocity[j]
            n, delta, fn, f, t, s_new, lever = pair_contact(
                d, dist2, ri, rj, mi, mj, vi, add_affine(vj, rate, d), wi, wj, s, p, dt,
            )
        return touching, d, dist2, n, delta, fn, f, t, s_new, lever, mj, p

    @wp.func
    def report_superquadric_entry(k: int, i: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: ft, mat_i: int,
                                  shape_i: int, qi: quat, axes_i: vec3, exps_i: vec3, inertia_i: vec3,
                                  state: G.ParticleState, attrs: G.ParticleAttributes, nbrs: G.Neighbors,
                                  materials: G.Materials, shapes: G.Shapes, box: vec3, dt: ft, reports: G.Reports):
        # Entry k of row i with a superquadric, solved as the pair pass solves it (nothing committed)
        j = nbrs.neighbor[k, i]
        d = minimum_image(state.position[j] - xi, box)
        dist2 = wp.dot(d, d)
        rj = attrs.radius[j]
        if dist2 < (ri + rj) * (ri + rj):
            s = vec3(ft(0.0))
            if wp.static(friction):
                s = nbrs.spring[k, i]
            touching, n, delta, fn, f, t, s_new, warm, lever, evaluations, converged = funcs.particle_pair(
                d, dist2, nbrs.row_key[attrs.particle_id[i]], nbrs.row_key[attrs.particle_id[j]], mat_i,
                attrs.material[j], qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, state.orientation[j],
                attrs.shape[j], rj, state.velocity[j], state.angular_velocity[j], s, nbrs.warm_start[k, i],
                materials.pair_params, materials.density, shapes.half_axes, shapes.exponents, shapes.volume,
                shapes.inertia, dt,
            )
            reports.contact_evaluations[k, i] = wp.where(converged, evaluations, -evaluations)
            if touching:
                write_pair_report(k, i, delta, n, fn, f, lever, reports)

    @wp.func
    def clear_pair_report(k: int, i: int, reports: G.Reports):
        zero = vec3(ft(0.0))
        reports.contact_overlap[k, i] = ft(0.0)
        reports.contact_normal_force[k, i] = ft(0.0)
        reports.contact_tangential_force[k, i] = zero
        reports.contact_normal[k, i] = zero
        reports.contact_lever[k, i] = zero
        reports.contact_evaluations[k, i] = 0

    @wp.func
    def write_pair_report(k: int, i: int, delta: ft, n: vec3, fn: ft, f: vec3, lever: vec3, reports: G.Reports):
        reports.contact_overlap[k, i] = delta
        reports.contact_normal[k, i] = n
        reports.contact_normal_force[k, i] = fn
        reports.contact_tangential_force[k, i] = f + fn * n
        reports.contact_lever[k, i] = lever

    @wp.func
    def sweep_pairs(force: vec3, torque: vec3, i: int, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: ft, mat_i: int,
                    density_i: ft, shape_i: int, qi: quat, axes_i: vec3, exps_i: vec3, inertia_i: vec3,
                    state: G.ParticleState, attrs: G.ParticleAttributes, nbrs: G.Neighbors, materials: G.Materials,
                    shapes: G.Shapes, box: vec3, rate: vec3, dt: ft, reports: G.Reports):
        # Row i's list entries: (force, torque) with the entries' added, and a deforming cell's
        # (stress, stiffness, damping) sums of i; the step updates springs and mask, a report
        # writes each entry
        load_stress = vec3(ft(0.0))
        load_stiffness = vec3(ft(0.0))
        load_damping = vec3(ft(0.0))
        # which springs can be non-zero: see contact/masks.py
        was = wp.uint32(0)
        now = wp.uint32(0)
        if wp.static(friction and not report):
            was = nbrs.contact_mask[i]
        same_params = params_t()
        if wp.static(hoist):  # every partner has i's material
            same_params = materials.pair_params[mat_i, mat_i]
        for k in range(nbrs.count[i]):
            if wp.static(report):
                clear_pair_report(k, i, reports)
            if wp.static(sq):
                if shape_i >= 0 or attrs.shape[nbrs.neighbor[k, i]] >= 0:
                    if wp.static(report):
                        report_superquadric_entry(k, i, xi, vi, wi, ri, mi, mat_i, shape_i, qi, axes_i, exps_i,
                                                  inertia_i, state, attrs, nbrs, materials, shapes, box, dt, reports)
                    else:
                        # solved by the pair pass for both rows; its spring is already written
                        force = force + nbrs.pair_force[k, i]
                        torque = torque + nbrs.pair_torque[k, i]
                        if wp.static(friction):
                            if wp.length_sq(nbrs.spring[k, i]) > ft(0.0):
                                now = now | mask_bit(k)
                    continue
            touching, d, dist2, n, delta, fn, f, t, s_new, lever, mj, p = sphere_entry(
                k, i, xi, vi, wi, ri, mi, mat_i, density_i, same_params, state, attrs, nbrs, materials, box, rate, dt)
            if wp.static(report):
                if touching:
                    write_pair_report(k, i, delta, n, fn, f, lever, reports)
                continue
            if not touching:
                if wp.static(friction):
                    if spring_may_be_set(was, k):
                        if wp.length_sq(nbrs.spring[k, i]) > ft(0.0):
                            nbrs.spring[k, i] = vec3(ft(0.0))  # history dropped at separation
                continue
            if wp.static(cfg.deforming_cell):
                stiffness, damping = funcs.contact_stiffness_damping(fn, delta, mi * mj / (mi + mj), p)
                geometry = wp.cw_div(wp.cw_mul(wp.cw_mul(d, d), wp.cw_mul(d, d)), vec3(dist2))
                load_stress = load_stress + wp.cw_mul(d, f)
                load_stiffness = load_stiffness + stiffness * geometry
                load_damping = load_damping + damping * geometry
            if wp.static(friction):
                nbrs.spring[k, i] = s_new
                now = now | mask_bit(k)
            force = force + f
            torque = torque + t
        if wp.static(friction and not report):
            if now != was:
                nbrs.contact_mask[i] = now
        return force, torque, load_stress, load_stiffness, load_damping

    @wp.func
    def sweep_walls(force: vec3, torque: vec3, i: int, t_now: ft, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: ft,
                    mat_i: int, shape_i: int, qi: quat, axes_i: vec3, exps_i: vec3, inertia_i: vec3, walls: G.Walls,
                    materials: G.Materials, settings: G.Settings, outputs: G.StepOutputs, reports: G.Reports):
        # i against every plane: (force, torque) with the walls' added; the step updates springs,
        # mask and the specimen walls' loads, a report writes each wall
        was_wall = wp.uint32(0)
        now_wall = wp.uint32(0)
        if wp.static(friction and not report):
            was_wall = walls.contact_mask[i]
        for w in range(walls.normal.shape[0]):
            touching, n, delta, fn, f, t, s_new, lever = funcs.wall_touch(
                w, i, t_now, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, mat_i, walls.origin,
                walls.normal, walls.velocity, walls.material, walls.spring, materials.pair_params, settings.dt)
            if wp.static(report):
                zero = vec3(ft(0.0))
                reports.wall_overlap[w, i] = ft(0.0)
                reports.wall_normal_force[w, i] = ft(0.0)
                reports.wall_tangential_force[w, i] = zero
                reports.wall_lever[w, i] = zero
                if touching:
                    reports.wall_overlap[w, i] = delta
                    reports.wall_normal_force[w, i] = fn
                    reports.wall_tangential_force[w, i] = f + fn * n
                    reports.wall_lever[w, i] = lever
                continue
            if not touching:
                if wp.static(friction):
                    if spring_may_be_set(was_wall, w):
                        if wp.length_sq(walls.spring[w, i]) > ft(0.0):
                            walls.spring[w, i] = vec3(ft(0.0))
                continue
            if wp.static(friction):
                walls.spring[w, i] = s_new
                now_wall = now_wall | mask_bit(w)
            if wp.static(cfg.wall_loads):
                slot = walls.slot[w]
                if slot >= 0:
                    funcs.add_wall_load(outputs.wall_load, slot, fn, delta, mi,
                                        materials.pair_params[mat_i, walls.material[w]], settings.inverse_load_units)
            force = force + f
            torque = torque + t
        if wp.static(friction and not report):
            if now_wall != was_wall:
                walls.contact_mask[i] = now_wall
        return force, torque

    @wp.func
    def sweep_meshes(force: vec3, torque: vec3, i: int, t64: wp.float64, xi: vec3, vi: vec3, wi: vec3, ri: ft,
                     mi: ft, mat_i: int, shape_i: int, qi: quat, axes_i: vec3, exps_i: vec3, inertia_i: vec3,
                     walls: G.Walls, meshes: G.Meshes, materials: G.Materials, settings: G.Settings,
                     outputs: G.StepOutputs, reports: G.Reports):
        # i's mesh candidates: (force, torque) with the meshes' added; the step updates the history
        # slots (and asks for a rebuild once a mesh moved far), a report writes each candidate
        # (and the torque on i, for the mesh's moment: -(x_i - pivot) x f - torque)
        first_row = walls.normal.shape[0]  # the mesh slots' rows in walls.spring
        used = int(0)
        count = meshes.candidate_count[i]
        for k in range(count):
            if wp.static(report):
                reports.mesh_overlap[k, i] = ft(0.0)
            kept, n, delta, fn, f, t, s_new, lever, slot, key = funcs.mesh_candidate_contact(
                k, i, used, xi, qi, shape_i, axes_i, exps_i, ri, mi, inertia_i, vi, wi, mat_i, count,
                meshes.candidate, meshes.triangles, meshes.triangle_mesh, t64, meshes.center, meshes.velocity,
                meshes.angular_velocity, meshes.material, walls.spring, first_row, materials.pair_params, settings.dt)
            if not kept:
                continue
            if wp.static(report):
                if slot >= 0:
                    used = used | (1 << slot)
                reports.mesh_overlap[k, i] = delta
                reports.mesh_normal[k, i] = n
                reports.mesh_normal_force[k, i] = fn
                reports.mesh_tangential_force[k, i] = f + fn * n
                reports.mesh_lever[k, i] = lever
                reports.mesh_torque[k, i] = t
                continue
            if wp.static(friction):
                if slot >= 0:
                    walls.spring[first_row + slot, i] = s_new
                    walls.spring[first_row + MESH_SLOTS + slot, i] = key
                    used = used | (1 << slot)
            force = force + f
            torque = torque + t
        if wp.static(not report):
            if wp.static(friction):
                clear_slots(i, used, walls.spring, first_row)
            if wp.static(cfg.moving_meshes):
                if i == 0:
                    if mesh_travel_exceeds(t64 + wp.float64(settings.dt), meshes.rebuild_time, settings.mesh_trigger,
                                           meshes.velocity, meshes.angular_velocity, meshes.reach):
                        outputs.rebuild_flag[0] = 1
        return force, torque

    @wp.func
    def integrate(i: int, force: vec3, torque: vec3, xi: vec3, vi: vec3, wi: vec3, ri: ft, mi: ft, mat_i: int,
                  shape_i: int, qi: quat, inertia_i: vec3, box: vec3, rate: vec3, load_stress: vec3,
                  load_stiffness: vec3, load_damping: vec3, state: G.ParticleState, attrs: G.ParticleAttributes,
                  nbrs: G.Neighbors, materials: G.Materials, domain: G.Domain, settings: G.Settings,
                  block_step: int, out: G.ParticleState, outputs: G.StepOutputs):
        # The leapfrog update of i from its summed force and torque, its next state written to
        # ``out``; a non-finite result freezes the run, a move past the skin asks for a rebuild
        dt = settings.dt
        if wp.static(cfg.local_damping):
            force = funcs.local_damping(force, vi, settings.alpha_local)
            torque = funcs.local_damping(torque, wi, settings.alpha_local)
        v_new = vi + (dt / mi) * force
        w_new = wi + (dt / (ft(SPHERE_INERTIA_FACTOR) * mi * ri * ri)) * torque
        if wp.static(sq):
            q_new = qi
            momentum = inertia_i[0] * w_new  # a sphere's, for reports
            if shape_i >= 0:
                momentum = state.angular_momentum[i] + dt * torque
                q_new, w_new = sq_rotate(qi, momentum, inertia_i, dt)
            out.orientation[i] = q_new
            out.angular_momentum[i] = momentum
        if wp.static(cfg.fixed_particles):
            if materials.fixed[mat_i] != 0:  # held still: its loads were summed above, for reports
                v_new = vec3(ft(0.0))
                w_new = vec3(ft(0.0))
                if wp.static(sq):
                    out.orientation[i] = qi
                    out.angular_momentum[i] = vec3(ft(0.0))
        box_new = box
        if wp.static(cfg.deforming_cell):
            box_new = wp.cw_mul(box, vec3(ft(1.0)) + dt * rate)
            outputs.cell_load[0, i] = load_stress
            outputs.cell_load[1, i] = load_stiffness
            outputs.cell_load[2, i] = load_damping
        x_new = funcs.wrap_periodic(xi + dt * add_affine(v_new, rate, xi - domain.lo), domain.lo, box_new)
        if not (wp.isfinite(x_new) and wp.isfinite(v_new) and wp.isfinite(w_new)):
            wp.atomic_min(outputs.status, st.BAD_STEP, block_step)
            wp.atomic_min(outputs.status, st.BAD_PARTICLE, attrs.particle_id[i])
            outputs.status[st.FROZEN] = 1
        out.position[i] = x_new
        out.velocity[i] = v_new
        out.angular_velocity[i] = w_new
        if wp.static(packed):
            store_packed(out.packed, i, vec4(x_new[0], x_new[1], x_new[2], ri))
        if wp.static(packed_motion):
            store_packed(out.motion, 2 * i, vec4(v_new[0], v_new[1], v_new[2], w_new[0]))
            store_packed(out.motion, 2 * i + 1, vec4(w_new[1], w_new[2], ft(0.0), ft(0.0)))
        if moved_past_skin(x_new, nbrs.reference_position[i], domain.lo, box_new, domain.cell[2], domain.reach,
                           settings.half_skin_squared):
            outputs.rebuild_flag[0] = 1

    options = {"module": "unique", "enable_backward": False}
    if not report:
        options["grid_stride"] = not tuning.lean_launch
        if tuning.register_cap(ft):
            options["cuda_max_registers"] = tuning.register_cap(ft)
        if tuning.fast_math:
            options["module_options"] = {"fast_math": True}

    def sweep(state: G.ParticleState, attrs: G.ParticleAttributes, nbrs: G.Neighbors, walls: G.Walls,
              meshes: G.Meshes, materials: G.Materials, shapes: G.Shapes, domain: G.Domain, settings: G.Settings,
              block_step: int, out: G.ParticleState, outputs: G.StepOutputs, reports: G.Reports):
        # thread i: particle i's contacts (the step: and its next state; a report: per contact)
        i = wp.tid()
        if wp.static(not report):
            if outputs.status[st.FROZEN] != 0:
                return
            if wp.static(cfg.ghosts):
                if attrs.particle_id[i] >= settings.ghost_start:
                    carry_ghost(i, state, out)
                    return
        xi, vi, wi, ri, mat_i, density_i, mi, inertia_i, shape_i, qi, axes_i, exps_i = particle_body(
            i, state, attrs, materials, shapes)
        force = mi * settings.gravity
        if wp.static(cfg.external_force and not report):
            force = force + settings.external_force[attrs.particle_id[i]]
        torque = vec3(ft(0.0))
        box, rate = cell_now(domain.box_length, domain.cell)
        force, torque, load_stress, load_stiffness, load_damping = sweep_pairs(
            force, torque, i, xi, vi, wi, ri, mi, mat_i, density_i, shape_i, qi, axes_i, exps_i, inertia_i, state,
            attrs, nbrs, materials, shapes, box, rate, settings.dt, reports)
        t64 = (settings.clock[0] + wp.float64(block_step)) * wp.float64(settings.dt)
        force, torque = sweep_walls(force, torque, i, ft(t64), xi, vi, wi, ri, mi, mat_i, shape_i, qi, axes_i,
                                    exps_i, inertia_i, walls, materials, settings, outputs, reports)
        if wp.static(cfg.meshes):
            force, torque = sweep_meshes(force, torque, i, t64, xi, vi, wi, ri, mi, mat_i, shape_i, qi, axes_i,
                                         exps_i, inertia_i, walls, meshes, materials, settings, outputs, reports)
        if wp.static(not report):
            integrate(i, force, torque, xi, vi, wi, ri, mi, mat_i, shape_i, qi, inertia_i, box, rate, load_stress,
                      load_stiffness, load_damping, state, attrs, nbrs, materials, domain, settings, block_step, out,
                      outputs)

    return wp.kernel(sweep, name="evaluate_contacts" if report else "step", **options)


__all__ = ["step_kernels"]
