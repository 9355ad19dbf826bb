"""Contact history carried from one Simulation to another (warpdem/parallel/history.py)."""

import numpy as np

import warpdem as wd
from warpdem.parallel.history import contact_history, set_contact_history
from test_ghosts import R, _pile_arrays, _scene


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
