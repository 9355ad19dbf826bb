"""Specimen generation: size distributions match the request; random packings do not overlap."""

import numpy as np
import pytest

from warpdem.scene import generate

SIZES = [0.1e-3, 0.2e-3, 0.4e-3, 0.8e-3, 1.6e-3]
PASSING = [0.0, 10.0, 45.0, 85.0, 100.0]


def test_sieve_curve_sample_matches_the_requested_grading():
    """5000 particles: the sample's percent passing by mass at every sieve within 1.5 points,
    and inside the sieve range."""
    d = generate.sieve_curve_diameters(SIZES, PASSING, 5000, seed=1)
    assert d.min() >= SIZES[0] and d.max() <= SIZES[-1]
    np.testing.assert_allclose(generate.mass_passing(d, SIZES), PASSING, atol=1.5)


def test_sieve_curve_between_sieves_is_log_uniform_by_mass():
    """One bin [a, 4a]: half the mass below the geometric midpoint 2a."""
    d = generate.sieve_curve_diameters([1e-3, 4e-3], [0.0, 100.0], 20000, seed=2)
    assert generate.mass_passing(d, [2e-3])[0] == pytest.approx(50.0, abs=1.0)


def test_named_distributions():
    d = generate.lognormal_diameters(1e-3, 0.3, 20000, seed=3)
    assert np.median(d) == pytest.approx(1e-3, rel=0.01)
    assert np.std(np.log(d)) == pytest.approx(0.3 * 0.986, rel=0.02)  # truncated at +-3 sigma
    u = generate.uniform_diameters(1e-3, 2e-3, 10000, seed=4)
    assert u.min() >= 1e-3 and u.max() <= 2e-3
    np.testing.assert_allclose(np.quantile(u, [0.25, 0.5, 0.75]), [1.25e-3, 1.5e-3, 1.75e-3], rtol=0.005)


def test_random_packing_has_no_overlaps_and_the_porosity_asked_for():
    lo, hi = np.zeros(3), np.full(3, 0.012)
    pos, r = generate.random_packing(lo, hi, generate.uniform_diameters(0.8e-3, 1.2e-3, 5000, seed=5), porosity=0.75,
                                     seed=6)
    assert np.all(pos - r[:, None] >= lo) and np.all(pos + r[:, None] <= hi)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(len(r))
    assert np.all(d >= r[:, None] + r[None, :])
    phi = (4 / 3 * np.pi * r**3).sum() / 0.012**3
    assert 0.25 <= phi < 0.25 + 4 / 3 * np.pi * 0.6e-3**3 / 0.012**3 + 1e-12
    # a sample of the distribution, not its largest members, and placed largest first
    assert 0.8e-3 <= 2 * r.min() < 0.85e-3 and np.all(np.diff(r) <= 0)


def test_a_porosity_target_keeps_the_grading_at_any_count():
    """The grains a porosity target keeps are a stratified subsample of the sizes given: at the
    triaxial example's scale (~600 grains) the specimen's sieve curve stays within 0.5 points of
    the sample's for every one of 20 seeds (a prefix of the shuffled sample, as before, missed by
    2.1 points in the median, 30 % of seeds by more than 3)."""
    sizes = np.array([0.25, 0.3, 0.355, 0.425, 0.5]) * 3e-3
    passing = [0.0, 15.0, 50.0, 85.0, 100.0]
    volume = 2 * 0.0085**3
    for seed in range(20):
        d = generate.sieve_curve_diameters(sizes, passing, 8000, seed=seed)
        kept = generate.subsample_to_porosity(d, volume, 0.72)
        assert 500 < len(kept) < 700
        solid = np.pi / 6 * (kept**3).sum() / volume
        assert 0.28 <= solid < 0.28 + np.pi / 6 * kept.max() ** 3 / volume
        np.testing.assert_allclose(generate.mass_passing(kept, sizes), generate.mass_passing(d, sizes), atol=0.5)


def test_generation_errors():
    with pytest.raises(ValueError, match="rise from 0 to 100"):
        generate.sieve_curve_diameters(SIZES, [5, 10, 45, 85, 100], 10)
    with pytest.raises(ValueError, match="increasing"):
        generate.sieve_curve_diameters([1e-3, 0.5e-3], [0, 100], 10)
    with pytest.raises(ValueError, match="jams near 0.38"):
        generate.random_packing((0, 0, 0), (0.005,) * 3, np.full(400, 1e-3), attempts_per_particle=50)
    with pytest.raises(ValueError, match="fill only"):
        generate.random_packing((0, 0, 0), (0.01,) * 3, np.full(10, 1e-3), porosity=0.5)
