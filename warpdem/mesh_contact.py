"""Sphere-triangle contact geometry for mesh walls (Warp functions, generic over the float type).

``closest_point_on_triangle`` gives the point of a triangle closest to a sphere's centre and the
feature it lies on (the face, an edge or a corner: the Voronoi regions of the triangle).

A sphere touching a mesh overlaps several triangles where it sits on a flat or convex region (on
a shared edge or corner, or on one face next to another's edge), yet it touches the surface once.
``keep_contact`` decides, among the candidate contacts of one sphere with one mesh (each a
triangle, its closest point q and distance d < r), which are real: a candidate is dropped when
another candidate's triangle also contains q (within a tolerance) and is strictly closer, or
equally close with a lower index. So on a flat region only the nearest triangle counts (a point on
a shared edge or corner once), on a convex ridge the shared edge point once, and in a concave
corner each face separately (distinct points, each a true contact). The rule needs only the
triangles' geometry, no connectivity; it is O(k^2) in the k candidates of one sphere (a few).

The mesh walls that use it (scene API, broad phase, history, moving meshes, loads) are still to
come (see the restart / meshes issue).
"""

import functools

import warp as wp

FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERTEX_A, VERTEX_B, VERTEX_C = range(7)


@functools.cache
def make_mesh_contact(ft):
    """(closest_point_on_triangle, distance_to_triangle, keep_contact) for float type ``ft``."""
    vec3 = wp.types.vector(3, ft)
    zero = ft(0.0)
    one = ft(1.0)

    @wp.func
    def closest_point_on_triangle(p: vec3, a: vec3, b: vec3, c: vec3):
        # the regions of the triangle's plane, tested in turn: corners, edges, then the face
        ab = b - a
        ac = c - a
        ap = p - a
        d1 = wp.dot(ab, ap)
        d2 = wp.dot(ac, ap)
        if d1 <= zero and d2 <= zero:
            return a, VERTEX_A
        bp = p - b
        d3 = wp.dot(ab, bp)
        d4 = wp.dot(ac, bp)
        if d3 >= zero and d4 <= d3:
            return b, VERTEX_B
        vc = d1 * d4 - d3 * d2
        if vc <= zero and d1 >= zero and d3 <= zero:
            return a + (d1 / (d1 - d3)) * ab, EDGE_AB
        cp = p - c
        d5 = wp.dot(ab, cp)
        d6 = wp.dot(ac, cp)
        if d6 >= zero and d5 <= d6:
            return c, VERTEX_C
        vb = d5 * d2 - d1 * d6
        if vb <= zero and d2 >= zero and d6 <= zero:
            return a + (d2 / (d2 - d6)) * ac, EDGE_CA
        va = d3 * d6 - d5 * d4
        if va <= zero and (d4 - d3) >= zero and (d5 - d6) >= zero:
            return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b), EDGE_BC
        denominator = one / (va + vb + vc)
        return a + (vb * denominator) * ab + (vc * denominator) * ac, FACE

    @wp.func
    def distance_to_triangle(p: vec3, a: vec3, b: vec3, c: vec3):
        q, feature = closest_point_on_triangle(p, a, b, c)
        return wp.length(p - q)

    @wp.func
    def keep_contact(i: int, q: vec3, d: ft, j: int, a: vec3, b: vec3, c: vec3, dj: ft, tolerance: ft):
        # False when candidate j (triangle abc, distance dj) masks candidate i (point q, distance d):
        # its triangle contains q and it is closer, or as close with a lower index
        if j == i:
            return True
        closer = dj < d - tolerance or (dj <= d + tolerance and j < i)
        if not closer:
            return True
        return distance_to_triangle(q, a, b, c) > tolerance

    return closest_point_on_triangle, distance_to_triangle, keep_contact
