"""The fluid step alone (coupling.fluid, JAX on the CPU): steady porous flow against Darcy and
Ergun, the discrete viscous decay, continuity with a changing porosity, traced boundary values."""

import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)  # tests only: the library never sets it
import jax.numpy as jnp  # noqa: E402

from coupling.drag import drag_coefficient  # noqa: E402
from coupling.fluid import FluidConfig, face_porosities, initial_state, make_step  # noqa: E402

RHO, MU = 1000.0, 1.0e-3
PERIODIC = ("periodic", "periodic")


def column(kinds_z, dims=(3, 2, 12), height=0.12, **kw):
    return FluidConfig(dims=dims, lo=(0.0, 0.0, 0.0), hi=(0.03, 0.02, height), kinds=(PERIODIC, PERIODIC, kinds_z),
                       density=RHO, viscosity=MU, **kw)


def uniform_faces(cfg, value):
    return [jnp.full(cfg.face_shape(a), value) for a in range(3)]


def run(cfg, porosity, resistance, values, dt, steps):
    """Steps of a fluid whose drag coefficient per face is resistance(state) (a callable) or fixed."""
    step = make_step(cfg)
    state = initial_state(cfg, porosity)
    zeros = uniform_faces(cfg, 0.0)
    info = None
    for _ in range(steps):
        k = resistance(state) if callable(resistance) else resistance
        state, _, info = step(state, jnp.asarray(porosity), k, zeros, face_porosities(cfg, porosity),
                              jnp.asarray(values), dt)
    return state, info


def test_darcy_column_pressure_boundaries():
    # uniform porosity and drag coefficient K: -eps dp/dz = K u, so U = eps u = eps^2 dp / (L K)
    cfg = column(("pressure", "pressure"))
    eps, k, dp = 0.4, 3.0e4, 100.0
    state, info = run(cfg, np.full(cfg.dims, eps), uniform_faces(cfg, k), [[0, 0], [0, 0], [dp, 0.0]], 1e-2, 300)
    flux = eps * np.asarray(state.velocity[2])
    expected = eps**2 * dp / (0.12 * k)
    assert np.abs(flux / expected - 1.0).max() < 1e-12
    assert np.abs(np.asarray(state.velocity[0])).max() < 1e-15
    # the pressure falls linearly from dp to 0 between the boundary faces
    z = (np.arange(12) + 0.5) * 0.01
    assert np.allclose(np.asarray(state.pressure), dp * (1.0 - z / 0.12), rtol=0, atol=1e-10 * dp)
    assert float(info["continuity"]) < 1e-14


def test_ergun_column_inflow_velocity():
    # prescribed superficial inflow U at the bottom, head 0 at the top; drag from the Ergun law of
    # coupling.drag on a bed of d = 1 mm spheres: the steady pressure gradient is Ergun's
    d, eps, superficial = 1.0e-3, 0.42, 4.0e-3
    cfg = column(("velocity", "pressure"))
    spheres_per_volume = (1.0 - eps) / (np.pi / 6.0 * d**3)

    def resistance(state):
        out = []
        for a in range(3):
            slip = np.abs(np.asarray(state.velocity[a]))
            k = drag_coefficient("ergun_wen_yu", d, eps, slip if a == 2 else np.zeros_like(slip), RHO, MU)
            out.append(jnp.asarray(k * spheres_per_volume))
        return out

    state, info = run(cfg, np.full(cfg.dims, eps), resistance, [[0, 0], [0, 0], [superficial, 0.0]], 5e-3, 400)
    p = np.asarray(state.pressure)[0, 0]
    gradient = -(p[-2] - p[2]) / (0.01 * (len(p) - 4))
    ergun = (150.0 * MU * (1 - eps) ** 2 * superficial / (eps**3 * d**2)
             + 1.75 * RHO * (1 - eps) * superficial**2 / (eps**3 * d))
    assert abs(gradient / ergun - 1.0) < 1e-10
    # continuity: the superficial velocity is U everywhere, to the pressure solve's relative residual
    # (cfg.tolerance, 1e-10; the cell next to the inlet was 2.1e-12 off with jax 0.10, 1e-13 before)
    assert np.abs(eps * np.asarray(state.velocity[2]) / superficial - 1.0).max() < cfg.tolerance


def test_viscous_decay_matches_the_discrete_operator():
    # a shear wave u_x = sin(2 pi z / L) in a fully periodic fluid decays by exactly
    # 1 - dt nu 4 sin^2(k h / 2) / h^2 per step (explicit viscous term; no pressure, no advection)
    n, length, dt = 16, 0.016, 0.05
    cfg = FluidConfig(dims=(2, 2, n), lo=(0, 0, 0), hi=(0.002, 0.002, length), kinds=(PERIODIC,) * 3,
                      density=RHO, viscosity=MU)
    step = make_step(cfg)
    z = (np.arange(n) + 0.5) * length / n
    wave = np.broadcast_to(np.sin(2 * np.pi * z / length), cfg.face_shape(0)).copy()
    state = initial_state(cfg)
    state = state._replace(velocity=(jnp.asarray(wave), *state.velocity[1:]))
    zeros = uniform_faces(cfg, 0.0)
    steps = 40
    for _ in range(steps):
        state, _, info = step(state, jnp.ones(cfg.dims), zeros, zeros, face_porosities(cfg, jnp.ones(cfg.dims)),
                              jnp.zeros((3, 2)), dt)
    h = length / n
    factor = 1.0 - dt * (MU / RHO) * 4.0 * np.sin(np.pi / n) ** 2 / h**2
    assert np.allclose(np.asarray(state.velocity[0]), wave * factor**steps, rtol=0, atol=1e-13)
    assert float(info["iterations"]) == 0  # nothing to project


def test_continuity_with_changing_porosity_in_a_closed_box():
    # walls everywhere (a singular pressure problem); the porosity changes between steps while its
    # total stays fixed (solid moving around): the discrete continuity holds to the solve's
    # tolerance (relative residual 1e-13 of a right-hand side ~ 0.01 sqrt(120) / dt)
    cfg = FluidConfig(dims=(4, 5, 6), lo=(0, 0, 0), hi=(0.04, 0.05, 0.06), kinds=(("wall", "wall"),) * 3,
                      density=RHO, viscosity=MU, tolerance=1e-13)
    step = make_step(cfg)
    rng = np.random.default_rng(3)
    eps = 0.5 + 0.1 * rng.random(cfg.dims)
    state = initial_state(cfg, eps)
    drag = [jnp.asarray(1e3 * (1 + rng.random(cfg.face_shape(a)))) for a in range(3)]
    drag_velocity = [jnp.asarray(1e-1 * rng.standard_normal(cfg.face_shape(a))) for a in range(3)]
    for _ in range(5):
        change = 0.01 * rng.standard_normal(cfg.dims)
        eps = eps + change - change.mean()
        state, _, info = step(state, jnp.asarray(eps), drag, drag_velocity, face_porosities(cfg, eps),
                              jnp.zeros((3, 2)), 1e-2)
        assert float(info["continuity"]) < 1e-13
        assert float(info["residual"]) < 1e-13
        for a in range(3):  # no flow through the walls
            u = np.moveaxis(np.asarray(state.velocity[a]), a, 0)
            assert np.abs(u[[0, -1]]).max() == 0.0


def test_boundary_values_are_traced():
    # a ramped head reuses the compiled step: one compilation for many boundary values
    cfg = column(("pressure", "pressure"), dims=(2, 2, 4))
    step = make_step(cfg)
    state = initial_state(cfg, np.full(cfg.dims, 0.5))
    k = uniform_faces(cfg, 1e4)
    zeros = uniform_faces(cfg, 0.0)
    sizes = []
    for dp in (1.0, 2.0, 5.0, 7.0):
        state, _, _ = step(state, jnp.full(cfg.dims, 0.5), k, zeros, face_porosities(cfg, jnp.full(cfg.dims, 0.5)),
                          jnp.array([[0, 0], [0, 0], [dp, 0.0]]), 1e-2)
        sizes.append(step._cache_size())
    assert sizes[1:] == [sizes[1]] * 3  # (the first call's input arrays differ in placement, not in values)
