"""Torque-free rigid bodies with the symplectic splitting of warpdem.rigid_rotation (superquadric
issue, part 2): symmetric-top precession rate, energy and |L| of an asymmetric body."""

import functools

import numpy as np
import pytest
import warp as wp

from warpdem.shapes.rotation import make_free_rotation


@functools.cache
def _kernel():
    free_rotation = make_free_rotation(wp.float64)

    @wp.kernel(module="unique")
    def advance(q: wp.array(dtype=wp.quatd), pi: wp.array(dtype=wp.vec3d), inertia: wp.vec3d, dt: wp.float64,
                steps: int, q_hist: wp.array2d(dtype=wp.quatd), pi_hist: wp.array2d(dtype=wp.vec3d), every: int):
        i = wp.tid()
        qi = q[i]
        pii = pi[i]
        for n in range(steps):
            qi, pii = free_rotation(qi, pii, inertia, dt)
            if (n + 1) % every == 0:
                q_hist[(n + 1) / every - 1, i] = qi
                pi_hist[(n + 1) / every - 1, i] = pii

    return advance


def _run(inertia, omega_body, dt, steps, every=1):
    """Integrate one body from the identity orientation; returns (q, pi) histories (numpy)."""
    inertia = np.asarray(inertia, float)
    pi0 = inertia * np.asarray(omega_body, float)
    q = wp.array([wp.quatd(0.0, 0.0, 0.0, 1.0)], dtype=wp.quatd, device="cpu")
    pi = wp.array([pi0], dtype=wp.vec3d, device="cpu")
    rows = steps // every
    q_hist = wp.zeros((rows, 1), dtype=wp.quatd, device="cpu")
    pi_hist = wp.zeros((rows, 1), dtype=wp.vec3d, device="cpu")
    wp.launch(_kernel(), 1, inputs=[q, pi, wp.vec3d(*inertia), dt, steps, q_hist, pi_hist, every], device="cpu")
    return q_hist.numpy()[:, 0], pi_hist.numpy()[:, 0]


def _rotate(q, v):
    """Rotate vectors v (N, 3) by unit quaternions q (N, 4) stored as (x, y, z, w)."""
    u, w = q[:, :3], q[:, 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def test_symmetric_top_precesses_at_the_analytic_rate():
    """I1 = I2 = 1, I3 = 2: in the body frame (omega_1, omega_2) turns about e3 at
    Omega = (I3 - I1)/I1 omega_3 = 2 rad/s (Euler's equations); the splitting is second order, so
    the phase error after T = 10 s at dt = 1e-3 is O(dt^2) ~ 1e-5 rad x Omega T."""
    inertia, omega, dt, steps = (1.0, 1.0, 2.0), (0.3, 0.0, 2.0), 1e-3, 10000
    q, pi = _run(inertia, omega, dt, steps)
    t = dt * np.arange(1, steps + 1)
    big_omega = (inertia[2] - inertia[0]) / inertia[0] * omega[2]
    phase = np.unwrap(np.arctan2(pi[:, 1], pi[:, 0]))
    # Euler: omega_1' = (I2 - I3)/I1 omega_2 omega_3, omega_2' = (I3 - I1)/I2 omega_3 omega_1, so
    # d(omega_1 + i omega_2)/dt = i Omega (omega_1 + i omega_2): the phase grows as Omega t
    assert phase[-1] == pytest.approx(big_omega * t[-1], rel=1e-5)
    assert np.abs(np.linalg.norm(q, axis=1) - 1.0).max() < 1e-12


def test_asymmetric_body_conserves_angular_momentum_and_energy():
    """I = (1, 2, 3) spinning close to the unstable middle axis (it tumbles): over 50 s (many
    tumbling periods) the space-frame L is constant to round-off, and the energy error stays
    bounded (no drift) and falls like dt^2: measured 2.7e-8 at dt = 2e-3, 6.8e-9 at 1e-3."""
    inertia, omega = np.array([1.0, 2.0, 3.0]), (0.1, 1.0, 0.1)
    l0 = inertia * np.asarray(omega)
    e0 = 0.5 * (l0**2 / inertia).sum()
    errors = []
    for dt in (2e-3, 1e-3):
        q, pi = _run(inertia, omega, dt, int(round(50.0 / dt)), every=10)
        assert np.abs(_rotate(q, pi) - l0).max() < 1e-11 * np.linalg.norm(l0)
        assert np.abs(pi[:, 1]).min() < 0.5 * abs(l0[1])  # it really tumbles
        energy = 0.5 * (pi**2 / inertia).sum(axis=1)
        errors.append(np.abs(energy / e0 - 1.0).max())
        half = len(energy) // 2  # bounded: the second half of the run is no worse than the first
        assert np.abs(energy[half:] / e0 - 1).max() < 1.5 * np.abs(energy[:half] / e0 - 1).max()
    assert errors[1] < 1e-7
    assert 3.0 < errors[0] / errors[1] < 5.0  # second order
