"""Warp kernels of the particle <-> fluid exchange (no JAX here).

Per coupling step, from the particles' state (sorted order, the DEM's float type):

1. ``drag_coefficients``: each particle's volume-equivalent radius, its cell's porosity, the fluid
   velocity at its centre and the drag coefficient k_i [kg/s] of the scene's law for that slip
   (the fluid velocity of the previous fluid step: the law's non-linearity is lagged).
2. ``deposit_drag``: k_i and k_i v_i onto the faces of the staggered grid. For the component
   along axis a, a particle shares its k between the two a-faces of its cell, linearly in its
   position between them (the faces' control volumes are the half cells on either side); a
   boundary face's control volume is the half cell inside. Sums in int64 fixed point (one count =
   2^-40 of the largest term), so the fields are the same bits in any thread order.
3. ``finish_faces``: the sums divided by the face's control volume: K [kg/(m^3 s)], Kv [N/m^3].
4. (the fluid step, in JAX, with the drag implicit: its drag on the fluid is K u_new - Kv)
5. ``fluid_forces``: each particle's force F_i = k_i (u_new(x_i) - v_i) - V_i grad p(x_i)
   - rho_f V_i g, with u_new and grad p interpolated with the same weights as step 2. The drag
   forces therefore sum exactly (to the fixed-point rounding, 2^-40) to minus the fluid's drag
   K u_new - Kv summed over the faces: momentum passes between the phases without loss. The
   force is written in scene order and held for the coupling interval.

Particles whose centre lies outside the fluid box along a non-periodic axis feel no fluid.
"""

import functools

import numpy as np
import warp as wp

from warpdem.contact_params import SPHERE_VOLUME_FACTOR

from .drag import make_drag_laws

FIXED_POINT_BITS = 40
CUBE_ROOT_OF_3_OVER_4PI = (3.0 / (4.0 * np.pi)) ** (1.0 / 3.0)
ONE_THIRD = 1.0 / 3.0


@wp.func
def locate(x: wp.vec3d, origin: wp.vec3d, spacing: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i):
    """The position in cell units (wrapped on periodic axes) and whether it lies in the fluid."""
    s = wp.cw_div(x - origin, spacing)
    inside = int(1)
    for a in range(3):
        n = wp.float64(dims[a])
        if periodic[a] != 0:
            s[a] = s[a] - n * wp.floor(s[a] / n)
        elif s[a] < wp.float64(0.0) or s[a] > n:
            inside = 0
    return s, inside


@wp.func
def cell_of(s: wp.vec3d, dims: wp.vec3i):
    return wp.vec3i(wp.clamp(int(s[0]), 0, dims[0] - 1), wp.clamp(int(s[1]), 0, dims[1] - 1),
                    wp.clamp(int(s[2]), 0, dims[2] - 1))


@wp.func
def face_pair(s: wp.vec3d, a: int, dims: wp.vec3i, periodic: wp.vec3i):
    """The two faces normal to axis ``a`` around position ``s`` (cell units): their indices and
    the weight of the second (the first has 1 - w)."""
    c = cell_of(s, dims)
    first = c
    second = c
    w = s[a] - wp.float64(c[a])
    if periodic[a] != 0:
        second[a] = (c[a] + 1) % dims[a]
    else:
        second[a] = c[a] + 1
    return first, second, wp.clamp(w, wp.float64(0.0), wp.float64(1.0))


@functools.cache
def exchange_kernels(ft, fl, law: str, superquadrics: bool):
    """Kernels for particle float type ``ft``, fluid float type ``fl`` and drag law ``law``."""
    vec3 = wp.types.vector(3, ft)
    drag_law = make_drag_laws(wp.float64)[law]
    unit_fraction = wp.float64(2.0**-FIXED_POINT_BITS)
    inverse_fraction = wp.float64(2.0**FIXED_POINT_BITS)

    @wp.func
    def sample(faces: wp.array3d(dtype=fl), first: wp.vec3i, second: wp.vec3i, w: wp.float64):
        return (wp.float64(1.0) - w) * wp.float64(faces[first[0], first[1], first[2]]) \
            + w * wp.float64(faces[second[0], second[1], second[2]])

    @wp.func
    def interpolate(fx: wp.array3d(dtype=fl), fy: wp.array3d(dtype=fl), fz: wp.array3d(dtype=fl), s: wp.vec3d,
                    dims: wp.vec3i, periodic: wp.vec3i):
        f0, s0, w0 = face_pair(s, 0, dims, periodic)
        f1, s1, w1 = face_pair(s, 1, dims, periodic)
        f2, s2, w2 = face_pair(s, 2, dims, periodic)
        return wp.vec3d(sample(fx, f0, s0, w0), sample(fy, f1, s1, w1), sample(fz, f2, s2, w2))

    @wp.kernel(enable_backward=False, module="unique")
    def equivalent_radii(radius: wp.array(dtype=ft), shape: wp.array(dtype=wp.int32),
                         particle_id: wp.array(dtype=wp.int32), ghost_start: int,
                         shape_volume: wp.array(dtype=ft), equivalent_radius: wp.array(dtype=wp.float64)):
        # a sphere's radius; a superquadric's volume-equivalent radius; 0 for a ghost (another
        # rank's particle: neither deposited nor pushed here)
        i = wp.tid()
        r = wp.float64(radius[i])
        if wp.static(superquadrics):
            if shape[i] >= 0:
                r = wp.float64(CUBE_ROOT_OF_3_OVER_4PI) * wp.pow(wp.float64(shape_volume[shape[i]]), wp.float64(ONE_THIRD))
        if particle_id[i] >= ghost_start:
            r = wp.float64(0.0)
        equivalent_radius[i] = r

    @wp.kernel(enable_backward=False, module="unique")
    def drag_coefficients(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), material: wp.array(dtype=wp.int32),
        equivalent_radius: wp.array(dtype=wp.float64), material_density: wp.array(dtype=ft),
        porosity: wp.array3d(dtype=fl), ux: wp.array3d(dtype=fl), uy: wp.array3d(dtype=fl), uz: wp.array3d(dtype=fl),
        origin: wp.vec3d, spacing: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i, rho: wp.float64, mu: wp.float64,
        coefficient: wp.array(dtype=wp.float64),
        largest: wp.array(dtype=wp.float64),  # (3,): max k, max |k v_a|, max k / m (order-independent atomics)
    ):
        i = wp.tid()
        r = equivalent_radius[i]
        s, inside = locate(wp.vec3d(position[i]), origin, spacing, dims, periodic)
        k = wp.float64(0.0)
        if inside != 0 and r > wp.float64(0.0):
            c = cell_of(s, dims)
            eps = wp.float64(porosity[c[0], c[1], c[2]])
            v = wp.vec3d(velocity[i])
            slip = wp.length(interpolate(ux, uy, uz, s, dims, periodic) - v)
            k = drag_law(wp.float64(2.0) * r, eps, slip, rho, mu)
            wp.atomic_max(largest, 0, k)
            wp.atomic_max(largest, 1, k * wp.max(wp.max(wp.abs(v[0]), wp.abs(v[1])), wp.abs(v[2])))
            mass = wp.float64(material_density[material[i]]) * wp.float64(SPHERE_VOLUME_FACTOR) * r * r * r
            wp.atomic_max(largest, 2, k / mass)  # 1 / the shortest response time to drag
        coefficient[i] = k

    @wp.func
    def deposit(total: wp.array3d(dtype=wp.int64), index: wp.vec3i, value: wp.float64, inverse_unit: wp.float64):
        if value != wp.float64(0.0):
            wp.atomic_add(total, index[0], index[1], index[2], wp.int64(wp.floor(value * inverse_unit + wp.float64(0.5))))

    @wp.kernel(enable_backward=False, module="unique")
    def deposit_drag(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), coefficient: wp.array(dtype=wp.float64),
        largest: wp.array(dtype=wp.float64), origin: wp.vec3d, spacing: wp.vec3d, dims: wp.vec3i,
        periodic: wp.vec3i,
        kx: wp.array3d(dtype=wp.int64), ky: wp.array3d(dtype=wp.int64), kz: wp.array3d(dtype=wp.int64),
        kvx: wp.array3d(dtype=wp.int64), kvy: wp.array3d(dtype=wp.int64), kvz: wp.array3d(dtype=wp.int64),
    ):
        i = wp.tid()
        k = coefficient[i]
        if k == wp.float64(0.0):
            return
        s, inside = locate(wp.vec3d(position[i]), origin, spacing, dims, periodic)
        v = wp.vec3d(velocity[i])
        inv_k = inverse_fraction / largest[0]
        inv_kv = inverse_fraction / wp.max(largest[1], wp.float64(1.0e-300))
        for a in range(3):
            first, second, w = face_pair(s, a, dims, periodic)
            for side in range(2):
                index = first
                weight = wp.float64(1.0) - w
                if side == 1:
                    index = second
                    weight = w
                if a == 0:
                    deposit(kx, index, weight * k, inv_k)
                    deposit(kvx, index, weight * k * v[0], inv_kv)
                elif a == 1:
                    deposit(ky, index, weight * k, inv_k)
                    deposit(kvy, index, weight * k * v[1], inv_kv)
                else:
                    deposit(kz, index, weight * k, inv_k)
                    deposit(kvz, index, weight * k * v[2], inv_kv)

    @wp.kernel(enable_backward=False, module="unique")
    def finish_faces(
        k_sum: wp.array3d(dtype=wp.int64), kv_sum: wp.array3d(dtype=wp.int64), largest: wp.array(dtype=wp.float64),
        axis: int, cells_along: int, axis_periodic: int, cell_volume: wp.float64,
        k_face: wp.array3d(dtype=fl), kv_face: wp.array3d(dtype=fl),
    ):
        i, j, m = wp.tid()
        along = i
        if axis == 1:
            along = j
        elif axis == 2:
            along = m
        volume = cell_volume
        if axis_periodic == 0 and (along == 0 or along == cells_along):
            volume = wp.float64(0.5) * cell_volume
        k_face[i, j, m] = fl(wp.float64(k_sum[i, j, m]) * (largest[0] * unit_fraction) / volume)
        kv_face[i, j, m] = fl(wp.float64(kv_sum[i, j, m]) * (wp.max(largest[1], wp.float64(1.0e-300)) * unit_fraction)
                              / volume)

    @wp.kernel(enable_backward=False, module="unique")
    def finish_porosity(solid: wp.array3d(dtype=wp.int64), unit: wp.float64, cell_volume: wp.float64,
                        floor: wp.float64, porosity: wp.array3d(dtype=fl)):
        i, j, m = wp.tid()
        porosity[i, j, m] = fl(wp.max(wp.float64(1.0) - wp.float64(solid[i, j, m]) * unit / cell_volume, floor))

    @wp.kernel(enable_backward=False, module="unique")
    def fluid_forces(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), particle_id: wp.array(dtype=wp.int32),
        equivalent_radius: wp.array(dtype=wp.float64), coefficient: wp.array(dtype=wp.float64),
        ux: wp.array3d(dtype=fl), uy: wp.array3d(dtype=fl), uz: wp.array3d(dtype=fl),
        gx: wp.array3d(dtype=fl), gy: wp.array3d(dtype=fl), gz: wp.array3d(dtype=fl),
        origin: wp.vec3d, spacing: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i, rho: wp.float64,
        gravity: wp.vec3d,
        external_force: wp.array(dtype=vec3),  # (N,) scene order [N]
        drag_force: wp.array(dtype=wp.vec3d),  # (N,) sorted order [N], the drag part (reports)
    ):
        i = wp.tid()
        s, inside = locate(wp.vec3d(position[i]), origin, spacing, dims, periodic)
        drag = wp.vec3d(wp.float64(0.0))
        total = wp.vec3d(wp.float64(0.0))
        if inside != 0:
            r = equivalent_radius[i]
            volume = wp.float64(SPHERE_VOLUME_FACTOR) * r * r * r
            drag = coefficient[i] * (interpolate(ux, uy, uz, s, dims, periodic) - wp.vec3d(velocity[i]))
            # -V grad p_total, with p_total = p + rho g.(x - lo): the excess pressure's gradient and buoyancy
            total = drag - volume * interpolate(gx, gy, gz, s, dims, periodic) - (rho * volume) * gravity
        drag_force[i] = drag
        external_force[particle_id[i]] = vec3(total)

    return equivalent_radii, drag_coefficients, deposit_drag, finish_faces, finish_porosity, fluid_forces
