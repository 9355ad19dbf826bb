"""Contact detection against a brute-force NumPy reference: polydisperse (radius ratios 10 and 20),
walls, periodic boundaries."""

import numpy as np
import pytest
from helpers import brute_force_pairs

import warpdem as wd


def _polydisperse_scene(n, periodic, seed, ratio=10.0):
    rng = np.random.default_rng(seed)
    length = 0.03
    radii = rng.uniform(0.003 / ratio, 0.003, n)
    pos = rng.uniform(0.0, length, (n, 3))
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("s", density=2500.0, young=1e7, poisson=0.25, friction=0.3, restitution=0.5)
    for axis in range(3):  # walls close the non-periodic axes, so the overlapping cloud stays dense
        if not periodic[axis]:
            pos[:, axis] = 0.003 + pos[:, axis] * (length - 0.006) / length
            normal = np.eye(3)[axis]
            scene.add_plane(np.zeros(3), normal, "s")
            scene.add_plane(length * normal, -normal, "s")
    scene.add_spheres(pos, radii, "s", velocities=rng.normal(0, 0.2, (n, 3)))
    scene.set_domain((0, 0, 0), (length,) * 3, periodic)
    return scene, length


@pytest.mark.parametrize("periodic, ratio", [((False, False, False), 10.0), ((True, True, True), 10.0),
                                             ((True, False, True), 10.0), ((False, False, False), 20.0)])
def test_contact_set_matches_brute_force(periodic, ratio):
    scene, length = _polydisperse_scene(1500, periodic, seed=11, ratio=ratio)
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    box = np.where(periodic, length, np.inf)
    for _ in range(3):
        x, r = sim.positions(), sim.radii()
        c = sim.contacts()
        pair = c["wall"] < 0
        found = {(min(i, j), max(i, j)) for i, j in zip(c["i"][pair], c["j"][pair])}
        expected = brute_force_pairs(x, r, box=np.where(np.isinf(box), 1e300, box))
        assert len(expected) > 1000
        assert found == expected
        # the Verlet list holds every pair within the cutoff r_i + r_j + skin
        nl = sim.solver.neighbors
        ids = sim.solver.state.particle_id.numpy()
        count, nbr = nl.count.numpy(), nl.neighbor.numpy()
        listed = {(min(ids[i], ids[nbr[k, i]]), max(ids[i], ids[nbr[k, i]]))
                  for i in range(len(ids)) for k in range(count[i])}
        x_ref = np.empty_like(x)
        x_ref[ids] = nl.reference_position.numpy()
        assert brute_force_pairs(x_ref, r, cutoff_extra=sim.skin, box=np.where(np.isinf(box), 1e300, box)) <= listed
        sim.step(100)  # let particles move, cross the periodic seams, and the list rebuild


def test_contact_normals_and_overlaps_match_geometry():
    scene, length = _polydisperse_scene(300, (True, True, True), seed=5)
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    x, r = sim.positions(), sim.radii()
    c = sim.contacts()
    d = x[c["j"]] - x[c["i"]]
    d -= length * np.round(d / length)
    dist = np.linalg.norm(d, axis=1)
    assert np.allclose(c["normal"], d / dist[:, None], atol=1e-12)
    assert np.allclose(c["overlap"], r[c["i"]] + r[c["j"]] - dist, atol=1e-15)


def test_wall_contacts_found():
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("s", density=2500.0, young=1e7, poisson=0.25)
    scene.add_spheres([[0.001, 0.05, 0.05], [0.05, 0.05, 0.0995], [0.05, 0.05, 0.05]], 0.002, "s")
    scene.add_box((0, 0, 0), (0.1, 0.1, 0.1), "s")
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    c = sim.contacts()
    pairs = sorted(zip(c["i"].tolist(), c["wall"].tolist()))
    assert pairs == [(0, 0), (1, 5)]  # -x wall and +z wall
    assert np.allclose(c["overlap"][np.argsort(c["i"])], [0.001, 0.0015])
