"""Porosity of fluid cells from the particles (Warp kernel, no JAX).

Each sphere adds to every cell it overlaps exactly the volume of their intersection. Where the
cells are wider than the sphere (the usual 3-5 diameters), each axis is cut by at most one face,
the sphere meets at most 2 x 2 x 2 cells, and their volumes follow by inclusion-exclusion from the
volumes below the cutting faces: the sphere and its caps in closed form, and one "orthant"
quadrature per pair of cutting axes (the area of a disc inside a quadrant in closed form,
integrated by 16-point Gauss-Legendre between the heights where the slice meets an edge or the
corner, after a cosine change of variable). Most spheres (those cut by at most one face) need no
quadrature. Where a cell is narrower than the sphere, every overlapped cell is integrated as in
``warpdem.analysis.sphere_box_volume`` (8 points per piece). Tested against the host's 24-point
form to 1e-6 relative per cell. Volumes are summed in int64
fixed point (one count = 2^-40 of the largest particle volume), so the field is the same bits
whatever order threads add in. The solid fraction is clipped so that the porosity is never
below ``POROSITY_FLOOR``.
"""

import functools
from typing import Any

import numpy as np
import warp as wp

from warpdem.constants import SPHERE_VOLUME_FACTOR

POROSITY_FLOOR = 0.05  # a cell is never treated as more than 95 % solid (overlaps and round-off)
VOLUME_FRACTION_BITS = 40
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
# the orthant's integrand (along an axis whose faces do not cut the sphere) converges more slowly:
# 16 points per piece give 4e-10 of the sphere's volume (200 random spheres) where 8 gave 2e-6
_GL16_NODES, _GL16_WEIGHTS = np.polynomial.legendre.leggauss(16)
THIRD_PI = np.pi / 3.0
QUARTER_PI = 0.25 * np.pi  # a module constant: an expression like 0.25 * np.pi inside a Warp function is float32


@wp.func
def _chord_integral(x: wp.float64, rho: wp.float64):
    # integral from -rho to x of sqrt(rho^2 - t^2) dt
    if rho <= wp.float64(0.0):
        return wp.float64(0.0)
    xc = wp.clamp(x, -rho, rho)
    s = wp.sqrt(wp.max(rho * rho - xc * xc, wp.float64(0.0)))
    return wp.float64(0.5) * (xc * s + rho * rho * wp.asin(wp.clamp(xc / rho, wp.float64(-1.0), wp.float64(1.0)))) \
        + wp.float64(QUARTER_PI) * rho * rho


@wp.func
def _quadrant_area(a: wp.float64, b: wp.float64, rho: wp.float64):
    # area of the disc |(x, y)| < rho with x < a and y < b
    ac = wp.clamp(a, -rho, rho)
    full = wp.float64(2.0) * _chord_integral(ac, rho)
    if b >= rho:
        return full
    if b <= -rho:
        return wp.float64(0.0)
    c = wp.sqrt(wp.max(rho * rho - b * b, wp.float64(0.0)))
    lo = wp.min(-c, ac)
    hi = wp.min(c, ac)
    middle = _chord_integral(hi, rho) - _chord_integral(lo, rho)
    width = hi - lo
    if b >= wp.float64(0.0):
        return full - (middle - b * width)
    return middle + b * width


@wp.func
def _sorted(b: Any, count: int):
    # the first ``count`` entries of the vector b in ascending order (insertion sort: a few breakpoints)
    out = b
    for i in range(1, count):
        v = out[i]
        j = i - 1
        while j >= 0 and out[j] > v:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = v
    return out


@wp.func
def _slice_area(rho: wp.float64, x0: wp.float64, x1: wp.float64, y0: wp.float64, y1: wp.float64):
    return (_quadrant_area(x1, y1, rho) - _quadrant_area(x0, y1, rho) - _quadrant_area(x1, y0, rho)
            + _quadrant_area(x0, y0, rho))


@functools.cache
def volume_kernels(ft=wp.float64):
    """The two deposit passes for particle positions of float type ``ft`` (volumes in float64)."""
    vec3 = wp.types.vector(3, ft)
    breaks_t = wp.types.vector(18, wp.float64)
    orthant_breaks_t = wp.types.vector(8, wp.float64)
    s16 = 0.5 * (_GL16_NODES + 1.0)
    shapes16 = wp.constant(wp.types.vector(16, wp.float64)(*(0.5 * (1.0 - np.cos(np.pi * s16)))))
    jacobians16 = wp.constant(wp.types.vector(16, wp.float64)(*(0.25 * np.pi * np.sin(np.pi * s16) * _GL16_WEIGHTS)))
    s = 0.5 * (_GL_NODES + 1.0)
    shapes = wp.constant(wp.types.vector(8, wp.float64)(*(0.5 * (1.0 - np.cos(np.pi * s)))))
    jacobians = wp.constant(wp.types.vector(8, wp.float64)(*(0.25 * np.pi * np.sin(np.pi * s) * _GL_WEIGHTS)))

    @wp.func
    def sphere_box_volume(r: wp.float64, lo: wp.vec3d, hi: wp.vec3d):
        # the sphere of radius r at the origin inside the box [lo, hi]
        z_lo = wp.max(lo[2], -r)
        z_hi = wp.min(hi[2], r)
        if z_hi <= z_lo:
            return wp.float64(0.0)
        b = breaks_t()
        b[0] = z_lo
        b[1] = z_hi
        k = int(2)
        for e in range(4):
            edge = lo[0]
            if e == 1:
                edge = hi[0]
            elif e == 2:
                edge = lo[1]
            elif e == 3:
                edge = hi[1]
            h = wp.sqrt(wp.max(r * r - edge * edge, wp.float64(0.0)))
            b[k] = wp.clamp(h, z_lo, z_hi)
            b[k + 1] = wp.clamp(-h, z_lo, z_hi)
            k += 2
        for e in range(4):
            cx = lo[0]
            if e >= 2:
                cx = hi[0]
            cy = lo[1]
            if e % 2 == 1:
                cy = hi[1]
            h = wp.sqrt(wp.max(r * r - cx * cx - cy * cy, wp.float64(0.0)))
            b[k] = wp.clamp(h, z_lo, z_hi)
            b[k + 1] = wp.clamp(-h, z_lo, z_hi)
            k += 2
        b = _sorted(b, 18)
        total = wp.float64(0.0)
        for p in range(17):
            length = b[p + 1] - b[p]
            if length > wp.float64(0.0):
                for q in range(8):
                    # z = b_p + length (1 - cos(pi s)) / 2 smooths the (z - z_k)^(3/2) corners at the ends
                    z = b[p] + length * shapes[q]
                    rho = wp.sqrt(wp.max(r * r - z * z, wp.float64(0.0)))
                    total += length * jacobians[q] * _slice_area(rho, lo[0], hi[0], lo[1], hi[1])
        return total

    @wp.func
    def volume_below(r: wp.float64, t: wp.float64):
        # the part of the sphere of radius r at the origin below the plane x_a = t
        tc = wp.clamp(t, -r, r)
        return wp.float64(THIRD_PI) * (r + tc) * (r + tc) * (wp.float64(2.0) * r - tc)

    @wp.func
    def half_orthant(r: wp.float64, a: wp.float64, b: wp.float64, t: wp.float64):
        # integral over z in [0, t] (t in [0, r]) of the area of the slice disc inside {x < a, y < b}
        brk = orthant_breaks_t()
        brk[0] = wp.float64(0.0)
        brk[1] = t
        brk[2] = wp.clamp(wp.sqrt(wp.max(r * r - a * a, wp.float64(0.0))), wp.float64(0.0), t)
        brk[3] = wp.clamp(wp.sqrt(wp.max(r * r - b * b, wp.float64(0.0))), wp.float64(0.0), t)
        brk[4] = wp.clamp(wp.sqrt(wp.max(r * r - a * a - b * b, wp.float64(0.0))), wp.float64(0.0), t)
        brk = _sorted(brk, 5)
        total = wp.float64(0.0)
        for p in range(4):
            length = brk[p + 1] - brk[p]
            if length > wp.float64(0.0):
                for q in range(16):
                    z = brk[p] + length * shapes16[q]
                    rho = wp.sqrt(wp.max(r * r - z * z, wp.float64(0.0)))
                    total += length * jacobians16[q] * _quadrant_area(a, b, rho)
        return total

    @wp.func
    def orthant_volume(r: wp.float64, a: wp.float64, b: wp.float64, c: wp.float64):
        # the sphere of radius r at the origin inside {x < a, y < b, z < c} (a, b, c in [-r, r]).
        # Slices are discs cut by one quadrant, their area even in z: the integral from -r to c is
        # the half from 0 to r plus (c > 0) or minus (c < 0) the one from 0 to |c|
        whole = half_orthant(r, a, b, r)
        if c >= r:
            return wp.float64(2.0) * whole
        part = half_orthant(r, a, b, wp.abs(c))
        if c >= wp.float64(0.0):
            return whole + part
        return whole - part

    @wp.func
    def add_volume(volume: wp.array3d(dtype=wp.int64), cx: int, cy: int, cz: int, v: wp.float64, dims: wp.vec3i,
                   periodic: wp.vec3i, inverse_unit: wp.float64):
        inside = True
        for a in range(3):
            c = cx
            if a == 1:
                c = cy
            elif a == 2:
                c = cz
            if periodic[a] == 0 and (c < 0 or c >= dims[a]):
                inside = False
        if inside and v > wp.float64(0.0):
            ix = ((cx % dims[0]) + dims[0]) % dims[0]
            iy = ((cy % dims[1]) + dims[1]) % dims[1]
            iz = ((cz % dims[2]) + dims[2]) % dims[2]
            wp.atomic_add(volume, ix, iy, iz, wp.int64(v * inverse_unit + wp.float64(0.5)))

    @wp.func
    def classify(x: wp.vec3d, r: wp.float64, origin: wp.vec3d, cell: wp.vec3d):
        # the home cell, the face cutting the sphere per axis (relative to its centre; r: none),
        # the cell below each cut, the bit mask of cut axes, and whether a cell is narrower than it
        home = wp.vec3i(0)
        cut_at = wp.vec3d(r, r, r)
        below = wp.vec3i(0)
        mask = int(0)
        narrow = int(0)
        for a in range(3):
            home[a] = int(wp.floor((x[a] - origin[a]) / cell[a]))
            lo_c = int(wp.floor((x[a] - r - origin[a]) / cell[a]))
            hi_c = int(wp.floor((x[a] + r - origin[a]) / cell[a]))
            if hi_c - lo_c > 1 or wp.float64(2.0) * r >= cell[a]:
                narrow = 1
            face_lo = origin[a] + wp.float64(home[a]) * cell[a] - x[a]
            below[a] = home[a]
            if face_lo > -r:
                cut_at[a] = face_lo
                below[a] = home[a] - 1
                mask = mask | (1 << a)
            elif face_lo + cell[a] < r:
                cut_at[a] = face_lo + cell[a]
                mask = mask | (1 << a)
        return home, cut_at, below, mask, narrow

    @wp.func
    def deposit_cells(volume: wp.array3d(dtype=wp.int64), r: wp.float64, home: wp.vec3i, cut_at: wp.vec3d,
                      below: wp.vec3i, mask: int, lower: orthant_breaks_t, dims: wp.vec3i, periodic: wp.vec3i,
                      inverse_unit: wp.float64):
        # With L(S) the volume below the cutting faces of the axes in S (``lower``, indexed by the
        # bit mask S), a cell above the faces U and below the others holds
        # sum over T in U of (-1)^|T| L((mask - U) | T).
        for upper in range(8):
            if upper & mask == upper:
                v = wp.float64(0.0)
                for t in range(8):
                    if t & upper == t:
                        sign = wp.float64(1.0)
                        if ((t & 1) + ((t >> 1) & 1) + ((t >> 2) & 1)) % 2 == 1:
                            sign = wp.float64(-1.0)
                        v += sign * lower[(mask & ~upper) | t]
                c = wp.vec3i(home[0], home[1], home[2])
                for a in range(3):
                    if mask & (1 << a) != 0:
                        c[a] = below[a]
                        if upper & (1 << a) != 0:
                            c[a] = below[a] + 1
                add_volume(volume, c[0], c[1], c[2], v, dims, periodic, inverse_unit)

    @wp.kernel(enable_backward=False, module="unique")
    def deposit_volume(
        position: wp.array(dtype=vec3),  # (N,) [m]
        radius: wp.array(dtype=wp.float64),  # (N,) [m] (a superquadric's volume-equivalent radius)
        origin: wp.vec3d,
        cell: wp.vec3d,  # cell edge [m]
        dims: wp.vec3i,
        periodic: wp.vec3i,  # 1 on axes that wrap (the particle's part beyond the box re-enters)
        inverse_unit: wp.float64,  # counts per m^3
        volume: wp.array3d(dtype=wp.int64),  # (nx, ny, nz) solid volume, fixed point
        work_count: wp.array(dtype=wp.int32),  # (1,) spheres left for the quadrature pass
        work: wp.array(dtype=wp.int32),  # (N,) their indices (in any order: the sums are exact)
    ):
        # The closed-form pass: spheres cut by the faces of at most one axis (the sphere, a cap,
        # a slab: most of them in cells of several diameters). The others are listed for
        # ``deposit_volume_quadrature``, so that its warps are full of quadrature work.
        i = wp.tid()
        x = wp.vec3d(position[i])
        r = radius[i]
        home, cut_at, below, mask, narrow = classify(x, r, origin, cell)
        if narrow != 0 or (mask != 0 and mask != 1 and mask != 2 and mask != 4):
            work[wp.atomic_add(work_count, 0, 1)] = i
            return
        lower = orthant_breaks_t()
        lower[0] = volume_below(r, r)
        for a in range(3):
            lower[1 << a] = volume_below(r, cut_at[a])
        deposit_cells(volume, r, home, cut_at, below, mask, lower, dims, periodic, inverse_unit)

    @wp.kernel(enable_backward=False, module="unique")
    def deposit_volume_quadrature(
        position: wp.array(dtype=vec3), radius: wp.array(dtype=wp.float64), origin: wp.vec3d, cell: wp.vec3d,
        dims: wp.vec3i, periodic: wp.vec3i, inverse_unit: wp.float64, volume: wp.array3d(dtype=wp.int64),
        work_count: wp.array(dtype=wp.int32), work: wp.array(dtype=wp.int32),
    ):
        # The spheres the closed-form pass listed (launched over all N; the rest return at once)
        k = wp.tid()
        if k >= work_count[0]:
            return
        i = work[k]
        x = wp.vec3d(position[i])
        r = radius[i]
        home, cut_at, below, mask, narrow = classify(x, r, origin, cell)
        if narrow != 0:
            # a cell narrower than the sphere: every overlapped cell by the general quadrature
            lo_c = wp.vec3i(0)
            hi_c = wp.vec3i(0)
            for a in range(3):
                lo_c[a] = int(wp.floor((x[a] - r - origin[a]) / cell[a]))
                hi_c[a] = int(wp.floor((x[a] + r - origin[a]) / cell[a]))
                if periodic[a] == 0:
                    lo_c[a] = wp.max(lo_c[a], 0)
                    hi_c[a] = wp.min(hi_c[a], dims[a] - 1)
            for cx in range(lo_c[0], hi_c[0] + 1):
                for cy in range(lo_c[1], hi_c[1] + 1):
                    for cz in range(lo_c[2], hi_c[2] + 1):
                        c_lo = origin + wp.cw_mul(wp.vec3d(wp.float64(cx), wp.float64(cy), wp.float64(cz)), cell)
                        add_volume(volume, cx, cy, cz, sphere_box_volume(r, c_lo - x, c_lo + cell - x), dims,
                                   periodic, inverse_unit)
            return
        # each axis cut by at most one face: at most 2 x 2 x 2 cells, one quadrature per pair of cut axes
        lower = orthant_breaks_t()
        lower[0] = volume_below(r, r)
        for a in range(3):
            lower[1 << a] = volume_below(r, cut_at[a])
        if mask & 3 == 3:
            lower[3] = orthant_volume(r, cut_at[0], cut_at[1], r)
        if mask & 5 == 5:
            lower[5] = orthant_volume(r, cut_at[0], cut_at[2], r)
        if mask & 6 == 6:
            lower[6] = orthant_volume(r, cut_at[1], cut_at[2], r)
        if mask == 7:
            lower[7] = orthant_volume(r, cut_at[0], cut_at[1], cut_at[2])
        deposit_cells(volume, r, home, cut_at, below, mask, lower, dims, periodic, inverse_unit)

    return deposit_volume, deposit_volume_quadrature


def deposit_solid_volume(position, radius, origin, cell, dims, periodic, unit, volume, work_count, work,
                         device) -> None:
    """Add each sphere's volume to the cells it overlaps, into ``volume`` (int64 fixed point of
    ``unit`` m^3 per count). position: the particles' positions (any float type), radius: float64
    (volume-equivalent radii); work_count (1,) and work (N,) int32 scratch. No host synchronisation."""
    closed_form, quadrature = volume_kernels(position.dtype._wp_scalar_type_)
    work_count.zero_()
    args = [position, radius, wp.vec3d(*np.asarray(origin, float)), wp.vec3d(*np.asarray(cell, float)),
            wp.vec3i(*(int(d) for d in dims)), wp.vec3i(*(int(p) for p in periodic)), 1.0 / unit]
    for kernel in (closed_form, quadrature):
        wp.launch(kernel, len(position), inputs=args, outputs=[volume, work_count, work], device=device)


def solid_volume_field(positions, radii, origin, cell, dims, device="cpu", periodic=(False, False, False)) -> np.ndarray:
    """Solid volume in each cell of the grid [origin, origin + dims * cell] [m^3], shape dims.

    positions (N, 3), radii (N,) [m]; the parts of spheres outside the grid are dropped, except
    along ``periodic`` axes, where they re-enter on the other side."""
    x = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(x),)).copy()
    dims = tuple(int(d) for d in dims)
    unit = float(SPHERE_VOLUME_FACTOR * r.max() ** 3) * 2.0**-VOLUME_FRACTION_BITS if len(r) else 1.0
    volume = wp.zeros(dims, dtype=wp.int64, device=device)
    deposit_solid_volume(wp.array(x, dtype=wp.vec3d, device=device), wp.array(r, dtype=wp.float64, device=device),
                         origin, cell, dims, periodic, unit, volume, wp.zeros(1, dtype=wp.int32, device=device),
                         wp.zeros(len(x), dtype=wp.int32, device=device), device)
    return volume.numpy().astype(np.float64) * unit


def porosity_field(positions, radii, origin, cell, dims, device="cpu", floor: float = POROSITY_FLOOR,
                   periodic=(False, False, False)) -> np.ndarray:
    """Porosity (void fraction) of each cell, shape dims, floored at ``floor``."""
    solid = solid_volume_field(positions, radii, origin, cell, dims, device, periodic) / float(np.prod(cell))
    return np.maximum(1.0 - solid, floor)
