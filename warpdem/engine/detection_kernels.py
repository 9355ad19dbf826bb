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
from warpdem.engine.groups import kernel_groups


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
    G = kernel_groups(ft)
    vec3 = wp.types.vector(3, ft)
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

    @wp.func
    def copy_particle(to: int, source: int, state: G.ParticleState, attrs: G.ParticleAttributes, walls: G.Walls,
                      state_to: G.ParticleState, attrs_to: G.ParticleAttributes, walls_to: G.Walls):
        # particle ``source`` of (state, attrs, walls' springs and mask) to row ``to`` of the others
        state_to.position[to] = state.position[source]
        state_to.velocity[to] = state.velocity[source]
        state_to.angular_velocity[to] = state.angular_velocity[source]
        attrs_to.radius[to] = attrs.radius[source]
        attrs_to.material[to] = attrs.material[source]
        attrs_to.particle_id[to] = attrs.particle_id[source]
        if wp.static(superquadrics):
            state_to.orientation[to] = state.orientation[source]
            state_to.angular_momentum[to] = state.angular_momentum[source]
            attrs_to.shape[to] = attrs.shape[source]
        for w in range(walls.spring.shape[0]):
            walls_to.spring[w, to] = walls.spring[w, source]
        walls_to.contact_mask[to] = walls.contact_mask[source]

    @wp.kernel(module="unique", enable_backward=False)
    def gather_particles(order: wp.array(dtype=wp.int32), outputs: G.StepOutputs, state: G.ParticleState,
                         attrs: G.ParticleAttributes, walls: G.Walls, sorted_state: G.ParticleState,
                         sorted_attrs: G.ParticleAttributes, sorted_walls: G.Walls):
        # row q of the sorted copies: particle order[q]
        q = wp.tid()
        if outputs.status[st.FROZEN] != 0:
            return
        copy_particle(q, order[q], state, attrs, walls, sorted_state, sorted_attrs, sorted_walls)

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
    def commit_rebuild(keep_springs: wp.bool, domain: G.Domain, outputs: G.StepOutputs,
                       sorted_state: G.ParticleState, sorted_attrs: G.ParticleAttributes, sorted_walls: G.Walls,
                       new_nbrs: G.Neighbors, state: G.ParticleState, attrs: G.ParticleAttributes, walls: G.Walls,
                       nbrs: G.Neighbors):
        # The new order and list replace the old ones only when the build did not overflow, so an
        # overflow leaves a consistent (old) state for the host to regrow from.
        q = wp.tid()
        if outputs.status[st.FROZEN] != 0:
            return
        copy_particle(q, q, sorted_state, sorted_attrs, sorted_walls, state, attrs, walls)
        nbrs.reference_position[q] = sorted_state.position[q]
        if wp.static(deforming):
            if q == 0:
                domain.cell[2] = domain.cell[0]  # the lengths the reference positions belong to
        nbrs.contact_mask[q] = new_nbrs.contact_mask[q]
        n = new_nbrs.count[q]
        nbrs.count[q] = n
        for k in range(n):
            nbrs.neighbor[k, q] = new_nbrs.neighbor[k, q]
            if keep_springs:
                nbrs.spring[k, q] = new_nbrs.spring[k, q]
            if wp.static(superquadrics):
                nbrs.warm_start[k, q] = new_nbrs.warm_start[k, q]
                nbrs.pair_gap[k, q] = ft(0.0)  # the entries changed: solve every pair once
        if q == 0:
            outputs.rebuild_flag[0] = 0
            outputs.status[st.REBUILD_COUNT] = outputs.status[st.REBUILD_COUNT] + 1

    return compute_cell_keys, find_cell_ranges, gather_particles, build_neighbors, commit_rebuild
