"""The decomposition into a grid of boxes (warpdem/parallel/decomposition.py): ownership, ghosts,
load balance, the choice of grid."""

import numpy as np
import pytest

from warpdem.parallel import GridDecomposition, grid_shape

LO, HI = (0.0, 0.0, 0.0), (0.05, 0.05, 0.1)


def _bed(n=4000, seed=0):
    """A deposition-like cloud: dense at the bottom (z exponential), radii 0.5-1.5 mm."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(0, 0.05, n), rng.uniform(0, 0.05, n), rng.exponential(0.02, n) % 0.1])
    return x, rng.uniform(0.5e-3, 1.5e-3, n)


def _pairs_within(x, reach, period):
    """Brute force: (i, j, image of j nearest i (M, 3)) for |x_i - x_j| < reach_ij; ``period``
    (3,) with 0 on a non-periodic axis."""
    d = x[None, :, :] - x[:, None, :]
    image = np.zeros(d.shape, dtype=int)
    for a in range(3):
        if period[a]:
            image[..., a] = -np.round(d[..., a] / period[a]).astype(int)
            d[..., a] += image[..., a] * period[a]
    i, j = np.nonzero((np.linalg.norm(d, axis=2) < reach) & ~np.eye(len(x), dtype=bool))
    return i, j, image[i, j]


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True), (True, True, True)],
                         ids=["walled", "periodic x z", "periodic"])
@pytest.mark.parametrize("shape", [(1, 1, 2), (1, 1, 5), (3, 1, 1), (2, 2, 1), (2, 1, 3), (2, 2, 2)])
def test_every_pair_an_owner_needs_is_owned_or_a_ghost(shape, periodic):
    x, r = _bed(2000, seed=sum(shape))
    skin = 0.5 * r.min()
    halo = 2 * r.max() + skin
    dec = GridDecomposition.balanced(x, shape, LO, HI, halo, periodic=periodic)
    owners = dec.owner(x)
    assert dec.ranks == np.prod(shape) and np.bincount(owners, minlength=dec.ranks).sum() == len(x)
    period = np.where(periodic, dec.length, 0.0)
    i, j, image = _pairs_within(x, r[:, None] + r[None, :] + skin, period)
    cut = np.array(shape) > 1
    crossing = 0
    for rank in range(dec.ranks):
        ghost, ghost_shift = dec.ghosts(rank, x)
        ghost_image = np.round(ghost_shift / dec.length).astype(int)
        assert not np.any(ghost_image[:, ~cut])  # images only across a cut periodic axis
        present = set(zip(ghost.tolist(), map(tuple, ghost_image.tolist())))
        assert not any(owners[g] == rank and not any(s) for g, s in present)  # no owned particle as a ghost
        mine = owners[i] == rank
        for a, b, s in zip(i[mine], j[mine], image[mine]):
            s = np.where(cut, s, 0)  # along an uncut axis the rank's own periodic domain finds the image
            if owners[b] == rank and not s.any():
                continue
            crossing += 1
            assert (int(b), tuple(s.tolist())) in present, (rank, a, b, s)
        # and no ghost from beyond the halo of the box
        lo, hi = dec.box(rank)
        xs = dec.wrap(x[ghost]) + ghost_shift
        assert np.all((xs >= lo - halo) & (xs < hi + halo))
    assert crossing > 10  # the check saw pairs across the cuts


def test_balanced_cuts_follow_the_density():
    x, r = _bed(4000)
    dec = GridDecomposition.balanced(x, (1, 1, 4), LO, HI, halo=3.5e-3)
    counts = dec.counts(x)
    assert counts.max() - counts.min() <= 1 and dec.imbalance(x) < 1e-3
    widths = np.diff(dec.cuts[2])
    assert widths[0] < widths[-1] / 3  # narrow where the bed is dense
    uniform = GridDecomposition(cuts=((0.0, 0.05), (0.0, 0.05), (0.0, 0.025, 0.05, 0.075, 0.1)), halo=3.5e-3)
    assert uniform.imbalance(x) > 1.0  # equal widths: the bottom slab holds most of the bed
    grid = GridDecomposition.balanced(x, (2, 2, 2), LO, HI, halo=3.5e-3)
    assert grid.imbalance(x) < 0.1  # independent coordinates: the tensor grid of quantiles balances


def test_boxes_keep_a_halo_apart():
    x = np.zeros((100, 3))
    x[:, 2] = np.linspace(0.0, 1e-3, 100)  # all particles in 1 mm: quantile cuts would be 0.2 mm apart
    dec = GridDecomposition.balanced(x, (1, 1, 5), LO, HI, halo=5e-3)
    assert np.diff(dec.cuts[2]).min() >= 5e-3 - 1e-15
    assert dec.imbalance(x) > 0  # widened at the balance's expense, and that is reported
    with pytest.raises(ValueError, match="less than the halo"):
        GridDecomposition(cuts=((0.0, 0.002, 0.1), (0.0, 1.0), (0.0, 1.0)), halo=5e-3)
    with pytest.raises(ValueError, match="strictly increasing"):
        GridDecomposition(cuts=((0.0, 0.0), (0.0, 1.0), (0.0, 1.0)), halo=1e-3)


def test_a_particle_beyond_the_bounds_has_an_owner_and_its_neighbours():
    """The end boxes of a non-periodic axis reach to infinity: two touching particles beyond the
    bounds (above a box's lid, say) are owned by the top boxes and see each other."""
    x = np.array([[0.01, 0.01, 0.12], [0.01, 0.0115, 0.12], [0.04, 0.04, 0.05]])
    dec = GridDecomposition(cuts=((0.0, 0.025, 0.05), (0.0, 0.011, 0.05), (0.0, 0.1)), halo=3e-3)
    owners = dec.owner(x)
    assert owners[0] != owners[1]  # either side of the y cut, both above z = 0.1
    assert 1 in dec.ghosts(owners[0], x)[0] and 0 in dec.ghosts(owners[1], x)[0]


def test_the_grid_cuts_the_least_area():
    halo = 3e-3
    assert grid_shape(4, (0.05, 0.05, 0.4), halo) == (1, 1, 4)  # a tall column: slabs across it
    assert grid_shape(4, (0.4, 0.05, 0.05), halo) == (4, 1, 1)
    assert grid_shape(4, (0.2, 0.2, 0.02), halo) == (2, 2, 1)  # a wide flat bed: a 2D grid
    assert grid_shape(8, (0.1, 0.1, 0.1), halo) == (2, 2, 2)  # a cube
    assert grid_shape(3, (0.1, 0.1, 0.1), halo) == (1, 1, 3)  # ties: fewest cut axes, z first
    assert grid_shape(4, (0.2, 0.2, 0.005), halo) == (2, 2, 1)  # boxes thinner than the halo are not an option
    with pytest.raises(ValueError, match="use fewer ranks"):
        grid_shape(16, (0.01, 0.01, 0.01), halo)
