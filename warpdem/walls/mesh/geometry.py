"""Sphere-triangle contact geometry for mesh walls (Warp functions, generic over the float type).

``closest_point_on_triangle`` gives the point of a triangle closest to a sphere's centre and the
feature it lies on (the face, an edge or a corner: the Voronoi regions of the triangle).

A sphere touching a mesh overlaps several triangles where it sits on a flat or convex region (on
a shared edge or corner, or on one face next to another's edge), yet it touches the surface once.
``keep_contact`` decides, among the candidate contacts of one sphere with one mesh (each a
triangle and its closest point q, closer than the radius), which are real: candidate i is dropped
when another candidate's triangle also contains q_i (within a tolerance). That triangle is then at
least as close (q_i is one of its points), and q_i lies on the edge or corner the two share; if
each triangle contains the other's point, the two points are one and the lower index keeps it.
So on a flat region only the nearest triangle counts (a point on a shared edge or corner once), on
a convex ridge the shared edge point once, and in a concave corner each face separately (distinct
points, each a true contact). Only containment is compared, never two distances: a sphere beside
an edge has a face point and an edge point whose distances differ by less than rounding, yet only
the edge point lies in the other triangle. The rule needs only the triangles' geometry, no
connectivity; it is O(k^2) in the k candidates of one sphere (a few).

:mod:`warpdem.walls.mesh.kernels` uses it in the step.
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
    def keep_contact(i: int, qi: vec3, ai: vec3, bi: vec3, ci: vec3, j: int, qj: vec3, aj: vec3, bj: vec3, cj: vec3,
                     tolerance: ft):
        # False when candidate j (triangle abc_j, closest point qj) masks candidate i: j's triangle
        # contains qi (then j is at least as close), unless i's triangle also contains qj (one
        # shared point: the lower index stays)
        if j == i or distance_to_triangle(qi, aj, bj, cj) > tolerance:
            return True
        if distance_to_triangle(qj, ai, bi, ci) <= tolerance:
            return i < j
        return False

    return closest_point_on_triangle, distance_to_triangle, keep_contact
