"""Host-side measures: exact sphere-box volumes, coordination of lattices, Love-Weber stress."""

import numpy as np
import pytest

import warpdem as wd
from warpdem import analysis

SPHERE = 4.0 / 3.0 * np.pi


@pytest.mark.parametrize("lo, hi, fraction", [
    ((-2, -2, -2), (2, 2, 2), 1.0),     # inside
    ((0, 0, 0), (2, 2, 2), 1 / 8),      # centre on a corner
    ((0, 0, -2), (2, 2, 2), 1 / 4),     # centre on an edge
    ((0, -2, -2), (2, 2, 2), 1 / 2),    # centre on a face
    ((1, 1, 1), (2, 2, 2), 0.0),        # outside
])
def test_sphere_box_volume_symmetric_cases(lo, hi, fraction):
    v = analysis.sphere_box_volume([[0.0, 0.0, 0.0]], 1.0, lo, hi)
    assert v[0] == pytest.approx(fraction * SPHERE, rel=1e-13, abs=1e-15)


def test_sphere_box_volume_one_plane_is_a_cap():
    for h in (0.05, 0.7, 1.3, 1.98):
        v = analysis.sphere_box_volume([[0.0, 0.0, 1.0 - h]], 1.0, (-5, -5, -5), (5, 5, 0.0))
        # inside is z < 0: the part of the sphere below the plane, a cap of height h
        assert v[0] == pytest.approx(analysis.sphere_cap_volume(1.0, h), rel=1e-12)


def test_sphere_box_volume_against_monte_carlo():
    """Boxes cutting the sphere by up to six planes (corners and edges inside the sphere):
    within 4 standard errors of 4e6 Monte Carlo points each."""
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1, (4_000_000, 3))
    in_sphere = (pts * pts).sum(axis=1) < 1.0
    for _ in range(4):
        lo = rng.uniform(-1.2, 0.2, 3)
        hi = lo + rng.uniform(0.3, 1.6, 3)
        p = (in_sphere & np.all((pts > lo) & (pts < hi), axis=1)).mean()
        err = 8.0 * np.sqrt(p * (1 - p) / len(pts))
        exact = analysis.sphere_box_volume([[0.0, 0.0, 0.0]], 1.0, lo, hi)[0]
        assert abs(exact - 8.0 * p) < 4.0 * err + 1e-12, (lo, hi)


def test_porosity_of_a_cubic_lattice_cell():
    """Simple cubic lattice of touching spheres cut by a box of whole cells: solid fraction pi/6,
    though every sphere is cut by the box."""
    a = 1.0
    g = np.arange(-1, 4) * a
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    phi = analysis.solid_fraction(pos, 0.5 * a, (0, 0, 0), (3 * a, 3 * a, 3 * a))
    assert phi == pytest.approx(np.pi / 6, rel=1e-12)
    assert analysis.void_ratio(pos, 0.5 * a, (0, 0, 0), (3, 3, 3)) == pytest.approx((1 - np.pi / 6) / (np.pi / 6))


def _periodic_lattice(kind, cells=3, overlap=0.01):
    """Spheres on a periodic simple cubic or FCC lattice, each contact overlapping by `overlap`
    of the radius (zero gravity, allow_overlap)."""
    a = 0.01
    base = {"sc": [(0, 0, 0)], "fcc": [(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)]}[kind]
    g = np.arange(cells)
    cell = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 1, 3)
    pos = ((cell + np.array(base)[None]) * a).reshape(-1, 3) + 0.25 * a
    nearest = a if kind == "sc" else a / np.sqrt(2)
    radius = 0.5 * nearest / (1 - 0.5 * overlap)  # 2r - d = overlap * r
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("m", density=2500.0, young=1e8, poisson=0.25, friction=0.3, restitution=0.5)
    scene.add_spheres(pos, radius, "m")
    scene.set_domain((0, 0, 0), (cells * a,) * 3, periodic=(True, True, True))
    return wd.Simulation(scene, device="cpu", allow_overlap=True), cells * a


@pytest.mark.parametrize("kind, z", [("sc", 6), ("fcc", 12)])
def test_coordination_and_fabric_of_lattices(kind, z):
    sim, side = _periodic_lattice(kind)
    c = sim.contacts()
    n = sim.particle_count
    assert analysis.coordination_number(c, n) == z
    assert analysis.mechanical_coordination_number(c, n) == z
    phi = analysis.fabric_tensor(c)
    np.testing.assert_allclose(phi, np.eye(3) / 3, atol=1e-12)  # cubic symmetry: isotropic
    assert analysis.fabric_anisotropy(phi) < 1e-12
    # the compressed lattice's stress is isotropic and compressive, p = Nc f d / (3 V)
    sigma = analysis.love_weber_stress(c, sim.positions(), side**3, separation=sim._separation)
    inv = analysis.stress_invariants(sigma)
    d = np.linalg.norm(sim._separation(sim.positions()[c["i"]], sim.positions()[c["j"]]), axis=1)
    expected_p = (c["normal_force"] * d).sum() / (3 * side**3)
    assert inv["p"] == pytest.approx(expected_p, rel=1e-12)
    assert inv["p"] > 0 and inv["q"] < 1e-9 * inv["p"]


def test_mechanical_coordination_leaves_out_rattlers():
    """Three particles in a row (two contacts) and one loose: Z = 4/4 = 1; Zm drops the loose
    particle and the two ends with one contact: (2*2 - 2) / (4 - 1 - 2) = 2."""
    c = {"i": np.array([0, 1]), "j": np.array([1, 2]), "wall": np.array([-1, -1])}
    assert analysis.coordination_number(c, 4) == 1.0
    assert analysis.mechanical_coordination_number(c, 4) == 2.0


def _overlapping_cluster(rotation=None):
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 0.03, (60, 3))
    if rotation is not None:
        pos = pos @ rotation.T
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("m", density=2500.0, young=1e7, poisson=0.25, friction=0.4, restitution=0.5)
    scene.add_spheres(pos, 0.004, "m")
    return wd.Simulation(scene, device="cpu", allow_overlap=True)


def test_stress_is_frame_independent():
    """Rotate the whole cluster: the stress tensor rotates with it (R sigma R^T), its invariants
    and principal values stay."""
    q, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    rot = q * np.sign(np.linalg.det(q))
    a, b = _overlapping_cluster(), _overlapping_cluster(rot)
    sa = analysis.love_weber_stress(a.contacts(), a.positions(), 1e-5)
    sb = analysis.love_weber_stress(b.contacts(), b.positions(), 1e-5)
    assert np.abs(sa).max() > 0
    np.testing.assert_allclose(sb, rot @ sa @ rot.T, atol=1e-10 * np.abs(sa).max())
    ia, ib = analysis.stress_invariants(sa), analysis.stress_invariants(sb)
    np.testing.assert_allclose(ib["principal"], ia["principal"], rtol=1e-10, atol=1e-10 * np.abs(sa).max())
    assert ib["q"] == pytest.approx(ia["q"], rel=1e-10)


def test_region_stress_counts_only_the_region_particles():
    """Every particle of the cluster, split into two regions: the two region sums add up to the whole."""
    sim = _overlapping_cluster()
    c, x = sim.contacts(), sim.positions()
    left = x[:, 0] < 0.015
    whole = analysis.love_weber_stress(c, x, 1.0)
    parts = analysis.love_weber_stress(c, x, 1.0, particles=left) + analysis.love_weber_stress(c, x, 1.0, particles=~left)
    np.testing.assert_allclose(parts, whole, atol=1e-12 * np.abs(whole).max())
