"""Warp kernels of the broad phase: cell keys, cell ranges, reordering, Verlet-list build.

The list is a full list (every pair appears in both particles' rows) so that forces are gathered
per particle without atomics. It is stored column-major, ``neighbor[k, i]``, so that on a GPU the
k-th entries of consecutive particles are adjacent in memory. Kernels with ``status`` and
``block_step`` arguments take part in the frozen-block protocol of :mod:`warpdem.status`.
"""


import functools

import warp as wp

from warpdem.contact.laws import make_minimum_image
from warpdem.contact.masks import mask_bit
from warpdem.engine import status as st


@functools.cache
def detection_kernels(ft, periodic: tuple, superquadrics: bool = False, deforming: bool = False,
                      touching_first: bool = False, rows_by_id: bool = False):
    """Kernels for one precision ``ft`` (wp.float32/64), periodicity (three bools), whether
    superquadric arrays (orientation, angular momentum, shape, contact warm starts) are carried,
    and whether the periodic cell deforms (its lengths then come from ``cell[0]`` on the device;
    the grid keeps its cell counts, each cell L / dims). ``touching_first``: each row lists the
    pairs touching at the rebuild (bounding spheres overlapping) before the others, so that the
    lanes of a GPU warp take their contact branches at the same entries (see engine/tuning.py).
    ``rows_by_id`` (instead): each row sorted by the partners' particle ids, so that a particle sums
    its contact forces in an order that does not depend on where the particles sit in memory."""
    if rows_by_id:
        touching_first = False
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)
    minimum_image = make_minimum_image(ft, periodic)

    @wp.func
    def cell_coord(x: ft, lo: ft, inv_cell: ft, dims: int, is_periodic: wp.bool):
        c = wp.clamp(wp.floor((x - lo) * inv_cell), ft(-1.0e9), ft(1.0e9))
        ci = int(c)
        if is_periodic:
            ci = ((ci % dims) + dims) % dims
        else:
            ci = wp.clamp(ci, 0, dims - 1)
        return ci

    @wp.func
    def cell_of(x: vec3, lo: vec3, inv_cell: vec3, dims: wp.vec3i):
        return wp.vec3i(
            cell_coord(x[0], lo[0], inv_cell[0], dims[0], wp.static(periodic[0])),
            cell_coord(x[1], lo[1], inv_cell[1], dims[1], wp.static(periodic[1])),
            cell_coord(x[2], lo[2], inv_cell[2], dims[2], wp.static(periodic[2])),
        )

    @wp.func
    def linear_cell(c: wp.vec3i, dims: wp.vec3i):
        return (c[2] * dims[1] + c[1]) * dims[0] + c[0]

    @wp.func
    def visit_range(c: int, dims: int, is_periodic: wp.bool):
        # Cells to visit along one axis, as (first offset, last offset); periodic axes with fewer
        # than three cells visit each cell exactly once.
        if is_periodic:
            if dims < 3:
                return -c, dims - 1 - c
            return -1, 1
        return wp.max(-1, -c), wp.min(1, dims - 1 - c)

    @wp.func
    def wrap(c: int, dims: int, is_periodic: wp.bool):
        if is_periodic:
            return ((c % dims) + dims) % dims
        return c

    @wp.func
    def current_inv_cell(grid_inv_cell: vec3, grid_dims: wp.vec3i, periodic_cell: wp.array(dtype=vec3)):
        if wp.static(deforming):
            length = periodic_cell[0]
            return vec3(ft(grid_dims[0]) / length[0], ft(grid_dims[1]) / length[1], ft(grid_dims[2]) / length[2])
        return grid_inv_cell

    @wp.kernel(module="unique", enable_backward=False)
    def compute_cell_keys(
        position: wp.array(dtype=vec3),
        grid_lo: vec3,
        grid_inv_cell: vec3,
        grid_dims: wp.vec3i,
        periodic_cell: wp.array(dtype=vec3),
        keys: wp.array(dtype=wp.int32),
        values: wp.array(dtype=wp.int32),
    ):
        i = wp.tid()
        inv_cell = current_inv_cell(grid_inv_cell, grid_dims, periodic_cell)
        keys[i] = linear_cell(cell_of(position[i], grid_lo, inv_cell, grid_dims), grid_dims)
        values[i] = i

    @wp.kernel(module="unique", enable_backward=False)
    def find_cell_ranges(
        sorted_keys: wp.array(dtype=wp.int32),
        count: int,
        cell_start: wp.array(dtype=wp.int32),
        cell_end: wp.array(dtype=wp.int32),
    ):
        q = wp.tid()
        c = sorted_keys[q]
        if q == 0 or sorted_keys[q - 1] != c:
            cell_start[c] = q
        if q == count - 1 or sorted_keys[q + 1] != c:
            cell_end[c] = q + 1

    @wp.kernel(module="unique", enable_backward=False)
    def gather_particles(
        order: wp.array(dtype=wp.int32),
        status: wp.array(dtype=wp.int32),
        position: wp.array(dtype=vec3),
        velocity: wp.array(dtype=vec3),
        angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat),
        angular_momentum: wp.array(dtype=vec3),
        radius: wp.array(dtype=ft),
        material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32),
        shape: wp.array(dtype=wp.int32),
        wall_spring: wp.array2d(dtype=vec3),
        wall_contact_mask: wp.array(dtype=wp.uint32),
        out_position: wp.array(dtype=vec3),
        out_velocity: wp.array(dtype=vec3),
        out_angular_velocity: wp.array(dtype=vec3),
        out_orientation: wp.array(dtype=quat),
        out_angular_momentum: wp.array(dtype=vec3),
        out_radius: wp.array(dtype=ft),
        out_material: wp.array(dtype=wp.int32),
        out_particle_id: wp.array(dtype=wp.int32),
        out_shape: wp.array(dtype=wp.int32),
        out_wall_spring: wp.array2d(dtype=vec3),
        out_wall_contact_mask: wp.array(dtype=wp.uint32),
    ):
        q = wp.tid()
        if status[st.FROZEN] != 0:
            return
        p = order[q]
        out_position[q] = position[p]
        out_velocity[q] = velocity[p]
        out_angular_velocity[q] = angular_velocity[p]
        out_radius[q] = radius[p]
        out_material[q] = material[p]
        out_particle_id[q] = particle_id[p]
        if wp.static(superquadrics):
            out_orientation[q] = orientation[p]
            out_angular_momentum[q] = angular_momentum[p]
            out_shape[q] = shape[p]
        for w in range(wall_spring.shape[0]):
            out_wall_spring[w, q] = wall_spring[w, p]
        out_wall_contact_mask[q] = wall_contact_mask[p]

    @wp.func
    def sort_row_by_id(q: int, count: int, particle_id: wp.array(dtype=wp.int32), row_key: wp.array(dtype=wp.int32),
                       keep_springs: wp.bool,
                       neighbor: wp.array2d(dtype=wp.int32), spring: wp.array2d(dtype=vec3),
                       warm_start: wp.array2d(dtype=vec3)):
        # insertion sort of row q's entries (and their springs, warm starts) by the partners' keys
        # (row_key[scene id]: the id in the whole scene); returns the row's contact mask for the new
        # positions (rows are short: ~10-30 entries)
        for k in range(1, count):
            j = neighbor[k, q]
            key = row_key[particle_id[j]]
            s = vec3(ft(0.0))
            warm = vec3(ft(0.0))
            if keep_springs:
                s = spring[k, q]
            if wp.static(superquadrics):
                warm = warm_start[k, q]
            m = int(k)
            while m > 0:  # (no `and` here: Warp evaluates both operands, the index would go negative)
                if row_key[particle_id[neighbor[m - 1, q]]] < key:
                    break
                neighbor[m, q] = neighbor[m - 1, q]
                if keep_springs:
                    spring[m, q] = spring[m - 1, q]
                if wp.static(superquadrics):
                    warm_start[m, q] = warm_start[m - 1, q]
                m -= 1
            neighbor[m, q] = j
            if keep_springs:
                spring[m, q] = s
            if wp.static(superquadrics):
                warm_start[m, q] = warm
        mask = wp.uint32(0)
        if keep_springs:
            for k in range(count):
                if wp.length_sq(spring[k, q]) > ft(0.0):
                    mask = mask | mask_bit(k)
        return mask

    @wp.kernel(module="unique", enable_backward=False)
    def build_neighbors(
        position: wp.array(dtype=vec3),  # sorted order (output of gather_particles)
        radius: wp.array(dtype=ft),
        particle_id: wp.array(dtype=wp.int32),
        cell_start: wp.array(dtype=wp.int32),
        cell_end: wp.array(dtype=wp.int32),
        grid_lo: vec3,
        grid_inv_cell: vec3,
        grid_dims: wp.vec3i,
        box_length: vec3,
        periodic_cell: wp.array(dtype=vec3),
        skin: ft,
        order: wp.array(dtype=wp.int32),
        old_count: wp.array(dtype=wp.int32),
        old_neighbor: wp.array2d(dtype=wp.int32),
        old_spring: wp.array2d(dtype=vec3),
        old_warm_start: wp.array2d(dtype=vec3),
        old_particle_id: wp.array(dtype=wp.int32),
        row_key: wp.array(dtype=wp.int32),
        keep_springs: wp.bool,
        block_step: int,
        status: wp.array(dtype=wp.int32),
        new_count: wp.array(dtype=wp.int32),
        new_neighbor: wp.array2d(dtype=wp.int32),
        new_spring: wp.array2d(dtype=vec3),
        new_warm_start: wp.array2d(dtype=vec3),
        new_contact_mask: wp.array(dtype=wp.uint32),
    ):
        q = wp.tid()
        if status[st.FROZEN] != 0:
            return
        capacity = new_neighbor.shape[0]
        mask = wp.uint32(0)
        xq = position[q]
        rq = radius[q]
        box = box_length
        if wp.static(deforming):
            box = periodic_cell[0]
        c = cell_of(xq, grid_lo, current_inv_cell(grid_inv_cell, grid_dims, periodic_cell), grid_dims)
        x0, x1 = visit_range(c[0], grid_dims[0], wp.static(periodic[0]))
        y0, y1 = visit_range(c[1], grid_dims[1], wp.static(periodic[1]))
        z0, z1 = visit_range(c[2], grid_dims[2], wp.static(periodic[2]))
        p_old = order[q]
        n_old = old_count[p_old]
        count = int(0)
        passes = int(1)
        if wp.static(touching_first):
            passes = 2  # pass 0: the touching pairs; pass 1: the rest within reach
        for phase in range(passes):
            for oz in range(z0, z1 + 1):
                for oy in range(y0, y1 + 1):
                    for ox in range(x0, x1 + 1):
                        cell = wp.vec3i(
                            wrap(c[0] + ox, grid_dims[0], wp.static(periodic[0])),
                            wrap(c[1] + oy, grid_dims[1], wp.static(periodic[1])),
                            wrap(c[2] + oz, grid_dims[2], wp.static(periodic[2])),
                        )
                        lc = linear_cell(cell, grid_dims)
                        for j in range(cell_start[lc], cell_end[lc]):
                            if j == q:
                                continue
                            d = minimum_image(position[j] - xq, box)
                            dist2 = wp.dot(d, d)
                            reach = rq + radius[j] + skin
                            if dist2 < reach * reach:
                                if wp.static(touching_first):
                                    touch = rq + radius[j]
                                    if int(dist2 < touch * touch) == phase:
                                        continue  # not this pass's kind
                                if count < capacity:
                                    new_neighbor[count, q] = j
                                    if keep_springs or wp.static(superquadrics):
                                        # carry this pair's history (tangential spring, superquadric
                                        # warm start) over from the old list
                                        s = vec3(ft(0.0))
                                        warm = vec3(ft(0.0))
                                        target = particle_id[j]
                                        for k in range(n_old):
                                            if old_particle_id[old_neighbor[k, p_old]] == target:
                                                if keep_springs:
                                                    s = old_spring[k, p_old]
                                                if wp.static(superquadrics):
                                                    warm = old_warm_start[k, p_old]
                                        if keep_springs:
                                            new_spring[count, q] = s
                                            if wp.length_sq(s) > ft(0.0):
                                                mask = mask | mask_bit(count)
                                        if wp.static(superquadrics):
                                            new_warm_start[count, q] = warm
                                count += 1
        if wp.static(rows_by_id):
            if count <= capacity:
                mask = sort_row_by_id(q, count, particle_id, row_key, keep_springs, new_neighbor, new_spring,
                                      new_warm_start)
        new_count[q] = count
        new_contact_mask[q] = mask
        if count > capacity:
            wp.atomic_max(status, st.OVERFLOW_NEED, count)
            wp.atomic_min(status, st.OVERFLOW_STEP, block_step)
            status[st.FROZEN] = 1

    @wp.kernel(module="unique", enable_backward=False)
    def commit_rebuild(
        status: wp.array(dtype=wp.int32),
        rebuild_flag: wp.array(dtype=wp.int32),
        keep_springs: wp.bool,
        periodic_cell: wp.array(dtype=vec3),
        sorted_position: wp.array(dtype=vec3),
        sorted_velocity: wp.array(dtype=vec3),
        sorted_angular_velocity: wp.array(dtype=vec3),
        sorted_orientation: wp.array(dtype=quat),
        sorted_angular_momentum: wp.array(dtype=vec3),
        sorted_radius: wp.array(dtype=ft),
        sorted_material: wp.array(dtype=wp.int32),
        sorted_particle_id: wp.array(dtype=wp.int32),
        sorted_shape: wp.array(dtype=wp.int32),
        sorted_wall_spring: wp.array2d(dtype=vec3),
        sorted_wall_contact_mask: wp.array(dtype=wp.uint32),
        new_count: wp.array(dtype=wp.int32),
        new_neighbor: wp.array2d(dtype=wp.int32),
        new_spring: wp.array2d(dtype=vec3),
        new_warm_start: wp.array2d(dtype=vec3),
        new_contact_mask: wp.array(dtype=wp.uint32),
        position: wp.array(dtype=vec3),
        velocity: wp.array(dtype=vec3),
        angular_velocity: wp.array(dtype=vec3),
        orientation: wp.array(dtype=quat),
        angular_momentum: wp.array(dtype=vec3),
        radius: wp.array(dtype=ft),
        material: wp.array(dtype=wp.int32),
        particle_id: wp.array(dtype=wp.int32),
        shape: wp.array(dtype=wp.int32),
        wall_spring: wp.array2d(dtype=vec3),
        wall_contact_mask: wp.array(dtype=wp.uint32),
        reference_position: wp.array(dtype=vec3),
        count: wp.array(dtype=wp.int32),
        neighbor: wp.array2d(dtype=wp.int32),
        spring: wp.array2d(dtype=vec3),
        warm_start: wp.array2d(dtype=vec3),
        pair_gap: wp.array2d(dtype=ft),
        contact_mask: wp.array(dtype=wp.uint32),
    ):
        # The new order and list replace the old ones only when the build did not overflow, so an
        # overflow leaves a consistent (old) state for the host to regrow from.
        q = wp.tid()
        if status[st.FROZEN] != 0:
            return
        x = sorted_position[q]
        position[q] = x
        reference_position[q] = x
        if wp.static(deforming):
            if q == 0:
                periodic_cell[2] = periodic_cell[0]  # the lengths the reference positions belong to
        velocity[q] = sorted_velocity[q]
        angular_velocity[q] = sorted_angular_velocity[q]
        radius[q] = sorted_radius[q]
        material[q] = sorted_material[q]
        particle_id[q] = sorted_particle_id[q]
        if wp.static(superquadrics):
            orientation[q] = sorted_orientation[q]
            angular_momentum[q] = sorted_angular_momentum[q]
            shape[q] = sorted_shape[q]
        for w in range(wall_spring.shape[0]):
            wall_spring[w, q] = sorted_wall_spring[w, q]
        wall_contact_mask[q] = sorted_wall_contact_mask[q]
        contact_mask[q] = new_contact_mask[q]
        n = new_count[q]
        count[q] = n
        for k in range(n):
            neighbor[k, q] = new_neighbor[k, q]
            if keep_springs:
                spring[k, q] = new_spring[k, q]
            if wp.static(superquadrics):
                warm_start[k, q] = new_warm_start[k, q]
                pair_gap[k, q] = ft(0.0)  # the entries changed: solve every pair once
        if q == 0:
            rebuild_flag[0] = 0
            status[st.REBUILD_COUNT] = status[st.REBUILD_COUNT] + 1

    return compute_cell_keys, find_cell_ranges, gather_particles, build_neighbors, commit_rebuild
