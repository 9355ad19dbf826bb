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

from warpdem.constants import SPHERE_VOLUME_FACTOR

from .drag import make_drag_laws
from .porosity import POROSITY_FLOOR

FIXED_POINT_BITS = 40
# eps_f / eps_own <= 1 / POROSITY_FLOOR: the K sums' unit leaves room for it (no int64 overflow)
MAX_FACE_RATIO = 1.0 / POROSITY_FLOOR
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


@wp.func
def neighbour_cells(index: wp.vec3i, a: int, dims: wp.vec3i, periodic: wp.vec3i):
    """The two cells beside face ``index`` normal to axis ``a`` (a boundary face: its one cell twice)."""
    below = index
    above = index
    if periodic[a] != 0:
        below[a] = (index[a] - 1 + dims[a]) % dims[a]
    else:
        below[a] = wp.max(index[a] - 1, 0)
        above[a] = wp.min(index[a], dims[a] - 1)
    return below, above


@functools.cache
def exchange_kernels(ft, fl, law: str, superquadrics: bool):
    """Kernels for particle float type ``ft``, fluid float type ``fl`` and drag law ``law``."""
    vec3 = wp.types.vector(3, ft)
    drag_law = make_drag_laws(wp.float64)[law]
    unit_fraction = wp.float64(2.0**-FIXED_POINT_BITS)
    inverse_fraction = wp.float64(2.0**FIXED_POINT_BITS)

    @wp.func
    def sample_shared(g: wp.array3d(dtype=fl), share: wp.array3d(dtype=fl), first: wp.vec3i, second: wp.vec3i,
                      w: wp.float64):
        return (wp.float64(1.0) - w) * wp.float64(g[first[0], first[1], first[2]]) \
            * wp.float64(share[first[0], first[1], first[2]]) \
            + w * wp.float64(g[second[0], second[1], second[2]]) * wp.float64(share[second[0], second[1], second[2]])

    @wp.func
    def shared_gradient(gx: wp.array3d(dtype=fl), gy: wp.array3d(dtype=fl), gz: wp.array3d(dtype=fl),
                        share_x: wp.array3d(dtype=fl), share_y: wp.array3d(dtype=fl), share_z: wp.array3d(dtype=fl),
                        s: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i):
        # the pressure gradient a particle's volume takes: each face's, times its pressure share
        f0, s0, w0 = face_pair(s, 0, dims, periodic)
        f1, s1, w1 = face_pair(s, 1, dims, periodic)
        f2, s2, w2 = face_pair(s, 2, dims, periodic)
        return wp.vec3d(sample_shared(gx, share_x, f0, s0, w0), sample_shared(gy, share_y, f1, s1, w1),
                        sample_shared(gz, share_z, f2, s2, w2))

    @wp.func
    def face_porosity(porosity: wp.array3d(dtype=fl), index: wp.vec3i, a: int, dims: wp.vec3i, periodic: wp.vec3i):
        # the fluid's face porosity: the mean of the two cells beside the face (fluid.face_average)
        below, above = neighbour_cells(index, a, dims, periodic)
        return wp.float64(0.5) * (wp.float64(porosity[below[0], below[1], below[2]])
                                  + wp.float64(porosity[above[0], above[1], above[2]]))

    @wp.func
    def sample_flux(faces: wp.array3d(dtype=fl), porosity: wp.array3d(dtype=fl), a: int, first: wp.vec3i,
                    second: wp.vec3i, w: wp.float64, dims: wp.vec3i, periodic: wp.vec3i):
        # the superficial velocity eps_f u_f along axis a, linear between the two faces
        return (wp.float64(1.0) - w) * face_porosity(porosity, first, a, dims, periodic) \
            * wp.float64(faces[first[0], first[1], first[2]]) \
            + w * face_porosity(porosity, second, a, dims, periodic) * wp.float64(faces[second[0], second[1], second[2]])

    @wp.func
    def fluid_velocity_at(ux: wp.array3d(dtype=fl), uy: wp.array3d(dtype=fl), uz: wp.array3d(dtype=fl),
                          flow_porosity: wp.array3d(dtype=fl), s: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i):
        # The interstitial velocity a particle sees: the superficial velocity (continuous across a
        # bed's edge, where the face porosity is the mean of a bed cell and a clear one) divided by
        # the porosity of the particle's own cell, the one its drag law reads
        f0, s0, w0 = face_pair(s, 0, dims, periodic)
        f1, s1, w1 = face_pair(s, 1, dims, periodic)
        f2, s2, w2 = face_pair(s, 2, dims, periodic)
        c = cell_of(s, dims)
        own = wp.float64(flow_porosity[c[0], c[1], c[2]])
        return wp.vec3d(sample_flux(ux, flow_porosity, 0, f0, s0, w0, dims, periodic),
                        sample_flux(uy, flow_porosity, 1, f1, s1, w1, dims, periodic),
                        sample_flux(uz, flow_porosity, 2, f2, s2, w2, dims, periodic)) / own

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
        porosity: wp.array3d(dtype=fl), flow_porosity: wp.array3d(dtype=fl),
        ux: wp.array3d(dtype=fl), uy: wp.array3d(dtype=fl), uz: wp.array3d(dtype=fl),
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
            slip = wp.length(fluid_velocity_at(ux, uy, uz, flow_porosity, s, dims, periodic) - v)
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
        largest: wp.array(dtype=wp.float64), flow_porosity: wp.array3d(dtype=fl),
        equivalent_radius: wp.array(dtype=wp.float64), inverse_volume_unit: wp.float64,
        origin: wp.vec3d, spacing: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i,
        kx: wp.array3d(dtype=wp.int64), ky: wp.array3d(dtype=wp.int64), kz: wp.array3d(dtype=wp.int64),
        kvx: wp.array3d(dtype=wp.int64), kvy: wp.array3d(dtype=wp.int64), kvz: wp.array3d(dtype=wp.int64),
        sx: wp.array3d(dtype=wp.int64), sy: wp.array3d(dtype=wp.int64), sz: wp.array3d(dtype=wp.int64),
        qx: wp.array3d(dtype=wp.int64), qy: wp.array3d(dtype=wp.int64), qz: wp.array3d(dtype=wp.int64),
    ):
        i = wp.tid()
        k = coefficient[i]
        if k == wp.float64(0.0):
            return
        s, inside = locate(wp.vec3d(position[i]), origin, spacing, dims, periodic)
        v = wp.vec3d(velocity[i])
        c = cell_of(s, dims)
        own = wp.float64(flow_porosity[c[0], c[1], c[2]])
        # sum w k / eps_own: times eps_f it is the fluid's K, so that sum_f K_f u_f V_f is sum_i k_i u(x_i)
        # with u(x_i) as fluid_velocity_at reads it (the drag on the fluid is minus the particles');
        # sum w k (the q sums) over it is the face's pressure porosity
        inv_k = inverse_fraction / (largest[0] * wp.float64(MAX_FACE_RATIO))
        inv_q = inverse_fraction / largest[0]
        inv_kv = inverse_fraction / wp.max(largest[1], wp.float64(1.0e-300))
        r = equivalent_radius[i]
        solid = wp.float64(SPHERE_VOLUME_FACTOR) * r * r * r
        for a in range(3):
            first, second, w = face_pair(s, a, dims, periodic)
            for side in range(2):
                index = first
                weight = wp.float64(1.0) - w
                if side == 1:
                    index = second
                    weight = w
                ratio = wp.float64(1.0) / own
                if a == 0:
                    deposit(kx, index, weight * k * ratio, inv_k)
                    deposit(kvx, index, weight * k * v[0], inv_kv)
                    deposit(sx, index, weight * solid, inverse_volume_unit)
                    deposit(qx, index, weight * k, inv_q)
                elif a == 1:
                    deposit(ky, index, weight * k * ratio, inv_k)
                    deposit(kvy, index, weight * k * v[1], inv_kv)
                    deposit(sy, index, weight * solid, inverse_volume_unit)
                    deposit(qy, index, weight * k, inv_q)
                else:
                    deposit(kz, index, weight * k * ratio, inv_k)
                    deposit(kvz, index, weight * k * v[2], inv_kv)
                    deposit(sz, index, weight * solid, inverse_volume_unit)
                    deposit(qz, index, weight * k, inv_q)

    @wp.kernel(enable_backward=False, module="unique")
    def finish_faces(
        k_sum: wp.array3d(dtype=wp.int64), kv_sum: wp.array3d(dtype=wp.int64), largest: wp.array(dtype=wp.float64),
        axis: int, cells_along: int, axis_periodic: int, cell_volume: wp.float64,
        solid_sum: wp.array3d(dtype=wp.int64), volume_unit: wp.float64, flow_porosity: wp.array3d(dtype=fl),
        dims: wp.vec3i, periodic: wp.vec3i, q_sum: wp.array3d(dtype=wp.int64),
        k_face: wp.array3d(dtype=fl), kv_face: wp.array3d(dtype=fl), pressure_share: wp.array3d(dtype=fl),
        pressure_porosity: wp.array3d(dtype=fl),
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
        eps_f = face_porosity(flow_porosity, wp.vec3i(i, j, m), axis, dims, periodic)
        k_over_eps = wp.float64(k_sum[i, j, m]) * (largest[0] * wp.float64(MAX_FACE_RATIO) * unit_fraction)
        k_face[i, j, m] = fl(eps_f * k_over_eps / volume)
        # The porosity the face's pressure gradient acts through: where the drag acts (the
        # particles' own, drag-weighted harmonic mean), not the face's volume mean. At a bed's edge
        # the face's volume is half bed, half clear fluid; the pressure falls across the bed half
        # only, at the bed's -drag / eps_bed (with eps_f there the bed lost part of its pressure drop)
        k_plain = wp.float64(q_sum[i, j, m]) * (largest[0] * unit_fraction)
        eps_p = eps_f
        if k_plain > wp.float64(0.0) and k_over_eps > wp.float64(0.0):
            eps_p = wp.min(k_plain / k_over_eps, wp.float64(1.0))
        pressure_porosity[i, j, m] = fl(eps_p)
        kv_face[i, j, m] = fl(wp.float64(kv_sum[i, j, m]) * (wp.max(largest[1], wp.float64(1.0e-300)) * unit_fraction)
                              / volume)
        # the face's solid volume as the fluid's pressure term counts it, (1 - eps_p) V_f, over the
        # particles' volume deposited there with the interpolation weights: the pressure-gradient
        # force the particles take from this face then sums to the (1 - eps_p) V_f grad p the fluid
        # leaves to the solid (model A: the fluid carries eps_p grad p), exactly
        deposited = wp.float64(solid_sum[i, j, m]) * volume_unit
        share = wp.float64(0.0)
        if deposited > wp.float64(0.0):
            share = (wp.float64(1.0) - eps_p) * volume / deposited
        pressure_share[i, j, m] = fl(share)

    @wp.kernel(enable_backward=False, module="unique")
    def finish_porosity(solid: wp.array3d(dtype=wp.int64), unit: wp.float64, cell_volume: wp.float64,
                        floor: wp.float64, porosity: wp.array3d(dtype=fl)):
        i, j, m = wp.tid()
        porosity[i, j, m] = fl(wp.max(wp.float64(1.0) - wp.float64(solid[i, j, m]) * unit / cell_volume, floor))

    @wp.kernel(enable_backward=False, module="unique")
    def fluid_forces(
        position: wp.array(dtype=vec3), velocity: wp.array(dtype=vec3), particle_id: wp.array(dtype=wp.int32),
        equivalent_radius: wp.array(dtype=wp.float64), coefficient: wp.array(dtype=wp.float64),
        flow_porosity: wp.array3d(dtype=fl), ux: wp.array3d(dtype=fl), uy: wp.array3d(dtype=fl), uz: wp.array3d(dtype=fl),
        gx: wp.array3d(dtype=fl), gy: wp.array3d(dtype=fl), gz: wp.array3d(dtype=fl),
        share_x: wp.array3d(dtype=fl), share_y: wp.array3d(dtype=fl), share_z: wp.array3d(dtype=fl),
        origin: wp.vec3d, spacing: wp.vec3d, dims: wp.vec3i, periodic: wp.vec3i, rho: wp.float64,
        gravity: wp.vec3d,
        external_force: wp.array(dtype=vec3),  # (N,) scene order [N]
        drag_force: wp.array(dtype=wp.vec3d),  # (N,) sorted order [N], the drag part (reports)
        pressure_force: wp.array(dtype=wp.vec3d),  # (N,) sorted order [N], -V grad p of the excess pressure
    ):
        i = wp.tid()
        s, inside = locate(wp.vec3d(position[i]), origin, spacing, dims, periodic)
        drag = wp.vec3d(wp.float64(0.0))
        pressure = wp.vec3d(wp.float64(0.0))
        total = wp.vec3d(wp.float64(0.0))
        if inside != 0:
            r = equivalent_radius[i]
            volume = wp.float64(SPHERE_VOLUME_FACTOR) * r * r * r
            drag = coefficient[i] * (fluid_velocity_at(ux, uy, uz, flow_porosity, s, dims, periodic)
                                     - wp.vec3d(velocity[i]))
            # -V grad p_total, with p_total = p + rho g.(x - lo): the excess pressure's gradient and buoyancy
            pressure = -volume * shared_gradient(gx, gy, gz, share_x, share_y, share_z, s, dims, periodic)
            total = drag + pressure - (rho * volume) * gravity
        drag_force[i] = drag
        pressure_force[i] = pressure
        external_force[particle_id[i]] = vec3(total)

    return equivalent_radii, drag_coefficients, deposit_drag, finish_faces, finish_porosity, fluid_forces
