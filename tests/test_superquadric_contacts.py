"""Superquadric narrow phase against brute force: contact normal and overlap of random pairs, and
the superquadric-plane contact for random orientations, both referenced to a dense sampling of
the surfaces (not to the closed-form support function the engine uses).

The reference overlap of a pair is min over directions n of [h_A(n) + h_B(-n) - n.d], with each
support value h the maximum of n.x over a surface sampling: a coarse search over 3000 directions,
then three rounds of local refinement with a finer sampling (400 x 800 points per body). The
sampling underestimates each h by at most ~R (pi/400)^2 / 2 = 3e-5 R, which sets the overlap
tolerance (1.5e-4 of the smaller half-axis; measured errors <= 2.5e-5). delta is flat at its
minimum, so a reference resolution of ~1e-5 R fixes the direction only to ~0.3 degrees: hence the
0.5 degree tolerance on the normal (measured <= 0.24 degrees, where solve-against-closed-form
checks in float64 agree to 0.003 degrees for ellipsoids).
"""

import numpy as np
import pytest

import warpdem as wd
from warpdem.scene.bodies import rotation_matrices
from warpdem.scene.packing import random_orientations
from warpdem.shapes.superquadric import shape as sq

SPHERE = "sphere"
PAIRS = [  # (shape A, shape B): (a, b, c, eps1, eps2) or ("sphere", r)
    ((0.010, 0.007, 0.005, 1.0, 1.0), (0.009, 0.008, 0.006, 1.0, 1.0)),  # ellipsoids
    ((0.008, 0.008, 0.008, 0.5, 0.5), (0.010, 0.007, 0.005, 1.0, 1.0)),  # superball, ellipsoid
    ((0.009, 0.007, 0.006, 0.3, 0.5), (0.007, 0.007, 0.007, 0.2, 0.2)),  # blocky, near-cube
    ((SPHERE, 0.006), (0.009, 0.007, 0.006, 0.3, 0.5)),  # sphere, blocky
    ((0.015, 0.005, 0.005, 0.7, 1.0), (0.008, 0.008, 0.008, 0.5, 0.5)),  # elongated, superball
    ((0.007, 0.007, 0.007, 0.2, 0.2), (0.007, 0.007, 0.007, 0.2, 0.2)),  # near-cubes
]
ELLIPSOID_PAIRS = [  # a scene of ellipsoids (and spheres) only compiles the closed-form ellipsoid geometry
    ((0.010, 0.007, 0.005, 1.0, 1.0), (0.009, 0.008, 0.006, 1.0, 1.0)),
    ((SPHERE, 0.006), (0.015, 0.005, 0.005, 1.0, 1.0)),
    ((0.012, 0.006, 0.004, 1.0, 1.0), (0.006, 0.006, 0.006, 1.0, 1.0)),
]
TARGET_OVERLAP = 0.03  # of the smaller half-axis


def _shape_tuple(shape):
    return (shape[1],) * 3 + (1.0, 1.0) if shape[0] == SPHERE else shape


def _directions(count, seed):
    v = np.random.default_rng(seed).normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _closed_form_overlap(rot_a, rot_b, shape_a, shape_b, d, dirs):
    ha = sq.support_distance(dirs @ rot_a, *shape_a)
    hb = sq.support_distance(-dirs @ rot_b, *shape_b)
    return ha + hb - dirs @ d


def _place(rot_a, rot_b, shape_a, shape_b, direction, overlap):
    """Centre separation along `direction` that gives about `overlap` (closed form, bisection)."""
    dirs = _directions(3000, 7)
    lo, hi = 0.0, 2.0 * (max(shape_a[:3]) + max(shape_b[:3]))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _closed_form_overlap(rot_a, rot_b, shape_a, shape_b, direction * mid, dirs).min() > overlap:
            lo = mid
        else:
            hi = mid
    return direction * mid


def _reference(points_a, points_b, seed=0):
    """(overlap, normal) from sampled surfaces in world coordinates (each a list: coarse, fine)."""
    def delta(n, pa, pb):  # noqa: E306
        return (pa @ n.T).max(axis=0) + (-(pb @ n.T)).max(axis=0)
    dirs = _directions(3000, seed)
    values = delta(dirs, points_a[0], points_b[0])
    n = dirs[np.argmin(values)]
    for scale in (0.03, 0.006, 0.0012):
        trial = np.vstack([n, n + np.random.default_rng(seed + 1).normal(0, scale, (600, 3))])
        trial /= np.linalg.norm(trial, axis=1, keepdims=True)
        # only the points that can be extreme near n matter: keep a band around each maximum (the
        # trial directions lie within ~0.1 rad of n, so n.x of an extreme point drops < 0.1 max|x|)
        pa = points_a[1][points_a[1] @ n > (points_a[1] @ n).max() - 0.12 * np.abs(points_a[1]).max()]
        pb = points_b[1][-(points_b[1] @ n) > (-(points_b[1] @ n)).max() - 0.12 * np.abs(points_b[1]).max()]
        values = delta(trial, pa, pb)
        n = trial[np.argmin(values)]
    return float(values.min()), n


def _surface(shape, rot, centre):
    return [centre + sq.surface_points(*shape, count=c) @ rot.T for c in (120, 400)]


@pytest.mark.parametrize("pairs", [PAIRS, ELLIPSOID_PAIRS], ids=["superquadrics", "ellipsoids only"])
def test_pair_contacts_match_brute_force(pairs):
    rng = np.random.default_rng(4)
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("m", density=2000.0, young=1e7, poisson=0.3, friction=0.0)
    cases = []
    for k, (shape_a, shape_b) in enumerate(pairs * 2):
        qa, qb = random_orientations(2, seed=100 + k)
        ta, tb = _shape_tuple(shape_a), _shape_tuple(shape_b)
        rot_a, rot_b = rotation_matrices(np.array([qa, qb]))
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        overlap = TARGET_OVERLAP * min(ta[:3] + tb[:3])
        d = _place(rot_a, rot_b, ta, tb, direction, overlap)
        origin = np.array([0.1 * k, 0.0, 0.0])  # pairs far apart from each other
        for shape, centre, q in ((shape_a, origin, qa), (shape_b, origin + d, qb)):
            if shape[0] == SPHERE:
                scene.add_spheres([centre], shape[1], "m")
            else:
                scene.add_superquadrics([centre], shape[:3], exponents=shape[3:], material="m", orientations=[q])
        cases.append((ta, tb, rot_a, rot_b, origin, d))
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True, overlap_warning=1.0)
    assert sim.model.config.ellipsoids_only == (pairs is ELLIPSOID_PAIRS)
    c = sim.contacts()
    order = np.argsort(c["i"])
    c = {key: value[order] for key, value in c.items()}
    assert len(c["i"]) == len(cases) and np.array_equal(c["i"], 2 * np.arange(len(cases)))
    for k, (ta, tb, rot_a, rot_b, origin, d) in enumerate(cases):
        delta_ref, n_ref = _reference(_surface(ta, rot_a, np.zeros(3)), _surface(tb, rot_b, d), seed=k)
        size = min(ta[:3] + tb[:3])
        assert c["overlap"][k] == pytest.approx(delta_ref, abs=1.5e-4 * size), (k, ta, tb)
        angle = np.degrees(np.arccos(min(1.0, float(c["normal"][k] @ n_ref))))
        assert angle < 0.5, (k, ta, tb, angle)
        # the contact point lies in the overlap: inside (or on) both bodies, to the overlap depth
        for shape, rot, centre in ((ta, rot_a, origin), (tb, rot_b, origin + d)):
            local = (c["point"][k] - centre) @ rot
            grown = np.array(shape[:3]) + c["overlap"][k]
            assert sq.inside(local[None], *grown, *shape[3:])[0], (k, shape)
    assert sim.monitor().nonconverged_contacts == 0
    assert c["solver_evaluations"].max() <= 42  # caps: 30 midway + 12 polish evaluations


def test_wall_contact_equals_support_function_for_random_orientations():
    """The superquadric-plane overlap is exact: h(-n) less the centre height, for any orientation,
    against the lowest point of the sampled surface; the contact point sits half the overlap above
    the lowest point."""
    shapes = [(0.010, 0.007, 0.005, 1.0, 1.0), (0.008, 0.008, 0.008, 0.5, 0.5), (0.009, 0.007, 0.006, 0.2, 0.4)]
    q = random_orientations(9, seed=3)
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material("m", density=2000.0, young=1e7, poisson=0.3, friction=0.0)
    depth = 2e-4
    rot = rotation_matrices(q)
    expected = []
    for k in range(9):
        shape = shapes[k % 3]
        lowest = sq.support_point(rot[k].T @ np.array([0.0, 0.0, -1.0]), *shape)[0] @ rot[k].T
        centre = np.array([0.05 * k, 0.0, -lowest[2] - depth])
        scene.add_superquadrics([centre], shape[:3], exponents=shape[3:], material="m", orientations=[q[k]])
        sampled = centre + sq.surface_points(*shape, count=400) @ rot[k].T
        expected.append((sampled[:, 2].min(), sampled[np.argmin(sampled[:, 2])], shape))
    scene.add_plane((0, 0, 0), (0, 0, 1), "m")
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True, overlap_warning=1.0)
    c = sim.contacts()
    order = np.argsort(c["i"])
    c = {key: value[order] for key, value in c.items()}
    assert np.array_equal(c["i"], np.arange(9)) and np.all(c["wall"] == 0)
    assert c["overlap"] == pytest.approx(np.full(9, depth), abs=1e-12)  # the closed form, exact
    for k, (z_min, point, shape) in enumerate(expected):
        assert c["overlap"][k] == pytest.approx(-z_min, abs=3e-5 * max(shape[:3]))  # the sampled surface
        assert c["normal"][k] == pytest.approx([0.0, 0.0, -1.0])
        assert c["point"][k][2] == pytest.approx(-0.5 * depth, abs=1e-12)
        if min(shape[3:]) >= 0.5:  # a smooth body: the lowest point is well defined
            assert np.linalg.norm(c["point"][k][:2] - point[:2]) < 0.02 * max(shape[:3])


def _min_overlap(shape_a, shape_b, rot_a, rot_b, d, dirs, starts: int = 16):
    """min_n [h_A(n) + h_B(-n) - n.d] over `dirs`, refined around each of the `starts` best
    (closed-form support). Blocky shapes have narrow valleys of delta(n): refined from the best
    sample alone, the reference once stopped at a local minimum (1.46e-6 m where 4e5 directions,
    or these restarts, give 6.89e-7 m, the solver's value)."""
    def delta(n):  # noqa: E306
        return (sq.support_distance(n @ rot_a, *shape_a) + sq.support_distance(-n @ rot_b, *shape_b) - n @ d)
    values = delta(dirs)
    overall = values.min()
    for n in dirs[np.argsort(values)[:starts]]:
        best = delta(n[None])[0]
        for scale in (0.05, 0.02, 0.004, 0.001):
            trial = n + np.random.default_rng(1).normal(0, scale, (400, 3))
            trial /= np.linalg.norm(trial, axis=1, keepdims=True)
            values = delta(trial)
            if values.min() < best:
                best, n = values.min(), trial[np.argmin(values)]
        overall = min(overall, best)
    return overall


def test_contacts_in_a_settling_pile_match_brute_force():
    """In a pile settling with warm-started solves, every pair whose bounding spheres overlap is
    in contact exactly when the closed-form overlap min_n delta(n) says so, with that overlap
    (no contact missed or invented; a corrupted warm start once hid a 50 % overlap)."""
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("m", density=2650.0, young=1e7, poisson=0.25, friction=0.5, restitution=0.4)
    pos = wd.packing.lattice_positions((0, 0, 0), (0.01, 0.01, 0.04), 2.5e-3, jitter=2e-4, seed=1, count=120)
    q = random_orientations(len(pos), seed=2)
    shapes = [(1.0e-3, 0.75e-3, 0.5e-3, 1.0, 1.0), (0.75e-3, 0.75e-3, 0.75e-3, 0.5, 0.5),
              (0.9e-3, 0.7e-3, 0.6e-3, 0.3, 0.6)]
    for k in range(3):
        scene.add_superquadrics(pos[k::3], shapes[k][:3], exponents=shapes[k][3:], material="m", orientations=q[k::3])
    scene.add_box((-2e-4,) * 3, (0.0102, 0.0102, 0.05), "m")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.1)
    x, rot, p = sim.positions(), rotation_matrices(sim.orientations()), scene.particles
    c = sim.contacts()
    found = {(int(i), int(j)): ov for i, j, ov in zip(c["i"], c["j"], c["overlap"]) if j >= 0}
    dirs = _directions(6000, 3)
    i_idx, j_idx = np.nonzero(np.triu(np.linalg.norm(x[:, None] - x[None], axis=-1) < p.radius[:, None] + p.radius, 1))
    checked = 0
    for i, j in zip(i_idx, j_idx):
        sa, sb = shapes[p.shape[i]], shapes[p.shape[j]]
        ref = _min_overlap(sa, sb, rot[i], rot[j], x[j] - x[i], dirs)
        size = min(sa[:3] + sb[:3])
        if abs(ref) < 2e-3 * size:
            continue  # too close to touching for the reference's resolution
        checked += 1
        assert ((i, j) in found) == (ref > 0), (i, j, ref / size)
        if ref > 0:
            assert found[(i, j)] == pytest.approx(ref, abs=1e-3 * size)
    assert checked > 100 and len(found) > 60
    assert sim.monitor().nonconverged_contacts <= 2
    # pairs the step skips as "apart by at least the stored gap" are not in contact now, after
    # the one step of motion since the gap was last reduced
    nl, state = sim.solver.neighbors, sim.solver.state
    gap, count, nbr = nl.pair_gap.numpy(), nl.count.numpy(), nl.neighbor.numpy()
    ids, v, w = state.particle_id.numpy(), state.velocity.numpy(), state.angular_velocity.numpy()
    r = state.radius.numpy()
    k_idx, i_idx = np.nonzero((np.arange(gap.shape[0])[:, None] < count[None, :]) & (gap > 0))
    j_idx = nbr[k_idx, i_idx]
    speed = (np.linalg.norm(v[j_idx] - v[i_idx], axis=1) + np.linalg.norm(w[i_idx], axis=1) * r[i_idx]
             + np.linalg.norm(w[j_idx], axis=1) * r[j_idx])
    skipped = gap[k_idx, i_idx] > 2 * sim.dt * speed
    assert skipped.sum() > 100
    for i, j in zip(ids[i_idx[skipped]], ids[j_idx[skipped]]):
        assert (min(i, j), max(i, j)) not in found


def test_a_corrupted_warm_start_cannot_hide_a_contact():
    """Warm starts are hints: overwrite every stored midway point with one far outside the pair
    and the contacts found are the same (the solver restarts cold beyond the bounding spheres)."""
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("m", density=2650.0, young=1e7, poisson=0.25, friction=0.5, restitution=0.4)
    pos = wd.packing.lattice_positions((0, 0, 0), (0.01, 0.01, 0.04), 2.5e-3, jitter=2e-4, seed=1, count=60)
    scene.add_superquadrics(pos, (0.75e-3,) * 3, exponents=(0.5, 0.5), material="m",
                            orientations=random_orientations(len(pos), seed=2))
    scene.add_box((-2e-4,) * 3, (0.0102, 0.0102, 0.05), "m")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.05)
    before = sim.contacts()
    warm = sim.solver.neighbors.warm_start
    warm.assign(np.full(warm.shape + (3,), 0.5, dtype=np.float32))  # half a metre away
    after = sim.contacts()
    assert (before["wall"] < 0).sum() > 15
    key = lambda c: np.lexsort((c["wall"], c["j"], c["i"]))  # noqa: E731
    a, b = key(before), key(after)
    assert np.array_equal(before["i"][a], after["i"][b]) and np.array_equal(before["j"][a], after["j"][b])
    assert after["overlap"][b] == pytest.approx(before["overlap"][a], rel=1e-3, abs=1e-9)
