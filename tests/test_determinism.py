"""Bitwise reproducibility, and independence of the result from how often the list is rebuilt."""

import numpy as np
import pytest
from helpers import periodic_gas

import warpdem as wd


def _run(scene_kw, steps, **sim_kw):
    sim = wd.Simulation(periodic_gas(**scene_kw), device="cpu", **sim_kw)
    sim.step(steps)
    return sim


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_same_scene_same_bits(precision):
    kw = {"precision": precision, "friction": 0.5, "restitution": 0.5, "speed": 0.5}
    a, b = _run(kw, 1000), _run(kw, 1000)
    assert a.solver.rebuild_count > 5
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.velocities(), b.velocities())
    assert np.array_equal(a.angular_velocities(), b.angular_velocities())


def test_rebuild_every_step_equals_rare_rebuilds():
    """Rebuilding before every step changes only the order in which each particle sums its
    contact forces (round-off), so in float64 the trajectories agree to ~1e-12 of a radius over a
    short run; history (friction) is carried through every rebuild."""
    kw = {"precision": "float64", "friction": 0.5, "restitution": 0.5, "speed": 0.5}
    rare = _run(kw, 400)
    every = _run(kw, 400, rebuild_every_step=True)
    assert every.solver.rebuild_count >= 400 and rare.solver.rebuild_count < 100
    assert np.abs(rare.positions() - every.positions()).max() < 1e-12 * 0.002
    assert np.abs(rare.angular_velocities() - every.angular_velocities()).max() < 1e-8
    ca, cb = rare.contacts(), every.contacts()
    assert len(ca["i"]) > 5
    key = lambda c: np.lexsort((c["j"], c["i"]))  # noqa: E731
    ta, tb = ca["tangential_force"][key(ca)], cb["tangential_force"][key(cb)]
    assert np.abs(ta - tb).max() < 1e-9 * np.abs(ta).max()


def test_neighbor_overflow_regrows_without_changing_the_result():
    """A list that starts too small regrows itself (inside a block) and the run is bitwise the
    same as one that started big enough: no contact is ever lost."""
    kw = {"precision": "float64", "friction": 0.5, "restitution": 0.5, "speed": 0.5}
    small = _run(kw, 300, neighbor_capacity=1)
    big = _run(kw, 300, neighbor_capacity=64)
    assert small.solver.neighbors.capacity < big.solver.neighbors.capacity
    assert np.array_equal(small.positions(), big.positions())
    assert np.array_equal(small.angular_velocities(), big.angular_velocities())


def test_graph_replay_equals_plain_launches():
    """Blocks replayed as captured graphs give the same bits as launches from Python."""
    kw = {"precision": "float32", "friction": 0.5, "restitution": 0.5, "speed": 0.5}
    replayed, launched = _run(kw, 300, graph=True), _run(kw, 300, graph=False)
    assert replayed.solver._graph is not None and launched.solver._graph is None
    assert np.array_equal(replayed.positions(), launched.positions())
    assert np.array_equal(replayed.angular_velocities(), launched.angular_velocities())


def test_block_length_does_not_change_the_result():
    """Blocks of 7 steps (odd: the state buffers end swapped) give the same bits as blocks of 64."""
    kw = {"precision": "float32", "friction": 0.5, "restitution": 0.5, "speed": 0.5}
    odd, even = _run(kw, 300, block_steps=7), _run(kw, 300, block_steps=64)
    assert np.array_equal(odd.positions(), even.positions())
    assert np.array_equal(odd.velocities(), even.velocities())
