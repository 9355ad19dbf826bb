"""Fluid-particle drag laws as Warp functions (no JAX).

Each law gives the drag coefficient ``k`` [kg/s] of one sphere, so that the drag force on it is
F = k (u - v) [N], from the sphere's diameter d [m], the local porosity eps [-], the slip speed
|u - v| [m/s] (u the interstitial fluid velocity, v the particle's), the fluid density rho
[kg/m^3] and viscosity mu [Pa s]. The pressure-gradient (buoyancy) force is separate, so the drag
summed over the particles of a unit volume is eps times the bed's pressure gradient.

- ``ergun_wen_yu`` (Gidaspow 1994): Ergun for eps < 0.8, Wen & Yu above. With the exchange
  coefficient beta [kg/(m^3 s)] of a unit volume, k = beta V_p / (1 - eps):
  Ergun beta = 150 (1-eps)^2 mu / (eps d^2) + 1.75 (1-eps) rho |u-v| / d;
  Wen-Yu beta = 3/4 C_d eps (1-eps) rho |u-v| / d eps^-2.65, C_d = 24/Re (1 + 0.15 Re^0.687)
  (Schiller-Naumann, Re = eps rho d |u-v| / mu < 1000; 0.44 above). The switch is discontinuous
  (up to ~2x at eps = 0.8, the law's known flaw).
- ``di_felice`` (Di Felice 1994): F = 1/2 C_d rho (pi d^2 / 4) eps^2 |u-v| (u-v) eps^-chi with
  C_d = (0.63 + 4.8 / sqrt(Re))^2 (Dallavalle), Re = eps rho d |u-v| / mu,
  chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2).
- ``beetstra`` (Beetstra, van der Hoef & Kuipers 2007, from lattice-Boltzmann simulations of
  random arrays): k = 3 pi mu d eps F(phi, Re) with phi = 1 - eps and the superficial
  Re = eps rho d |u-v| / mu, F = F0 + F1,
  F0 = 10 phi / eps^2 + eps^2 (1 + 1.5 sqrt(phi)),
  F1 = 0.413 Re / (24 eps^2) (1/eps + 3 phi eps + 8.4 Re^-0.343) / (1 + 10^(3 phi) Re^-(1 + 4 phi)/2):
  Stokes' drag for a lone sphere at low Re, smooth in eps (no switch).

Still to come: the averaging of the resistance onto the faces of the fluid grid.
"""

import functools

import numpy as np
import warp as wp

LAWS = ("ergun_wen_yu", "di_felice", "beetstra")
GIDASPOW_SWITCH = 0.8


@functools.cache
def make_drag_laws(ft):
    """The drag-coefficient functions for one float type, {name: wp.func}."""
    tiny = ft(1.0e-30)
    # constants built here in the law's precision (a literal like np.pi / 6 inside a Warp function
    # would be a float32 constant)
    sixth_pi = ft(np.pi / 6.0)
    quarter_pi = ft(np.pi / 4.0)
    ln10 = ft(np.log(10.0))
    pi = ft(np.pi)

    @wp.func
    def ergun_wen_yu(d: ft, eps: ft, slip: ft, rho: ft, mu: ft):
        solid = ft(1.0) - eps
        volume = sixth_pi * d * d * d
        beta = ft(0.0)
        if eps < ft(GIDASPOW_SWITCH):
            beta = ft(150.0) * solid * solid * mu / (eps * d * d) + ft(1.75) * solid * rho * slip / d
        else:
            re = eps * rho * d * slip / mu
            cd_slip = ft(0.44) * slip  # C_d |u - v|, written to stay finite as the slip goes to 0
            if re < ft(1000.0):
                cd_slip = ft(24.0) * mu / (eps * rho * d) * (ft(1.0) + ft(0.15) * wp.pow(re, ft(0.687)))
            beta = ft(0.75) * cd_slip * eps * solid * rho / d * wp.pow(eps, ft(-2.65))
        return beta * volume / wp.max(solid, tiny)

    @wp.func
    def di_felice(d: ft, eps: ft, slip: ft, rho: ft, mu: ft):
        re = wp.max(eps * rho * d * slip / mu, tiny)
        # C_d |u - v| = (0.63 sqrt|u - v| + 4.8 sqrt(mu / (eps rho d)))^2: finite (Stokes-like) at zero slip
        root = ft(0.63) * wp.sqrt(slip) + ft(4.8) * wp.sqrt(mu / (eps * rho * d))
        lg = wp.log(re) / ln10
        chi = ft(3.7) - ft(0.65) * wp.exp(-(ft(1.5) - lg) * (ft(1.5) - lg) / ft(2.0))
        return ft(0.5) * root * root * rho * quarter_pi * d * d * eps * eps * wp.pow(eps, -chi)

    @wp.func
    def beetstra(d: ft, eps: ft, slip: ft, rho: ft, mu: ft):
        phi = ft(1.0) - eps
        re = wp.max(eps * rho * d * slip / mu, tiny)
        f0 = ft(10.0) * phi / (eps * eps) + eps * eps * (ft(1.0) + ft(1.5) * wp.sqrt(phi))
        f1 = (ft(0.413) * re / (ft(24.0) * eps * eps)
              * (ft(1.0) / eps + ft(3.0) * phi * eps + ft(8.4) * wp.pow(re, ft(-0.343)))
              / (ft(1.0) + wp.pow(ft(10.0), ft(3.0) * phi) * wp.pow(re, -(ft(1.0) + ft(4.0) * phi) / ft(2.0))))
        return ft(3.0) * pi * mu * d * eps * (f0 + f1)

    return {"ergun_wen_yu": ergun_wen_yu, "di_felice": di_felice, "beetstra": beetstra}


@functools.cache
def _evaluate_kernel(law: str):
    f = make_drag_laws(wp.float64)[law]

    @wp.kernel(enable_backward=False, module="unique")
    def evaluate(d: wp.array(dtype=wp.float64), eps: wp.array(dtype=wp.float64), slip: wp.array(dtype=wp.float64),
                 rho: wp.float64, mu: wp.float64, out: wp.array(dtype=wp.float64)):
        i = wp.tid()
        out[i] = f(d[i], eps[i], slip[i], rho, mu)

    return evaluate


def drag_coefficient(law: str, d, eps, slip, rho: float, mu: float, device="cpu") -> np.ndarray:
    """Evaluate a law's coefficient k [kg/s] for arrays of (d, eps, slip) (float64, on ``device``)."""
    if law not in LAWS:
        raise ValueError(f"drag law {law!r}: must be one of {', '.join(repr(x) for x in LAWS)}")
    d, eps, slip = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (d, eps, slip)))
    out = wp.zeros(d.size, dtype=wp.float64, device=device)
    arrays = [wp.array(np.ascontiguousarray(v).ravel(), dtype=wp.float64, device=device) for v in (d, eps, slip)]
    wp.launch(_evaluate_kernel(law), d.size, inputs=[*arrays, float(rho), float(mu)], outputs=[out], device=device)
    return out.numpy().reshape(d.shape)


def schiller_naumann_terminal_velocity(diameter: float, particle_density: float, fluid_density: float,
                                       viscosity: float, gravity: float = 9.81) -> float:
    """The settling speed [m/s] of one sphere in unbounded fluid at which Schiller-Naumann drag,
    3 pi mu d v (1 + 0.15 Re^0.687) with Re = rho d v / mu, balances its buoyant weight
    (bisection; a reference for examples and studies)."""
    weight = (particle_density - fluid_density) * gravity * np.pi / 6 * diameter**3
    lo, hi = 1e-12, 100.0
    for _ in range(200):
        v = 0.5 * (lo + hi)
        re = fluid_density * v * diameter / viscosity
        drag = 3 * np.pi * viscosity * diameter * v * (1 + 0.15 * re**0.687)
        lo, hi = (v, hi) if drag < weight else (lo, v)
    return 0.5 * (lo + hi)

