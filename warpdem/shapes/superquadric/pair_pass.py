"""The superquadric pair pass: each pair with a superquadric solved once per step, before the
step kernel (which then only sums the forces the pass wrote for both rows).

Each such pair is solved by the entry of its lower-id particle (``row_key``: the id in the whole
scene, so that one rank's part of a scene solves a pair as the whole scene does), which writes the force, torque,
spring and warm start of both rows (j's entry for i found by a search of j's row); other
entries write other slots, so there is no race and the result does not depend on the order the
pairs are solved in. A pair found apart keeps a lower bound of its distance in ``pair_gap``
(bounding spheres, or the midway gauge) and is skipped until its motion could have used the gap
up; a rebuild zeroes the gaps, so every entry of a new list is solved once.

Two layouts of the same per-entry work (:func:`make_superquadric_pass`):
- GPU: ``select`` (one thread per list entry) appends the entries to solve this step to a
  compacted work list, then ``solve_listed`` runs one solve per thread over that list, so every
  lane of a warp has a solve (with one thread per entry most lanes of a warp held an entry that
  needed none: the other side of a pair, a pair known apart, an empty slot);
- CPU: ``solve_rows``, one thread per row taking its entries in turn (no lanes to fill).

``StepTuning.split_pair_solve`` runs the GPU layout's solve as two kernels instead
(``midway_listed``, then ``finish_listed`` over the pairs that overlap at their midway point);
measured on an H100 it buys nothing (docs/performance.md), so it is off.
"""

import functools
from collections import namedtuple

import warp as wp

from warpdem.constants import PAIR_PARAM_COUNT
from warpdem.contact.funcs import make_contact_funcs
from warpdem.contact.laws import KernelConfig, make_minimum_image
from warpdem.engine import status as st
from warpdem.engine.tuning import StepTuning
from warpdem.shapes.superquadric.contact import make_superquadric_geometry

SuperquadricPass = namedtuple("SuperquadricPass", "reset select solve_listed solve_rows midway_listed finish_listed")


@functools.cache
def make_superquadric_pass(cfg: KernelConfig, tuning: StepTuning = StepTuning()) -> SuperquadricPass:
    """The kernels of the pair pass for one configuration (see the module docstring);
    ``tuning.pair_max_registers`` caps the registers of the solve on CUDA."""
    ft = cfg.float_type
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    minimum_image = make_minimum_image(ft, cfg.periodic)
    funcs = make_contact_funcs(cfg)
    superquadric_body, superquadric_pair = funcs.superquadric_body, funcs.superquadric_pair
    inscribed_gap = make_superquadric_geometry(ft, cfg.ellipsoids_only).inscribed_gap

    @wp.func
    def needs_solve(k: int, i: int, id_i: int, sphere_i: wp.bool, vi: vec3, wi: vec3, ri: ft, dt: ft,
                    velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
                    radius: wp.array(dtype=ft), particle_id: wp.array(dtype=wp.int32),
                    row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
                    neighbor: wp.array2d(dtype=wp.int32), pair_gap: wp.array2d(dtype=ft)):
        # Whether entry k of row i is solved this step: a pair with a superquadric, seen from its
        # lower id, not known to be apart. A pair known apart by `gap` (its forces and springs
        # were written as zero then) takes off twice the most any surface point moved in the
        # last step and is skipped.
        j = neighbor[k, i]
        if (sphere_i and shape[j] < 0) or row_key[particle_id[j]] < id_i:
            return False
        gap = pair_gap[k, i]
        if gap > ft(0.0):
            speed = wp.length(velocity[j] - vi) + wp.length(wi) * ri + wp.length(angular_velocity[j]) * radius[j]
            pair_gap[k, i] = gap - ft(2.0) * dt * speed
            return False
        return True

    @wp.func
    def entry_pair(k: int, i: int, position: wp.array(dtype=vec3), radius: wp.array(dtype=ft),
                   neighbor_count: wp.array(dtype=wp.int32), neighbor: wp.array2d(dtype=wp.int32), box_length: vec3):
        # Entry k of row i: (j, j's entry for i or -1, d = x_j - x_i, the bounding spheres' gap [m])
        j = neighbor[k, i]
        back = int(-1)
        for m in range(neighbor_count[j]):
            if neighbor[m, j] == i:
                back = m
        d = minimum_image(position[j] - position[i], box_length)
        return j, back, d, wp.length(d) - (radius[i] + radius[j])

    @wp.func
    def write_warm(k: int, i: int, j: int, back: int, warm: vec3, converged: wp.bool,
                   warm_start: wp.array2d(dtype=vec3), status: wp.array(dtype=wp.int32)):
        warm_start[k, i] = warm
        if back >= 0:
            warm_start[back, j] = warm
        if not converged:
            wp.atomic_add(status, st.NONCONVERGED, 1)

    @wp.func
    def write_results(k: int, i: int, j: int, back: int, gap: ft, f: vec3, t: vec3, t_j: vec3, s_new: vec3,
                      spring: wp.array2d(dtype=vec3), pair_gap: wp.array2d(dtype=ft),
                      pair_force: wp.array2d(dtype=vec3), pair_torque: wp.array2d(dtype=vec3)):
        # Both rows' results of one solved pair: i's gap, force, torque, spring; j's opposites
        pair_gap[k, i] = gap
        if wp.static(cfg.friction):
            spring[k, i] = s_new
            if back >= 0:
                spring[back, j] = -s_new
        pair_force[k, i] = f
        pair_torque[k, i] = t
        if back >= 0:
            pair_force[back, j] = -f
            pair_torque[back, j] = t_j

    @wp.func
    def solve_entry(
        k: int, i: int,
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat), radius: wp.array(dtype=ft), material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32), neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3), warm_start: wp.array2d(dtype=vec3), pair_params: wp.array2d(dtype=params_t),
        material_density: wp.array(dtype=ft), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3),
        box_length: vec3, dt: ft, status: wp.array(dtype=wp.int32),
        pair_gap: wp.array2d(dtype=ft), pair_force: wp.array2d(dtype=vec3), pair_torque: wp.array2d(dtype=vec3),
    ):
        # Solve entry k of row i and write both rows' results.
        j, back, d, gap = entry_pair(k, i, position, radius, neighbor_count, neighbor, box_length)
        zero = vec3(ft(0.0))
        f = zero
        t = zero
        t_j = zero
        s_new = zero
        if gap < ft(0.0):
            mat_i = material[i]
            ri = radius[i]
            shape_i, mi, inertia_i, qi, axes_i, exps_i = superquadric_body(
                i, ri, material_density[mat_i], shape, orientation, shape_half_axes, shape_exponents, shape_volume,
                shape_inertia)
            s = zero
            if wp.static(cfg.friction):
                s = spring[k, i]
            touching, n, delta, fn, f_i, t_i, t_ji, s_i, warm, lever, evaluations, converged = superquadric_pair(
                d, row_key[particle_id[i]], row_key[particle_id[j]], material[j], qi, shape_i, axes_i, exps_i, ri,
                mi, inertia_i, velocity[i], angular_velocity[i], orientation[j], shape[j], radius[j], velocity[j],
                angular_velocity[j], s, warm_start[k, i],
                pair_params[mat_i, material[j]], material_density, shape_half_axes, shape_exponents, shape_volume,
                shape_inertia, dt,
            )
            write_warm(k, i, j, back, warm, converged, warm_start, status)
            gap = -delta  # apart: a lower bound of the distance (0 if unknown)
            if touching:
                gap = ft(0.0)
                f = f_i
                t = t_i
                t_j = t_ji
                s_new = s_i
        write_results(k, i, j, back, gap, f, t, t_j, s_new, spring, pair_gap, pair_force, pair_torque)

    @wp.kernel(module="unique", enable_backward=False)
    def reset(work_count: wp.array(dtype=wp.int32)):
        work_count[0] = 0  # and the split solve's finish count (entry 1)
        work_count[1] = 0

    @wp.kernel(module="unique", enable_backward=False)
    def select(
        velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3), radius: wp.array(dtype=ft),
        particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32), neighbor: wp.array2d(dtype=wp.int32), dt: ft,
        status: wp.array(dtype=wp.int32), pair_gap: wp.array2d(dtype=ft),
        work: wp.array(dtype=wp.vec2i), work_count: wp.array(dtype=wp.int32),
    ):
        # thread (k, i): entry k of row i, appended to the work list if it is solved this step
        k, i = wp.tid()
        if status[st.FROZEN] != 0 or k >= neighbor_count[i]:
            return
        if needs_solve(k, i, row_key[particle_id[i]], shape[i] < 0, velocity[i], angular_velocity[i], radius[i], dt,
                       velocity, angular_velocity, radius, particle_id, row_key, shape, neighbor, pair_gap):
            work[wp.atomic_add(work_count, 0, 1)] = wp.vec2i(k, i)

    solve_options = {"module": "unique", "enable_backward": False}
    if tuning.pair_max_registers > 0:
        solve_options["cuda_max_registers"] = tuning.pair_max_registers

    @wp.kernel(**solve_options)
    def solve_listed(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat), radius: wp.array(dtype=ft), material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32), neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3), warm_start: wp.array2d(dtype=vec3), pair_params: wp.array2d(dtype=params_t),
        material_density: wp.array(dtype=ft), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3),
        box_length: vec3, dt: ft, status: wp.array(dtype=wp.int32), work: wp.array(dtype=wp.vec2i),
        work_count: wp.array(dtype=wp.int32),
        pair_gap: wp.array2d(dtype=ft), pair_force: wp.array2d(dtype=vec3), pair_torque: wp.array2d(dtype=vec3),
    ):
        # thread w: the w-th entry of the work list (launched over the list's capacity; the
        # threads past this step's count return at once, whole warps of them)
        w = wp.tid()
        if w >= work_count[0]:
            return
        entry = work[w]
        solve_entry(entry[0], entry[1], position, velocity, angular_velocity, orientation, radius, material,
                    particle_id, row_key, shape, neighbor_count, neighbor, spring, warm_start, pair_params,
                    material_density, shape_half_axes, shape_exponents, shape_volume, shape_inertia, box_length, dt,
                    status, pair_gap, pair_force, pair_torque)

    @wp.kernel(module="unique", enable_backward=False)
    def solve_rows(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat), radius: wp.array(dtype=ft), material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32), neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3), warm_start: wp.array2d(dtype=vec3), pair_params: wp.array2d(dtype=params_t),
        material_density: wp.array(dtype=ft), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3),
        box_length: vec3, dt: ft, status: wp.array(dtype=wp.int32), entry_stride: int,
        pair_gap: wp.array2d(dtype=ft), pair_force: wp.array2d(dtype=vec3), pair_torque: wp.array2d(dtype=vec3),
    ):
        # thread (first, i) takes entries first, first + entry_stride, ... of row i (the CPU
        # layout: entry_stride = 1, the whole row; several threads per row in the tests)
        first, i = wp.tid()
        if status[st.FROZEN] != 0:
            return
        id_i = row_key[particle_id[i]]
        sphere_i = shape[i] < 0
        vi = velocity[i]
        wi = angular_velocity[i]
        ri = radius[i]
        for k in range(first, neighbor_count[i], entry_stride):
            if needs_solve(k, i, id_i, sphere_i, vi, wi, ri, dt, velocity, angular_velocity, radius, particle_id,
                           row_key, shape, neighbor, pair_gap):
                solve_entry(k, i, position, velocity, angular_velocity, orientation, radius, material, particle_id,
                            row_key, shape, neighbor_count, neighbor, spring, warm_start, pair_params, material_density,
                            shape_half_axes, shape_exponents, shape_volume, shape_inertia, box_length, dt, status,
                            pair_gap, pair_force, pair_torque)

    @wp.kernel(**solve_options)
    def midway_listed(
        position: wp.array(dtype=vec3), orientation: wp.array(dtype=quat), radius: wp.array(dtype=ft),
        particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
        neighbor_count: wp.array(dtype=wp.int32), neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3), warm_start: wp.array2d(dtype=vec3), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), box_length: vec3, status: wp.array(dtype=wp.int32),
        work: wp.array(dtype=wp.vec2i), work_count: wp.array(dtype=wp.int32),
        pair_gap: wp.array2d(dtype=ft), pair_force: wp.array2d(dtype=vec3), pair_torque: wp.array2d(dtype=vec3),
        finish_work: wp.array(dtype=wp.vec2i), finish_count: wp.array(dtype=wp.int32),
        midway_point: wp.array(dtype=vec3), midway_normal: wp.array(dtype=vec3),
    ):
        # Split solve, stage 1 (thread w: the w-th entry of the work list): the midway point. A
        # pair apart at it (or by its bounding spheres) gets its results here; one that overlaps
        # there is appended to finish_work as (w, j's entry for i), its point and normal kept.
        w = wp.tid()
        if w >= work_count[0]:
            return
        entry = work[w]
        k = entry[0]
        i = entry[1]
        j, back, d, gap = entry_pair(k, i, position, radius, neighbor_count, neighbor, box_length)
        if gap < ft(0.0):
            shape_i = shape[i]
            x_mid, n_mid, g, evaluations, converged = funcs.superquadric_midway(
                d, row_key[particle_id[i]], row_key[particle_id[j]], orientation[i], shape_i,
                funcs.shape_of(shape_i, shape_half_axes), funcs.shape_of(shape_i, shape_exponents), radius[i],
                orientation[j], shape[j], radius[j], warm_start[k, i], shape_half_axes, shape_exponents)
            warm = vec3(ft(0.0))  # as superquadric_contact.pair_finish: an unconverged point is not kept
            if converged:
                warm = x_mid
            write_warm(k, i, j, back, warm, converged, warm_start, status)
            if g < ft(1.0):
                midway_point[w] = x_mid
                midway_normal[w] = n_mid
                finish_work[wp.atomic_add(finish_count, 0, 1)] = wp.vec2i(w, back)
                return
            gap = inscribed_gap(g, converged, shape_i, funcs.shape_of(shape_i, shape_half_axes), radius[i], shape[j],
                                funcs.shape_of(shape[j], shape_half_axes), radius[j])
        zero = vec3(ft(0.0))
        write_results(k, i, j, back, gap, zero, zero, zero, zero, spring, pair_gap, pair_force, pair_torque)

    @wp.kernel(**solve_options)
    def finish_listed(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat), radius: wp.array(dtype=ft), material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32), shape: wp.array(dtype=wp.int32),
        neighbor: wp.array2d(dtype=wp.int32), spring: wp.array2d(dtype=vec3), pair_params: wp.array2d(dtype=params_t),
        material_density: wp.array(dtype=ft), shape_half_axes: wp.array(dtype=vec3),
        shape_exponents: wp.array(dtype=vec3), shape_volume: wp.array(dtype=ft), shape_inertia: wp.array(dtype=vec3),
        box_length: vec3, dt: ft, work: wp.array(dtype=wp.vec2i), finish_work: wp.array(dtype=wp.vec2i),
        finish_count: wp.array(dtype=wp.int32), midway_point: wp.array(dtype=vec3),
        midway_normal: wp.array(dtype=vec3),
        pair_gap: wp.array2d(dtype=ft), pair_force: wp.array2d(dtype=vec3), pair_torque: wp.array2d(dtype=vec3),
    ):
        # Split solve, stage 2 (thread f: the f-th pair overlapping at its midway point): the
        # normal polish and the contact law (warm start and convergence were written by stage 1)
        f_index = wp.tid()
        if f_index >= finish_count[0]:
            return
        item = finish_work[f_index]
        w = item[0]
        back = item[1]
        entry = work[w]
        k = entry[0]
        i = entry[1]
        j = neighbor[k, i]
        d = minimum_image(position[j] - position[i], box_length)
        mat_i = material[i]
        ri = radius[i]
        shape_i, mi, inertia_i, qi, axes_i, exps_i = superquadric_body(
            i, ri, material_density[mat_i], shape, orientation, shape_half_axes, shape_exponents, shape_volume,
            shape_inertia)
        zero = vec3(ft(0.0))
        s = zero
        if wp.static(cfg.friction):
            s = spring[k, i]
        # g = 0 < 1 (the pair overlaps at its midway point); evaluations and convergence are not used
        touching, n, delta, fn, f_i, t_i, t_ji, s_i, unused_warm, lever, evaluations, unused_converged = (
            funcs.superquadric_finish(
                d, row_key[particle_id[i]], row_key[particle_id[j]], material[j], qi, shape_i, axes_i, exps_i, ri,
                mi, inertia_i, velocity[i], angular_velocity[i], orientation[j], shape[j], radius[j], velocity[j],
                angular_velocity[j], s, pair_params[mat_i, material[j]], material_density, shape_half_axes,
                shape_exponents, shape_volume, shape_inertia, dt, midway_point[w], midway_normal[w], ft(0.0), 0, True))
        if touching:
            write_results(k, i, j, back, ft(0.0), f_i, t_i, t_ji, s_i, spring, pair_gap, pair_force, pair_torque)
        else:
            write_results(k, i, j, back, -delta, zero, zero, zero, zero, spring, pair_gap, pair_force, pair_torque)

    return SuperquadricPass(reset, select, solve_listed, solve_rows, midway_listed, finish_listed)


__all__ = ["SuperquadricPass", "make_superquadric_pass"]
