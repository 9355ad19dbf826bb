"""The fluid: volume-averaged incompressible flow on a staggered grid, one JAX function per step.

Equations (Zhou, Kuang, Chu & Yu 2010, "model A": the fluid carries -eps grad p and each particle
-V grad p), for a fluid of constant density rho [kg/m^3] and viscosity mu [Pa s], porosity eps,
interstitial velocity u [m/s] and the excess pore pressure p = p_total - rho g.(x - lo) [Pa]
(gravity is carried by the hydrostatic part, so it does not appear)::

    d eps/dt + div(eps u) = 0
    rho eps (du/dt + u.grad u) = -eps grad p - (K u - Kv) + eps mu lap u

K [kg/(m^3 s)] and Kv [N/m^3] are the particles' drag coefficients and drag-weighted velocities
summed per face (:mod:`coupling.exchange`), so K u - Kv is the drag the particles exert on a unit
volume of fluid. The viscous term is eps mu lap u (the grad eps . grad u part is dropped: inside a
bed the drag dominates it by (d / cell)^2).

Discretisation: u on cell faces, p and eps at cell centres (a marker-and-cell grid); a face's
porosity is the mean of its two cells. One step of length dt treats the drag implicitly and
everything else but the pressure explicitly: with the predicted velocity

    u^ = (rho eps/dt u + Kv + eps (mu lap u - rho u.grad u)) / (rho eps/dt + K)

the new velocity is u^ - eps/(rho eps/dt + K) grad p, and continuity gives one variable-
coefficient Poisson equation for p,

    div(a grad p) = div(eps u^) + (eps - eps_prev)/dt,   a = eps^2 / (rho eps/dt + K),

solved by preconditioned conjugate gradients (preconditioner: the unit Laplacian with the same
boundary kinds, inverted by fast diagonalisation from jax-cfd, scaled by a's cell means), warm-
started from the previous pressure. Advection is first-order upwind. Boundary values (pressure,
inflow velocity) are traced inputs, so they can change every step without recompiling.

Boundary kinds, per side of each axis: ``periodic`` (both sides), ``pressure`` (a prescribed
excess pressure, i.e. a hydraulic head rho g h, on the face), ``velocity`` (a prescribed
superficial velocity eps u through the face, positive along +axis) and ``wall`` (impermeable,
no-slip for the tangential velocity). Face arrays have n faces along a periodic axis and n + 1
along any other.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .jaxcfd_compat import laplacian_inverse, make_grid


@dataclass(frozen=True)
class FluidConfig:
    """What a compiled fluid step depends on (hashable: the step is cached per config).

    dims: cells per axis; lo, hi: the grid's box [m]; kinds: per axis (lo kind, hi kind);
    density [kg/m^3], viscosity [Pa s]; dtype: "float32" or "float64"; advection: include
    rho u.grad u; tolerance: relative residual of the pressure solve; max_iterations: its cap."""

    dims: tuple
    lo: tuple
    hi: tuple
    kinds: tuple
    density: float
    viscosity: float
    dtype: str = "float64"
    advection: bool = True
    tolerance: float = 1e-10
    max_iterations: int = 500

    @property
    def spacing(self) -> np.ndarray:
        return (np.asarray(self.hi, float) - np.asarray(self.lo, float)) / np.asarray(self.dims)

    @property
    def cell_volume(self) -> float:
        return float(np.prod(self.spacing))

    def periodic(self, axis: int) -> bool:
        return self.kinds[axis][0] == "periodic"

    def face_shape(self, axis: int) -> tuple:
        shape = list(self.dims)
        shape[axis] += 0 if self.periodic(axis) else 1
        return tuple(shape)


class FluidState(NamedTuple):
    """velocity: three face arrays (interstitial u per axis) [m/s]; pressure: excess pore pressure
    at cell centres [Pa]; porosity: the cell porosity of the last step [-]."""

    velocity: tuple
    pressure: jax.Array
    porosity: jax.Array


def initial_state(cfg: FluidConfig, porosity=None, device=None) -> FluidState:
    """Fluid at rest at zero excess pressure (porosity 1 unless given), on a JAX device."""
    dt = np.dtype(cfg.dtype)
    eps = np.ones(cfg.dims, dt) if porosity is None else np.asarray(porosity, dt)
    put = functools.partial(jax.device_put, device=device)
    return FluidState(tuple(put(np.zeros(cfg.face_shape(a), dt)) for a in range(3)),
                      put(np.zeros(cfg.dims, dt)), put(eps))


# ---------------------------------------------------------------------------------- stencils
def _take(x, index: int, axis: int):
    return lax.slice_in_dim(x, index, index + 1, axis=axis) if index >= 0 else \
        lax.slice_in_dim(x, x.shape[axis] + index, x.shape[axis] + index + 1, axis=axis)


def _diff(x, axis: int):
    n = x.shape[axis]
    return lax.slice_in_dim(x, 1, n, axis=axis) - lax.slice_in_dim(x, 0, n - 1, axis=axis)


def face_average(cells, axis: int, periodic: bool):
    """Cell values onto the faces normal to ``axis`` (the mean of the two cells; a boundary face
    takes its one cell's value)."""
    if periodic:
        return 0.5 * (cells + jnp.roll(cells, 1, axis))
    n = cells.shape[axis]
    interior = 0.5 * (lax.slice_in_dim(cells, 0, n - 1, axis=axis) + lax.slice_in_dim(cells, 1, n, axis=axis))
    return jnp.concatenate([_take(cells, 0, axis), interior, _take(cells, -1, axis)], axis=axis)


def _boundary_faces(cfg: FluidConfig, axis: int, lo_value, hi_value, dtype):
    """A face array that is lo_value on the lower boundary face, hi_value on the upper, 0 inside."""
    shape = list(cfg.face_shape(axis))
    shape[axis] = 1
    inner = list(cfg.face_shape(axis))
    inner[axis] -= 2
    return jnp.concatenate([jnp.full(shape, lo_value, dtype), jnp.zeros(inner, dtype),
                            jnp.full(shape, hi_value, dtype)], axis=axis)


def _solved_mask(cfg: FluidConfig, axis: int) -> np.ndarray:
    """True on the faces whose velocity the step solves for (all but prescribed-flux faces)."""
    mask = np.ones(cfg.face_shape(axis), bool)
    if not cfg.periodic(axis):
        lo_kind, hi_kind = cfg.kinds[axis]
        index = [slice(None)] * 3
        index[axis] = 0
        mask[tuple(index)] = lo_kind == "pressure"
        index[axis] = -1
        mask[tuple(index)] = hi_kind == "pressure"
    return mask


def pressure_gradient(cfg: FluidConfig, p, axis: int, lo_pressure, hi_pressure):
    """dp/dx_axis on the faces normal to ``axis`` [Pa/m]; a pressure face uses its boundary value
    half a cell away, other boundary faces get 0."""
    h = cfg.spacing[axis]
    if cfg.periodic(axis):
        return (p - jnp.roll(p, 1, axis)) / h
    lo_kind, hi_kind = cfg.kinds[axis]
    zero = jnp.zeros_like(_take(p, 0, axis))
    lo = (_take(p, 0, axis) - lo_pressure) / (0.5 * h) if lo_kind == "pressure" else zero
    hi = (hi_pressure - _take(p, -1, axis)) / (0.5 * h) if hi_kind == "pressure" else zero
    return jnp.concatenate([lo, _diff(p, axis) / h, hi], axis=axis)


def divergence(cfg: FluidConfig, flux):
    """sum over axes of d(flux)/dx at cell centres, for three face arrays [flux / m]."""
    total = 0.0
    for axis in range(3):
        f = flux[axis]
        d = jnp.roll(f, -1, axis) - f if cfg.periodic(axis) else _diff(f, axis)
        total = total + d / cfg.spacing[axis]
    return total


def _pad(u, axis: int, lo_mode: str, hi_mode: str):
    """One ghost layer on each side along ``axis``: "wrap", "edge" (zero gradient) or "odd"
    (zero on the boundary: a no-slip wall for a tangential component)."""
    first, last = _take(u, 0, axis), _take(u, -1, axis)
    ghost = {"edge": (first, last), "odd": (-first, -last), "wrap": (last, first)}
    return jnp.concatenate([ghost[lo_mode][0], u, ghost[hi_mode][1]], axis=axis)


def _ghost_modes(cfg: FluidConfig, component: int, axis: int) -> tuple:
    if cfg.periodic(axis):
        return ("wrap", "wrap")
    if axis == component:
        return ("edge", "edge")
    return tuple("odd" if kind == "wall" else "edge" for kind in cfg.kinds[axis])


def _velocity_at_faces(cfg: FluidConfig, u, component: int, axis: int):
    """Velocity component ``axis`` at the faces of ``component`` (mean of the four around)."""
    if axis == component:
        return u[component]
    cells = face_average_back(u[axis], axis, cfg.periodic(axis))
    return face_average(cells, component, cfg.periodic(component))


def explicit_terms(cfg: FluidConfig, u):
    """mu lap u - rho (u.grad u) per component [N/m^3 per unit fluid fraction], upwind advection."""
    out = []
    for a in range(3):
        ua = u[a]
        lap = 0.0
        adv = 0.0
        for b in range(3):
            n = ua.shape[b]
            padded = _pad(ua, b, *_ghost_modes(cfg, a, b))
            minus = lax.slice_in_dim(padded, 0, n, axis=b)
            plus = lax.slice_in_dim(padded, 2, n + 2, axis=b)
            h = cfg.spacing[b]
            lap = lap + (plus - 2.0 * ua + minus) / (h * h)
            if cfg.advection:
                vb = _velocity_at_faces(cfg, u, a, b)
                adv = adv + jnp.where(vb > 0, vb * (ua - minus), vb * (plus - ua)) / h
        out.append(cfg.viscosity * lap - cfg.density * adv)
    return out


# ---------------------------------------------------------------------------------- pressure
def conjugate_gradient(operator, rhs, x0, preconditioner, tolerance: float, max_iterations: int):
    """Preconditioned CG for an SPD ``operator``; stops at |r| <= tolerance |rhs|.
    Returns (x, iterations, |r| / |rhs|)."""
    tiny = jnp.finfo(rhs.dtype).tiny
    rhs_norm = jnp.maximum(jnp.linalg.norm(rhs), tiny)
    r = rhs - operator(x0)
    z = preconditioner(r)
    state = (x0, r, z, jnp.vdot(r, z), 0)

    def unfinished(s):
        return (s[4] < max_iterations) & (jnp.linalg.norm(s[1]) > tolerance * rhs_norm)

    def iterate(s):
        x, r, d, rz, k = s
        ad = operator(d)
        alpha = rz / jnp.vdot(d, ad)
        x = x + alpha * d
        r = r - alpha * ad
        z = preconditioner(r)
        rz_new = jnp.vdot(r, z)
        return x, r, z + (rz_new / rz) * d, rz_new, k + 1

    x, r, _, _, k = lax.while_loop(unfinished, iterate, state)
    return x, k, jnp.linalg.norm(r) / rhs_norm


@functools.cache
def make_step(cfg: FluidConfig):
    """The jitted fluid step for ``cfg``:

    ``step(state, porosity, drag_coefficient, drag_velocity, pressure_porosity, boundary_values, dt)`` ->
    ``(new_state, pressure_gradient, info)`` with porosity (cells) the particles' porosity now, drag_coefficient K,
    drag_velocity Kv and pressure_porosity (the porosity the pressure gradient acts through: the
    drag's, :mod:`coupling.exchange`; :func:`face_porosities` without particles) three face arrays each, boundary_values a (3, 2) array (pressure [Pa] on
    pressure sides, superficial velocity [m/s] on velocity sides, ignored elsewhere) and dt [s].
    pressure_gradient: the new pressure's gradient on the three sets of faces [Pa/m]; info: pressure iterations, relative residual, continuity error max|div(eps u) + d eps/dt| dt,
    Courant number max |u| dt / h."""
    dtype = np.dtype(cfg.dtype)
    solved = [jnp.asarray(_solved_mask(cfg, a)) for a in range(3)]
    singular = not any(k == "pressure" for pair in cfg.kinds for k in pair)
    invert_laplacian = laplacian_inverse(make_grid(cfg.dims, cfg.lo, cfg.hi), cfg.kinds, dtype)
    rho = cfg.density

    def step(state: FluidState, porosity, drag_coefficient, drag_velocity, pressure_porosity, boundary_values, dt):
        u = state.velocity
        eps = porosity
        eps_face = [face_average(eps, a, cfg.periodic(a)) for a in range(3)]
        eps_p = pressure_porosity
        terms = explicit_terms(cfg, u)
        u_hat, coeff, fixed_flux = [], [], []
        for a in range(3):
            inertia = rho * eps_face[a] / dt
            denom = inertia + drag_coefficient[a]
            u_hat.append((inertia * u[a] + drag_velocity[a] + eps_face[a] * terms[a]) / denom)
            coeff.append(jnp.where(solved[a], eps_face[a] * eps_p[a] / denom, 0.0))
            if cfg.periodic(a):
                fixed_flux.append(jnp.zeros(cfg.face_shape(a), dtype))
            else:
                lo, hi = (boundary_values[a, s] if cfg.kinds[a][s] == "velocity" else 0.0 for s in (0, 1))
                fixed_flux.append(_boundary_faces(cfg, a, lo, hi, dtype))
        zero = jnp.zeros((), dtype)

        def gradients(p, homogeneous: bool):
            return [pressure_gradient(cfg, p, a, zero if homogeneous else boundary_values[a, 0],
                                      zero if homogeneous else boundary_values[a, 1]) for a in range(3)]

        source = (eps - state.porosity) / dt
        predicted_flux = [jnp.where(solved[a], eps_face[a] * u_hat[a], fixed_flux[a]) for a in range(3)]
        boundary_part = [coeff[a] * g for a, g in enumerate(gradients(jnp.zeros(cfg.dims, dtype), False))]
        rhs = divergence(cfg, predicted_flux) + source - divergence(cfg, boundary_part)

        def operator(p):
            return -divergence(cfg, [coeff[a] * g for a, g in enumerate(gradients(p, True))])

        cell_scale = sum(face_average_back(coeff[a], a, cfg.periodic(a)) for a in range(3)) / 3.0
        inv_sqrt = 1.0 / jnp.sqrt(jnp.maximum(cell_scale, jnp.finfo(dtype).tiny))

        def preconditioner(r):
            z = -inv_sqrt * invert_laplacian(inv_sqrt * r)
            return z - jnp.mean(z) if singular else z

        b = -rhs
        if singular:
            b = b - jnp.mean(b)
        p, iterations, residual = conjugate_gradient(operator, b, state.pressure, preconditioner,
                                                     cfg.tolerance, cfg.max_iterations)
        if singular:
            p = p - jnp.mean(p)
        grads = gradients(p, False)
        flux = [jnp.where(solved[a], eps_face[a] * u_hat[a] - coeff[a] * grads[a], fixed_flux[a]) for a in range(3)]
        velocity = tuple(flux[a] / eps_face[a] for a in range(3))
        # a prescribed-flux face (velocity, wall) solves no pressure; the gradient its fluid's
        # momentum balance asks for, rho eps du/dt = -eps_p grad p - (K u - Kv) + eps (mu lap u - rho u.grad u),
        # is what the particles beside it feel (with 0 there they lost their share of the bed's pressure drop)
        grads = [jnp.where(solved[a], grads[a],
                           (eps_face[a] * (terms[a] - rho * (velocity[a] - u[a]) / dt)
                            - (drag_coefficient[a] * velocity[a] - drag_velocity[a])) / eps_p[a]) for a in range(3)]
        continuity = jnp.max(jnp.abs(divergence(cfg, flux) + source)) * dt
        courant = jnp.max(jnp.stack([jnp.max(jnp.abs(velocity[a])) * dt / cfg.spacing[a] for a in range(3)]))
        info = {"iterations": iterations, "residual": residual, "continuity": continuity, "courant": courant}
        return FluidState(velocity, p, eps), tuple(grads), info

    return jax.jit(step)


def face_porosities(cfg: FluidConfig, porosity) -> list:
    """The face porosities of cell ``porosity`` (each face's mean of its two cells): a step's
    ``pressure_porosity`` for a fluid whose drag is spread like its volume (no particles' own)."""
    return [face_average(jnp.asarray(porosity), a, cfg.periodic(a)) for a in range(3)]


def face_average_back(faces, axis: int, periodic: bool):
    """Face values back to cell centres (the mean of a cell's two faces normal to ``axis``)."""
    if periodic:
        return 0.5 * (faces + jnp.roll(faces, -1, axis))
    n = faces.shape[axis]
    return 0.5 * (lax.slice_in_dim(faces, 0, n - 1, axis=axis) + lax.slice_in_dim(faces, 1, n, axis=axis))
