"""One sphere under gravity on a rigid plane: bounce heights, time to rest, resting overlap."""

import math

import numpy as np
import pytest
from helpers import legacy_dt, single_sphere_on_plane

import warpdem as wd

G = 9.81


def _drop(clip, e=0.9, k=1e4, mass=1e-3, h0=0.1, duration=3.0):
    """VALIDATION.md example: m = 1 g, k = 1e4 N/m, e = 0.9, dropped from h0 = 0.1 m.

    Samples the gap every 0.1 ms (the sphere moves < 0.15 mm, apex heights are resolved to
    g (0.1 ms)^2 / 8 ~ 1e-8 m)."""
    r = 0.005
    rho = mass / (4 / 3 * math.pi * r**3)
    scene = single_sphere_on_plane({"density": rho, "normal_stiffness": k, "friction": 0.0, "restitution": e}, r,
                                   r + h0, 0.0, contact="linear", gravity=(0, 0, -G), clip_normal_force=clip,
                                   pair={"normal_stiffness": k})
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.05))  # ~130 steps per contact
    chunk = int(round(1e-4 / sim.dt))
    gaps, times = [], []
    while sim.time < duration:
        sim.step(chunk)
        gaps.append(sim.positions()[0, 2] - r)
        times.append(sim.time)
    return np.array(gaps), np.array(times)


def _apexes(gap):
    inner = gap[1:-1]
    return inner[(inner > gap[:-2]) & (inner >= gap[2:]) & (inner > 0)]


def test_linear_drop_bounce_heights_and_time_to_rest():
    """Unclipped linear law: e is speed independent, so h_n = e^2n h0 and the sphere comes to rest
    at sqrt(2 h0/g)(1+e)/(1-e) = 2.7129 s (VALIDATION.md)."""
    e, h0 = 0.9, 0.1
    gap, times = _drop(clip=False)
    heights = _apexes(gap)[:5] / h0
    assert heights == pytest.approx([e ** (2 * n) for n in range(1, 6)], rel=5e-3)
    t_rest = times[np.flatnonzero(gap > 0)[-1]]  # last sample in flight
    assert math.sqrt(2 * h0 / G) * (1 + e) / (1 - e) == pytest.approx(2.7129, rel=1e-4)
    assert t_rest == pytest.approx(2.7129, rel=5e-3)
    assert abs(gap[-1]) < 1e-5  # resting, overlap mg/k ~ 1 um


def test_linear_drop_clipped_bounces_higher():
    """With the normal force clipped at zero (the default) the contact ends before the spring is
    back at zero overlap, so the sphere leaves faster: e_eff > e (documented in docs/physics.md)."""
    e, h0 = 0.9, 0.1
    first = _apexes(_drop(clip=True, duration=0.6)[0])[0] / h0
    e_eff = math.sqrt(first)
    assert e < e_eff < e + 0.01


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_resting_overlap_linear(precision):
    k, mass, r = 1e4, 1e-3, 0.005
    rho = mass / (4 / 3 * math.pi * r**3)
    scene = single_sphere_on_plane({"density": rho, "normal_stiffness": k, "friction": 0.0, "restitution": 0.3}, r,
                                   r, 0.0, contact="linear", gravity=(0, 0, -G), precision=precision,
                                   pair={"normal_stiffness": k})
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.2)
    overlap = r - sim.positions()[0, 2]
    assert overlap == pytest.approx(mass * G / k, rel=1e-6, abs=_position_resolution(r, precision))


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_resting_overlap_hertz(precision):
    young, nu, rho, r = 1e8, 0.3, 2500.0, 0.005
    scene = single_sphere_on_plane({"density": rho, "young": young, "poisson": nu, "friction": 0.0,
                                    "restitution": 0.3}, r, r, 0.0, gravity=(0, 0, -G), precision=precision)
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.05)
    mass = rho * 4 / 3 * math.pi * r**3
    expected = (3 * mass * G / (4 * young / (1 - nu**2) * math.sqrt(r))) ** (2 / 3)
    overlap = r - sim.positions()[0, 2]
    assert overlap == pytest.approx(expected, rel=1e-6, abs=_position_resolution(r, precision))


def _position_resolution(z, precision):
    """A resting sphere settles to within a few units in the last place of its position: once
    dt*v drops below half an ulp the position stops moving while a residual force remains.
    float32 at z = 5 mm: ulp 4.7e-10 m, i.e. 0.05 % of a 1 um overlap."""
    return 0.0 if precision == "float64" else 4 * float(np.spacing(np.float32(z)))
