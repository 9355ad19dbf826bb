"""Porosity of fluid cells from spheres: exact intersection volumes on the device."""

import numpy as np
import pytest

from coupling.porosity import POROSITY_FLOOR, porosity_field, solid_volume_field
from warpdem.analysis import sphere_box_volume


def test_cell_volumes_match_the_host_exact_volumes():
    """Random spheres on a 4 x 3 x 5 grid of cells about two diameters wide: every cell's solid
    volume equals the host's 24-point sphere-box volumes summed over the spheres (8 points per
    piece on the device: 1e-6 relative per cell)."""
    rng = np.random.default_rng(1)
    cell, dims, origin = np.array([2e-3, 2.5e-3, 2e-3]), (4, 3, 5), np.array([0.0, 0.0, 0.0])
    x = rng.uniform(origin, origin + cell * dims, (200, 3))
    r = rng.uniform(0.3e-3, 0.6e-3, 200)
    field = solid_volume_field(x, r, origin, cell, dims)
    expected = np.zeros(dims)
    for idx in np.ndindex(*dims):
        lo = origin + np.array(idx) * cell
        expected[idx] = sphere_box_volume(x, r, lo, lo + cell).sum()
    np.testing.assert_allclose(field, expected, rtol=1e-6, atol=1e-12 * expected.max())  # measured 5.4e-7


def test_volume_is_conserved_and_reproducible():
    """Spheres inside the grid deposit all their volume (cut by any number of cell faces), and
    the field is the same bits when the particles are given in another order."""
    rng = np.random.default_rng(2)
    cell, dims = np.full(3, 1.5e-3), (6, 6, 6)
    r = rng.uniform(0.2e-3, 0.7e-3, 300)
    x = rng.uniform(r[:, None], 6 * 1.5e-3 - r[:, None], size=(300, 3))
    field = solid_volume_field(x, r, (0, 0, 0), cell, dims)
    assert field.sum() == pytest.approx((4 / 3 * np.pi * r**3).sum(), rel=1e-9)
    order = rng.permutation(len(r))
    np.testing.assert_array_equal(solid_volume_field(x[order], r[order], (0, 0, 0), cell, dims), field)


def test_porosity_floor():
    """Overlapping spheres filling a cell more than it holds: porosity floored, not negative."""
    x = np.tile([[0.5e-3, 0.5e-3, 0.5e-3]], (10, 1))
    eps = porosity_field(x, 0.5e-3, (0, 0, 0), np.full(3, 1e-3), (1, 1, 1))
    assert eps[0, 0, 0] == POROSITY_FLOOR


def test_periodic_axes_take_back_what_crosses_the_seam():
    """A sphere across a periodic face deposits its part beyond it in the cells on the other
    side: its whole volume is in the grid, split as the exact volumes of its two halves say."""
    from warpdem.analysis.volume import sphere_box_volume

    cell, dims, r = np.full(3, 2e-3), (3, 3, 3), 0.8e-3
    x = np.array([[0.3e-3, 3e-3, 3e-3]])  # 0.5 mm of it sticks out below x = 0
    field = solid_volume_field(x, [r], (0, 0, 0), cell, dims, periodic=(True, False, False))
    assert field.sum() == pytest.approx(4 / 3 * np.pi * r**3, rel=1e-9)
    beyond = sphere_box_volume(x, np.array([r]), np.array([-1.0, -1, -1]), np.array([0.0, 1, 1])).sum()
    assert field[2].sum() == pytest.approx(beyond, rel=1e-9)  # in the last cells along x
    clipped = solid_volume_field(x, [r], (0, 0, 0), cell, dims)  # not periodic: that part is dropped
    assert clipped.sum() == pytest.approx(4 / 3 * np.pi * r**3 - beyond, rel=1e-9)
