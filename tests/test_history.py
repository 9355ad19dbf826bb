"""Contact history carried from one Simulation to another (warpdem/parallel/history.py)."""

import numpy as np
from test_ghosts import R, _pile_arrays, _scene

import warpdem as wd
from warpdem.simulation import RankPart
from warpdem.parallel.history import contact_history, set_contact_history


def test_springs_follow_the_particles_into_a_new_simulation():
    """A pile runs 4000 steps; a second Simulation is built from its state with the particles in
    another scene order and given its contact history by particle id: both then run on alike
    (to round-off over 200 steps), which they do not without the history."""
    pos, v = _pile_arrays()
    a = wd.Simulation(_scene(pos, v), device="cpu", safety_warnings=False)
    a.step(4000)
    history = contact_history(a)
    assert len(history["pair_i"]) > 50 and len(history["wall_i"]) > 5
    perm = np.random.default_rng(1).permutation(len(pos))  # new scene index -> old one (the global id)

    def restarted(with_history: bool):
        b = wd.Simulation(_scene(a.positions()[perm], a.velocities()[perm], a.angular_velocities()[perm]),
                          device="cpu", safety_warnings=False, dt=a.dt, skin=a.skin, allow_overlap=True)
        if with_history:
            written = set_contact_history(b, history, ids=perm)
            assert written == len(history["pair_i"]) + len(history["wall_i"])
        b.step(200)
        return b

    with_history, without = restarted(True), restarted(False)
    a.step(200)
    reference = a.positions()[perm]
    assert np.abs(with_history.positions() - reference).max() < 1e-12 * R
    assert np.abs(without.positions() - reference).max() > 1e-9 * R  # the springs mattered
    back = contact_history(with_history, ids=perm)
    assert len(back["pair_i"]) > 50


def test_superquadric_warm_starts_follow_the_particles_into_a_new_simulation(monkeypatch):
    """Superquadrics and spheres colliding (friction): the history carries each pair's warm start
    (its last midway point) with its spring into a Simulation of the same state in another
    particle order, entry for entry. Taken where the first is about to rebuild its list (as the
    MPI runner re-decomposes: both then start from a fresh list, whose pairs known apart are all
    solved once), with rows sorted by id both run on alike over 300 steps, to round-off, and
    they do not without the history."""
    from test_superquadric_engine import _cluster

    from warpdem.engine.tuning import ENVIRONMENT_VARIABLE
    from warpdem.scene.scene import Particles

    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "rows_by_id=1")
    a = wd.Simulation(_cluster(), device="cpu", safety_warnings=False)
    a.run(duration=0.05)
    while not a.solver.rebuild_flag.numpy()[0]:
        a.step(1)
    history = contact_history(a)
    assert (history["pair_warm"] != 0).any(axis=1).sum() > 5  # superquadric pairs in contact or near
    scene = a.current_scene()
    p = scene.particles
    perm = np.random.default_rng(2).permutation(p.count)
    scene.particles = Particles()
    scene.particles.append(p.position[perm], p.velocity[perm], p.angular_velocity[perm], p.radius[perm],
                           p.material[perm], p.shape[perm], p.orientation[perm])
    step_count = a.step_count

    def restarted(with_history: bool):
        b = wd.Simulation(scene, device="cpu", safety_warnings=False, dt=a.dt, skin=a.skin, allow_overlap=True,
                          part=RankPart(global_ids=perm))  # a pair's warm start is relative to its lower id: the same ids
        b.step_count = step_count
        if with_history:
            assert set_contact_history(b, history, ids=perm) > 5
        return b

    b, without = restarted(True), restarted(False)
    back = contact_history(b, ids=perm)
    key = lambda h: {(int(i), int(j)): (tuple(s), tuple(w))  # noqa: E731
                     for i, j, s, w in zip(h["pair_i"], h["pair_j"], h["pair_spring"], h["pair_warm"])}
    before, after = key(history), key(back)
    assert len(after) > 5 and all(before[pair] == value for pair, value in after.items())
    for sim in (a, b, without):
        sim.step(300)
    # to round-off, not bitwise: the new Simulation recomputes the angular momenta from the angular
    # velocities (1e-20 kg m^2/s off here); without the history the warm starts and springs restart
    assert np.abs(b.positions() - a.positions()[perm]).max() < 1e-12 * 0.01
    assert np.abs(without.positions() - a.positions()[perm]).max() > 1e-7
