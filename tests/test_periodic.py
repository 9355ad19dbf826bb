"""Periodic boundaries: contacts across the seam, wrapping, and agreement with an interior run."""

import numpy as np
import pytest
from helpers import legacy_dt

import warpdem as wd

L = 0.05
R = 0.004


def _collision(center_x, periodic=True):
    """Two spheres approaching along x around ``center_x``, with an oblique offset and friction."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("s", density=2500.0, young=1e7, poisson=0.25, friction=0.4, restitution=0.6)
    xa, xb = (center_x - 1.2 * R) % L, (center_x + 1.2 * R) % L
    scene.add_spheres([[xa, 0.02, 0.02], [xb, 0.02 + 0.5 * R, 0.02]], R, "s",
                      velocities=[[0.3, 0, 0], [-0.3, 0, 0]], angular_velocities=[[0, 0, 20.0], [0, 0, 0]])
    scene.set_domain((0, 0, 0), (L, L, L), (periodic, True, True))
    return wd.Simulation(scene, device="cpu")


def test_collision_across_the_seam_equals_interior_collision():
    seam, interior = _collision(0.0), _collision(0.5 * L)
    assert seam.positions()[0, 0] > 0.5 * L > seam.positions()[1, 0]  # the pair straddles x = 0 = L
    saw_contact = False
    for _ in range(40):
        seam.step(25)
        interior.step(25)
        cs, ci = seam.contacts(), interior.contacts()
        assert len(cs["i"]) == len(ci["i"])
        if len(cs["i"]):
            saw_contact = True
            assert cs["normal_force"] == pytest.approx(ci["normal_force"], rel=1e-9, abs=1e-12)
            assert cs["tangential_force"] == pytest.approx(ci["tangential_force"], rel=1e-9, abs=1e-12)
    assert saw_contact
    assert seam.velocities() == pytest.approx(interior.velocities(), rel=1e-9, abs=1e-12)
    assert seam.angular_velocities() == pytest.approx(interior.angular_velocities(), rel=1e-9, abs=1e-12)
    # positions agree modulo the box length (the interior run is shifted by L/2) and stay in [0, L)
    d = seam.positions() - interior.positions() + np.array([0.5 * L, 0, 0])
    d[:, 0] -= L * np.round(d[:, 0] / L)
    assert np.abs(d).max() < 1e-12
    x = seam.positions()
    assert ((x >= 0) & (x < L)).all()


def test_particle_wraps_and_meets_its_image_neighbour():
    """A particle leaving through +x reappears at -x and collides with a particle resting there."""
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("s", density=2500.0, young=1e7, poisson=0.25, friction=0.0, restitution=1.0)
    scene.add_spheres([[L - 1.5 * R, 0.02, 0.02], [1.5 * R, 0.02, 0.02]], R, "s", velocities=[[0.5, 0, 0], [0, 0, 0]])
    scene.set_domain((0, 0, 0), (L, L, L), (True, False, False))
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.05))  # ~56 steps per contact
    sim.run(duration=0.05)
    v = sim.velocities()
    # equal masses, head-on, elastic: the velocities are exchanged (to 2e-6 of v at this dt; the
    # error falls like dt^4, and is 6e-4 at the default dt_factor 0.2, 14 steps per contact)
    assert v[0, 0] == pytest.approx(0.0, abs=1e-5 * 0.5) and v[1, 0] == pytest.approx(0.5, rel=1e-5)


def test_periodic_box_too_small_is_refused():
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("s", density=2500.0, young=1e7, poisson=0.25)
    scene.add_spheres([[0.005, 0.005, 0.005]], 0.004, "s")
    scene.set_domain((0, 0, 0), (0.015, 0.015, 0.015), (True, True, True))
    with pytest.raises(ValueError, match="periodic length along axis x"):
        wd.Simulation(scene, device="cpu")
