"""Triangle-mesh walls on the device: poses, candidate triangles per particle, contacts with history.

A mesh is rigid; at time t it is placed by x = P(t) + R(t) (X - c), with X its corners at t = 0,
pivot P(t) = c + v t and R(t) the turn by |w| t about w. Contacts are computed in the mesh's own
frame (the particle taken there by X = c + R^T (x - P)), so the triangles never move in memory and
a mesh's BVH is built once.

Broad phase: at each neighbour-list rebuild, each particle lists the triangles within r + skin of
its centre (a query of the mesh's Warp BVH, then the exact distance), in ``candidate[k, i]``. The
list stays valid while the particle moved less than skin / 2 (the list's own trigger) and every
mesh moved less than skin / 2: the step raises the rebuild flag when a mesh's largest travel since
the rebuild, (|v| + |w| reach) (t - t_rebuild), would pass it.

Narrow phase per step: each candidate closer than r is a contact unless another candidate triangle
of the same mesh masks it (``mesh_contact.keep_contact``: one contact per touch on flat and convex
regions, one per face in a concave corner); each kept contact goes through the wall law with the
mesh's surface velocity at the contact point.

Tangential history: ``MESH_SLOTS`` slots per particle, rows ``first_row ..`` of the wall-spring
array (springs, then the contact normals they belong to), so they move with their particle when the
list reorders particles. A contact takes the spring of last step's slot whose normal is within 45
degrees of its own (so the history follows a sphere rolling across a triangle edge, where the
triangle changes but the contact does not), else a free slot; slots no contact took are cleared.
"""

import functools

import warp as wp

from warpdem.engine import status as st
from warpdem.shapes.superquadric.triangle import make_superquadric_triangle
from warpdem.walls.mesh.geometry import make_mesh_contact

MESH_SLOTS = 4  # mesh contacts per particle with tangential history (more touch without history)
MATCH_COS = 0.7071  # cos 45 deg: a contact inherits the spring of a slot whose normal is this close
INITIAL_MESH_CAPACITY = 8  # candidate triangles per particle; the list regrows when full
KEEP_RELATIVE_TOLERANCE = 1.0e-6  # of the radius: "the same point" in the keep rule
ROUNDING = {wp.float32: 4.0 * 1.19e-7, wp.float64: 4.0 * 2.2e-16}  # of |x|: coordinates' rounding


@functools.cache
def make_mesh_pose(ft, moving: bool):
    """(mesh_pose, to_body, to_world) Warp functions for float type ``ft``."""
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)

    @wp.func
    def mesh_pose(m: int, t: wp.float64, center: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3),
                  angular_velocity: wp.array(dtype=vec3)):
        # (rotation, pivot [m]) of mesh m at time t [s]
        pivot = center[m] + ft(t) * velocity[m]
        q = wp.quat_identity(dtype=ft)
        if wp.static(moving):
            w = angular_velocity[m]
            wd = wp.vec3d(wp.float64(w[0]), wp.float64(w[1]), wp.float64(w[2]))
            rate = wp.length(wd)
            if rate > wp.float64(0.0):
                qd = wp.quat_from_axis_angle(wd / rate, rate * t)
                q = quat(ft(qd[0]), ft(qd[1]), ft(qd[2]), ft(qd[3]))
        return q, pivot

    @wp.func
    def to_body(x: vec3, q: quat, pivot: vec3, center: vec3):
        if wp.static(moving):
            return center + wp.quat_rotate_inv(q, x - pivot)
        return x

    @wp.func
    def to_world(v: vec3, q: quat):
        # a direction from the mesh's frame
        if wp.static(moving):
            return wp.quat_rotate(q, v)
        return v

    @wp.func
    def point_to_world(x: vec3, q: quat, pivot: vec3, center: vec3):
        if wp.static(moving):
            return pivot + wp.quat_rotate(q, x - center)
        return x

    @wp.func
    def orientation_to_body(orientation: quat, q: quat):
        # a particle's orientation (body to space) as seen in the mesh's frame
        if wp.static(moving):
            return wp.mul(wp.quat_inverse(q), orientation)
        return orientation

    return mesh_pose, to_body, to_world, point_to_world, orientation_to_body


@functools.cache
def mesh_candidate_kernel(ft, moving: bool):
    """The rebuild's kernel that lists each particle's candidate triangles (sorted order)."""
    vec3 = wp.types.vector(3, ft)
    mesh_pose, to_body, unused_to_world, unused_point, unused_orientation = make_mesh_pose(ft, moving)
    unused_closest, distance_to_triangle, unused_keep = make_mesh_contact(ft)

    @wp.kernel(module="unique", enable_backward=False)
    def build_mesh_candidates(
        position: wp.array(dtype=vec3),
        radius: wp.array(dtype=ft),
        skin: ft,
        mesh_ids: wp.array(dtype=wp.uint64),
        mesh_first_triangle: wp.array(dtype=wp.int32),
        mesh_triangles: wp.array2d(dtype=vec3),
        mesh_center: wp.array(dtype=vec3),
        mesh_velocity: wp.array(dtype=vec3),
        mesh_angular_velocity: wp.array(dtype=vec3),
        clock: wp.array(dtype=wp.float64),
        dt: ft,
        block_step: int,
        status: wp.array(dtype=wp.int32),
        candidate_count: wp.array(dtype=wp.int32),
        candidate: wp.array2d(dtype=wp.int32),
        rebuild_time: wp.array(dtype=wp.float64),
    ):
        i = wp.tid()
        if status[st.FROZEN] != 0:
            return
        t = (clock[0] + wp.float64(block_step)) * wp.float64(dt)
        if i == 0:
            rebuild_time[0] = t
        capacity = candidate.shape[0]
        reach = radius[i] + skin
        count = int(0)
        for m in range(mesh_ids.shape[0]):
            q, pivot = mesh_pose(m, t, mesh_center, mesh_velocity, mesh_angular_velocity)
            xb = to_body(position[i], q, pivot, mesh_center[m])
            # the BVH holds float32 corners: the box is padded by their rounding
            pad = float(reach) + 1.0e-6 * (wp.abs(float(xb[0])) + wp.abs(float(xb[1])) + wp.abs(float(xb[2])) + float(reach))
            centre = wp.vec3(float(xb[0]), float(xb[1]), float(xb[2]))
            query = wp.mesh_query_aabb(mesh_ids[m], centre - wp.vec3(pad), centre + wp.vec3(pad))
            face = int(0)
            while wp.mesh_query_aabb_next(query, face):
                g = mesh_first_triangle[m] + face
                if distance_to_triangle(xb, mesh_triangles[g, 0], mesh_triangles[g, 1], mesh_triangles[g, 2]) < reach:
                    if count < capacity:
                        candidate[count, i] = g
                    count += 1
        candidate_count[i] = count
        if count > capacity:
            wp.atomic_max(status, st.MESH_OVERFLOW_NEED, count)
            wp.atomic_min(status, st.OVERFLOW_STEP, block_step)
            status[st.FROZEN] = 1

    return build_mesh_candidates


@functools.cache
def make_mesh_contacts(ft, moving: bool):
    """(mesh_touch, superquadric_mesh_touch, match_slot, clear_slots, travel_exceeds) Warp functions for
    the step and evaluate kernels."""
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)
    mesh_pose, to_body, to_world, point_to_world, orientation_to_body = make_mesh_pose(ft, moving)
    closest_point_on_triangle, distance_to_triangle, keep_contact = make_mesh_contact(ft)
    triangle_contact = make_superquadric_triangle(ft)
    rounding = ROUNDING[ft]

    @wp.func
    def mesh_touch(
        k: int, i: int, xi: vec3, ri: ft, count: int, candidate: wp.array2d(dtype=wp.int32),
        mesh_triangles: wp.array2d(dtype=vec3), triangle_mesh: wp.array(dtype=wp.int32), t: wp.float64,
        mesh_center: wp.array(dtype=vec3), mesh_velocity: wp.array(dtype=vec3),
        mesh_angular_velocity: wp.array(dtype=vec3),
    ):
        # Candidate k of particle i: (a kept contact, unit normal from the surface to the centre,
        # distance [m], the surface's velocity at the contact point [m/s], mesh index)
        g = candidate[k, i]
        m = triangle_mesh[g]
        q, pivot = mesh_pose(m, t, mesh_center, mesh_velocity, mesh_angular_velocity)
        xb = to_body(xi, q, pivot, mesh_center[m])
        a = mesh_triangles[g, 0]
        b = mesh_triangles[g, 1]
        c = mesh_triangles[g, 2]
        qb, feature = closest_point_on_triangle(xb, a, b, c)
        gap = xb - qb
        d = wp.length(gap)
        kept = d < ri
        if kept:
            size = wp.max(wp.max(wp.abs(xb[0]), wp.abs(xb[1])), wp.abs(xb[2])) + ri
            tolerance = ft(KEEP_RELATIVE_TOLERANCE) * ri + ft(rounding) * size
            for k2 in range(count):
                g2 = candidate[k2, i]
                if k2 != k and triangle_mesh[g2] == m:
                    a2 = mesh_triangles[g2, 0]
                    b2 = mesh_triangles[g2, 1]
                    c2 = mesh_triangles[g2, 2]
                    q2, feature2 = closest_point_on_triangle(xb, a2, b2, c2)
                    if wp.length_sq(xb - q2) < ri * ri:
                        if not keep_contact(g, qb, a, b, c, g2, q2, a2, b2, c2, tolerance):
                            kept = False
        normal_body = wp.normalize(wp.cross(b - a, c - a))  # centre on the triangle: its face normal
        if d > ft(0.0):
            normal_body = gap / d
        normal = to_world(normal_body, q)
        point = xi - d * normal
        surface_velocity = mesh_velocity[m] + wp.cross(mesh_angular_velocity[m], point - pivot)
        return kept, normal, d, surface_velocity, m

    @wp.func
    def superquadric_mesh_touch(
        k: int, i: int, xi: vec3, qi: quat, shape_i: int, axes_i: vec3, exps_i: vec3, ri: ft, count: int,
        candidate: wp.array2d(dtype=wp.int32), mesh_triangles: wp.array2d(dtype=vec3),
        triangle_mesh: wp.array(dtype=wp.int32), t: wp.float64, mesh_center: wp.array(dtype=vec3),
        mesh_velocity: wp.array(dtype=vec3), mesh_angular_velocity: wp.array(dtype=vec3),
    ):
        # Candidate k of superquadric i (bounding radius ri): (a kept contact, unit normal from the
        # particle to the triangle, overlap [m], support point [m], its shape operator, the
        # surface's velocity at the contact point [m/s], mesh index); superquadric_mesh's solve,
        # the keep rule on the contact points it finds on the triangles
        g = candidate[k, i]
        m = triangle_mesh[g]
        q, pivot = mesh_pose(m, t, mesh_center, mesh_velocity, mesh_angular_velocity)
        c_m = mesh_center[m]
        xb = to_body(xi, q, pivot, c_m)
        qb = orientation_to_body(qi, q)
        a = mesh_triangles[g, 0]
        b = mesh_triangles[g, 1]
        c = mesh_triangles[g, 2]
        kept, normal_body, delta, deepest, shape_operator, point, unused_evaluations = triangle_contact(
            xb, qb, shape_i, axes_i, exps_i, ri, a, b, c)
        if kept:
            size = wp.max(wp.max(wp.abs(xb[0]), wp.abs(xb[1])), wp.abs(xb[2])) + ri
            tolerance = ft(KEEP_RELATIVE_TOLERANCE) * ri + ft(rounding) * size
            for k2 in range(count):
                g2 = candidate[k2, i]
                if k2 != k and triangle_mesh[g2] == m:
                    a2 = mesh_triangles[g2, 0]
                    b2 = mesh_triangles[g2, 1]
                    c2 = mesh_triangles[g2, 2]
                    if distance_to_triangle(xb, a2, b2, c2) < ri:
                        touching2, n2, d2, p2, s2, point2, e2 = triangle_contact(xb, qb, shape_i, axes_i, exps_i, ri,
                                                                                a2, b2, c2)
                        if touching2:
                            if not keep_contact(g, point, a, b, c, g2, point2, a2, b2, c2, tolerance):
                                kept = False
        point_world = point_to_world(point, q, pivot, c_m)
        surface_velocity = mesh_velocity[m] + wp.cross(mesh_angular_velocity[m], point_world - pivot)
        return (kept, to_world(normal_body, q), delta, point_to_world(deepest, q, pivot, c_m), shape_operator,
                surface_velocity, m)

    @wp.func
    def match_slot(i: int, normal: vec3, used: int, slots: wp.array2d(dtype=vec3), first_row: int):
        # (slot, inherits its spring): the unused slot of last step whose normal is closest to
        # ``normal`` within 45 degrees, else the first empty slot (-1: none free)
        best = ft(MATCH_COS)
        slot = int(-1)
        empty = int(-1)
        for s in range(MESH_SLOTS):
            if (used >> s) & 1 == 0:
                old = slots[first_row + MESH_SLOTS + s, i]
                if wp.length_sq(old) == ft(0.0):
                    if empty < 0:
                        empty = s
                else:
                    cosine = wp.dot(old, normal)
                    if cosine > best:
                        best = cosine
                        slot = s
        if slot >= 0:
            return slot, True
        return empty, False

    @wp.func
    def clear_slots(i: int, used: int, slots: wp.array2d(dtype=vec3), first_row: int):
        # the contacts of last step that no contact continued: history dropped
        for s in range(MESH_SLOTS):
            if (used >> s) & 1 == 0:
                if wp.length_sq(slots[first_row + MESH_SLOTS + s, i]) > ft(0.0):
                    slots[first_row + s, i] = vec3(ft(0.0))
                    slots[first_row + MESH_SLOTS + s, i] = vec3(ft(0.0))

    @wp.func
    def travel_exceeds(t: wp.float64, rebuild_time: wp.array(dtype=wp.float64), limit: ft,
                       mesh_velocity: wp.array(dtype=vec3), mesh_angular_velocity: wp.array(dtype=vec3),
                       mesh_reach: wp.array(dtype=ft)):
        # whether some mesh may have moved more than ``limit`` [m] since the last rebuild by time t
        elapsed = ft(t - rebuild_time[0])
        exceeds = int(0)
        for m in range(mesh_velocity.shape[0]):
            speed = wp.length(mesh_velocity[m]) + wp.length(mesh_angular_velocity[m]) * mesh_reach[m]
            if elapsed * speed > limit:
                exceeds = 1
        return exceeds != 0

    return mesh_touch, superquadric_mesh_touch, match_slot, clear_slots, travel_exceeds
