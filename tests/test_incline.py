"""Tangential history and rotation: a sphere on an incline rolls or slides; a sliding sphere
starts rolling; constant-torque rolling resistance decelerates a rolling sphere.

The incline is the plane z = 0 with gravity tilted by theta. Accelerations are fitted to the
velocity between t1 and t2, after the first normal settling (the sphere starts just touching).
"""

import math

import numpy as np
import pytest
from helpers import RIGID, legacy_dt, single_sphere_on_plane

import warpdem as wd

G = 9.81
R = 0.005
BALL = {"density": 2500.0, "young": 1e7, "poisson": 0.25, "restitution": 0.3}


def _on_plane(friction, gravity, v0=0.0, rolling_friction=0.0, rolling="none", precision="float64"):
    wall = {"young": RIGID, "poisson": 0.3, "friction": friction, "restitution": 0.3,
            "rolling_friction": rolling_friction}
    scene = single_sphere_on_plane({**BALL, "friction": friction, "rolling_friction": rolling_friction}, R, R, 0.0,
                                   gravity=gravity, wall=wall, precision=precision, rolling=rolling)
    scene.particles.velocity[0] = (v0, 0.0, 0.0)
    return wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.1))


def _acceleration(sim, t1=0.05, t2=0.25):
    sim.run(duration=t1)
    v1, s1 = sim.velocities()[0, 0], sim.time
    sim.run(duration=t2 - t1)
    return (sim.velocities()[0, 0] - v1) / (sim.time - s1)


@pytest.mark.parametrize("friction, expected, mode", [(0.3, 3.5036, "rolls"), (0.1, 4.0554, "slides")])
def test_incline_30_degrees(friction, expected, mode):
    theta = math.radians(30)
    gravity = (G * math.sin(theta), 0.0, -G * math.cos(theta))
    # theory: rolls at 5/7 g sin(theta) if tan(theta) <= 3.5 mu, else slides at g (sin - mu cos)
    rolls = math.tan(theta) <= 3.5 * friction
    theory = 5 / 7 * G * math.sin(theta) if rolls else G * (math.sin(theta) - friction * math.cos(theta))
    assert (mode == "rolls") == rolls and theory == pytest.approx(expected, rel=1e-4)
    sim = _on_plane(friction, gravity)
    assert _acceleration(sim) == pytest.approx(expected, rel=5e-3)
    slip = sim.velocities()[0, 0] - R * sim.angular_velocities()[0, 1]  # contact point speed
    if rolls:
        assert abs(slip) < 1e-3 * sim.velocities()[0, 0]
    else:
        assert slip > 0.1 * sim.velocities()[0, 0]


def test_sliding_sphere_starts_rolling():
    """Launched at v0 without spin on a level plane: rolls at 5/7 v0 after t = 2 v0 / (7 mu g)."""
    mu, v0 = 0.2, 0.5
    sim = _on_plane(mu, (0.0, 0.0, -G), v0=v0)
    t_roll = 2 * v0 / (7 * mu * G)
    sim.run(duration=0.5 * t_roll)
    slipping_speed = sim.velocities()[0, 0]
    assert slipping_speed == pytest.approx(v0 - mu * G * sim.time, rel=5e-3)
    sim.run(duration=t_roll)  # well past the onset of rolling
    v, w = sim.velocities()[0, 0], sim.angular_velocities()[0, 1]
    assert v == pytest.approx(5 / 7 * v0, rel=5e-3)
    assert R * w == pytest.approx(v, rel=1e-3)


def test_constant_torque_rolling_resistance():
    """Torque mu_r R Fn against rolling decelerates a rolling sphere at 5/7 mu_r g (I = 2/5 m R^2)."""
    mu_r, v0 = 0.05, 0.3
    sim = _on_plane(0.5, (0.0, 0.0, -G), v0=v0, rolling_friction=mu_r, rolling="constant_torque")
    sim.solver.state.angular_velocity.assign(np.array([[0.0, v0 / R, 0.0]]))  # rolling from the start
    a = _acceleration(sim, 0.02, 0.2)
    assert a == pytest.approx(-5 / 7 * mu_r * G, rel=5e-3)
    # and it stops and stays stopped (the torque is limited to what stops the relative rotation)
    sim.run(duration=v0 / (5 / 7 * mu_r * G))
    assert abs(sim.velocities()[0, 0]) < 1e-4 and abs(sim.angular_velocities()[0, 1]) < 1e-4 / R


def test_sphere_on_a_moving_belt_ends_rolling_at_two_sevenths():
    """A plane moving tangentially at V (a belt) drags a sphere at rest: in the belt frame it is
    the sliding-to-rolling problem, so the sphere ends at 2/7 V, rolling on the belt."""
    belt = 0.4
    wall = {"young": RIGID, "poisson": 0.3, "friction": 0.3, "restitution": 0.3}
    scene = single_sphere_on_plane({**BALL, "friction": 0.3}, R, R, 0.0, gravity=(0, 0, -G), wall=wall,
                                   wall_velocity=(belt, 0.0, 0.0))
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.1))
    sim.run(duration=3 * 2 * belt / (7 * 0.3 * G))
    v, w = sim.velocities()[0, 0], sim.angular_velocities()[0, 1]
    assert v == pytest.approx(2 / 7 * belt, rel=5e-3)
    assert v - R * w == pytest.approx(belt, rel=1e-3)  # contact point moves with the belt


def test_rising_floor_lifts_a_resting_sphere():
    """A plane moving along its normal at constant speed carries the sphere resting on it."""
    lift = 0.05
    scene = single_sphere_on_plane({**BALL, "friction": 0.3}, R, R, 0.0, gravity=(0, 0, -G),
                                   wall_velocity=(0.0, 0.0, lift))
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.1))
    sim.run(duration=0.2)
    assert sim.velocities()[0, 2] == pytest.approx(lift, rel=1e-3)
    floor = lift * sim.time
    overlap = R - (sim.positions()[0, 2] - floor)
    mass = 2500.0 * 4 / 3 * math.pi * R**3
    assert overlap == pytest.approx((3 * mass * G / (4 * 1e7 / (1 - 0.25**2) * math.sqrt(R))) ** (2 / 3), rel=1e-3)
    assert sim.wall_forces()[0, 2] == pytest.approx(-mass * G, rel=1e-3)
