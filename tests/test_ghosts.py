"""Ghost particles (Simulation(part=RankPart(ghosts=G)), the MPI issue's engine layer): read-only copies that
the step does not integrate but that act in the other particles' contacts."""

import numpy as np
import pytest

import warpdem as wd
from warpdem.simulation import RankPart
from warpdem.scene.packing import lattice_positions

R = 1e-3


def _pile_arrays():
    pos = lattice_positions((0, 0, 0), (0.012, 0.012, 0.02), 2.2 * R, jitter=0.2 * R, seed=4)
    v = np.random.default_rng(5).normal(0.0, 0.3, pos.shape) - [0.0, 0.0, 0.5]
    return pos, v


def _scene(pos, v, w=None):
    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    scene.add_material("a", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_material("wall", young=2e11, poisson=0.3, friction=0.4, restitution=0.6)
    scene.add_spheres(pos, R, "a", velocities=v, angular_velocities=w)
    scene.add_box((-R, -R, -R), (0.013, 0.013, 0.03), "wall")
    return scene


def test_owned_particles_follow_the_full_run_when_the_ghosts_do():
    """One 'rank' owns the left half of a pile and holds the right half as ghosts, refreshed from
    a full run after every step: its particles follow the full run's to round-off, contact
    history included, and its ghosts are exactly what was set."""
    pos, v = _pile_arrays()
    full = wd.Simulation(_scene(pos, v), device="cpu", safety_warnings=False)
    owned = pos[:, 0] < 0.006
    order = np.concatenate([np.flatnonzero(owned), np.flatnonzero(~owned)])  # owned first, then ghosts
    ghosts = int((~owned).sum())
    part = wd.Simulation(_scene(pos[order], v[order]), device="cpu", part=RankPart(ghosts=ghosts),
                         safety_warnings=False,
                         dt=full.dt, skin=full.skin)
    n_owned = len(order) - ghosts
    across = 0  # contacts between an owned particle and a ghost, summed over checks
    for step in range(400):
        full.step(1)
        part.step(1)
        part.set_ghost_states(full.positions()[order[n_owned:]], full.velocities()[order[n_owned:]],
                              full.angular_velocities()[order[n_owned:]])
        if step % 20 == 0:
            c = full.contacts()
            pairs = c["j"] >= 0
            across += int((owned[c["i"][pairs]] != owned[c["j"][pairs]]).sum())
    assert part.solver.rebuild_count > 3 and 0.2 < n_owned / len(order) < 0.8
    assert across > 20
    x_full, x_part = full.positions()[order], part.positions()
    assert np.abs(x_part[:n_owned] - x_full[:n_owned]).max() < 1e-12 * R
    w_full, w_part = full.angular_velocities()[order], part.angular_velocities()
    assert np.abs(w_part[:n_owned] - w_full[:n_owned]).max() < 1e-8
    assert np.array_equal(x_part[n_owned:], x_full[n_owned:])


def test_ghosts_stay_where_they_are_put():
    pos, v = _pile_arrays()
    sim = wd.Simulation(_scene(pos, v), device="cpu", part=RankPart(ghosts=20), safety_warnings=False)
    before = sim.positions()[-20:]
    sim.step(300)
    assert np.array_equal(sim.positions()[-20:], before)
    assert np.array_equal(sim.velocities()[-20:], v[-20:])
    assert not np.array_equal(sim.positions()[:-20], pos[:-20])  # the others fell
    with pytest.raises(ValueError, match="no ghosts"):
        wd.Simulation(_scene(pos, v), device="cpu", safety_warnings=False).set_ghost_states(pos, v, v)
    with pytest.raises(ValueError, match="ghosts = -1"):
        wd.Simulation(_scene(pos, v), device="cpu", part=RankPart(ghosts=-1))


def test_a_ghost_moved_into_reach_is_found():
    """Only the ghost moves (the owned sphere rests): the ghost's own displacement must trigger
    the rebuild that puts the pair in the list, or the owned sphere is never hit."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("a", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_spheres([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], R, "a")  # owned, ghost 10 r apart
    sim = wd.Simulation(scene, device="cpu", part=RankPart(ghosts=1), safety_warnings=False)
    speed = 0.5  # m/s towards the owned sphere
    for k in range(1, 10**6):
        x = 0.01 - speed * k * sim.dt
        sim.step(1)
        sim.set_ghost_states([[x, 0.0, 0.0]], [[-speed, 0.0, 0.0]], [[0.0, 0.0, 0.0]])
        if x < 0.0:
            break
    assert sim.velocities()[0, 0] < -0.1 * speed  # pushed along by the ghost
    assert np.array_equal(sim.positions()[1], [x, 0.0, 0.0])
