"""Rotation of a non-spherical rigid body: a symplectic splitting for the free rigid body (Warp).

For the superquadric issue (part 2); not wired into the step kernel yet. The scheme
(Dullweber, Leimkuhler & McLachlan 1997, "Symplectic splitting methods for rigid body molecular
dynamics") splits the free-body Hamiltonian H = sum_i pi_i^2 / (2 I_i) (pi: angular momentum in
the body frame, I_i: principal moments) into its three terms. Each term is a rotation about one
body axis by theta = h pi_i / I_i, solved exactly:

    orientation  q  <-  q * rot(e_i, theta)      body momentum  pi  <-  rot(e_i, -theta) pi

and the symmetric composition x(h/2) y(h/2) z(h) y(h/2) x(h/2) is second order, time reversible
and symplectic: the space-frame angular momentum L = q pi q^-1 is conserved to round-off, the
energy stays within O(h^2) of its initial value for all time, and the quaternion stays unit
length (it is renormalised once per step against round-off). Torques enter as leapfrog kicks of
L between rotations: L_{n+1/2} = L_{n-1/2} + dt T_n.
"""

import functools

import warp as wp


@functools.cache
def make_free_rotation(ft):
    """Build ``free_rotation(q, pi_body, inertia, dt) -> (q, pi_body)`` for float type ``ft``.

    ``q``: orientation (body to space), ``pi_body``: angular momentum in the body frame [kg m^2/s],
    ``inertia``: principal moments (I_x, I_y, I_z) [kg m^2], ``dt``: time step [s].
    """
    vec3 = wp.types.vector(3, ft)
    quat = wp.types.quaternion(ft)

    @wp.func
    def axis_rotation(q: quat, pi: vec3, axis: int, inertia_axis: ft, h: ft):
        e = vec3(ft(0.0))
        e[axis] = ft(1.0)
        theta = h * pi[axis] / inertia_axis
        r = wp.quat_from_axis_angle(e, theta)
        return q * r, wp.quat_rotate_inv(r, pi)

    @wp.func
    def free_rotation(q: quat, pi: vec3, inertia: vec3, dt: ft):
        half = ft(0.5) * dt
        q1, p1 = axis_rotation(q, pi, 0, inertia[0], half)
        q2, p2 = axis_rotation(q1, p1, 1, inertia[1], half)
        q3, p3 = axis_rotation(q2, p2, 2, inertia[2], dt)
        q4, p4 = axis_rotation(q3, p3, 1, inertia[1], half)
        q5, p5 = axis_rotation(q4, p4, 0, inertia[0], half)
        return wp.normalize(q5), p5

    return free_rotation
