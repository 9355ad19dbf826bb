"""The slab decomposition (warpdem/parallel/decomposition.py): ownership, ghosts, load balance."""

import numpy as np
import pytest

from warpdem.parallel import SlabDecomposition


def _bed(n=4000, seed=0):
    """A deposition-like cloud: dense at the bottom (z exponential), radii 0.5-1.5 mm."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(0, 0.05, n), rng.uniform(0, 0.05, n), rng.exponential(0.02, n) % 0.1])
    return x, rng.uniform(0.5e-3, 1.5e-3, n)


def _pairs_within(x, reach, axis, length=None):
    """Brute force: (i, j, shift along axis of j's nearest image) for |x_i - x_j| < reach_ij."""
    d = x[None, :, :] - x[:, None, :]
    shift = np.zeros(d.shape[:2])
    if length is not None:
        shift = -length * np.round(d[..., axis] / length)
        d[..., axis] += shift
    i, j = np.nonzero((np.linalg.norm(d, axis=2) < reach) & ~np.eye(len(x), dtype=bool))
    return i, j, shift[i, j]


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("ranks", [2, 3, 5])
def test_every_pair_an_owner_needs_is_owned_or_a_ghost(ranks, periodic):
    x, r = _bed(1500, seed=ranks)
    skin = 0.5 * r.min()
    halo = 2 * r.max() + skin
    dec = SlabDecomposition.balanced(x, ranks, axis=2, lo=0.0, hi=0.1, halo=halo, periodic=periodic)
    owners = dec.owner(x)
    assert np.bincount(owners, minlength=ranks).sum() == len(x)
    i, j, shift = _pairs_within(x, r[:, None] + r[None, :] + skin, 2, dec.length if periodic else None)
    crossing = 0
    for rank in range(ranks):
        ghost, ghost_shift = dec.ghosts(rank, x)
        present = set(zip(ghost.tolist(), np.round(ghost_shift / dec.length).astype(int).tolist()))
        assert not any(owners[g] == rank and s == 0 for g, s in present)  # no owned particle as a ghost
        mine = owners[i] == rank
        for a, b, s in zip(i[mine], j[mine], shift[mine]):
            image = int(np.round(s / dec.length))
            if owners[b] == rank and image == 0:
                continue
            crossing += 1
            assert (int(b), image) in present, (rank, a, b, image)
        # and no ghost from beyond the halo
        z = x[ghost, 2] + ghost_shift
        assert np.all((z >= dec.cuts[rank] - halo) & (z < dec.cuts[rank + 1] + halo))
    assert crossing > 20  # the check saw pairs across the cuts


def test_balanced_cuts_follow_the_density():
    x, r = _bed(4000)
    dec = SlabDecomposition.balanced(x, 4, axis=2, lo=0.0, hi=0.1, halo=3.5e-3)
    counts = dec.counts(x)
    assert counts.max() - counts.min() <= 1 and dec.imbalance(x) < 1e-3
    widths = np.diff(dec.cuts)
    assert widths[0] < widths[-1] / 3  # narrow where the bed is dense
    uniform = SlabDecomposition(axis=2, cuts=(0.0, 0.025, 0.05, 0.075, 0.1), halo=3.5e-3)
    assert uniform.imbalance(x) > 1.0  # equal widths: the bottom slab holds most of the bed


def test_slabs_keep_a_halo_apart():
    x = np.zeros((100, 3))
    x[:, 2] = np.linspace(0.0, 1e-3, 100)  # all particles in 1 mm: quantile cuts would be 0.2 mm apart
    dec = SlabDecomposition.balanced(x, 5, axis=2, lo=0.0, hi=0.1, halo=5e-3)
    assert np.diff(dec.cuts).min() >= 5e-3 - 1e-15
    assert dec.imbalance(x) > 0  # widened at the balance's expense, and that is reported
    with pytest.raises(ValueError, match="less than the halo"):
        SlabDecomposition(axis=0, cuts=(0.0, 0.002, 0.1), halo=5e-3)
    with pytest.raises(ValueError, match="strictly increasing"):
        SlabDecomposition(axis=0, cuts=(0.0, 0.0), halo=1e-3)
