"""Diffusion smoothing of the porosity (coupling.smoothing, Sun & Xiao 2015): it conserves the
void volume, adds exactly b^2/2 to the field's variance per axis on any grid (the Gaussian
kernel exp(-r^2/b^2)), creates no new extrema, and walls reflect; a scene that does not ask for
it is unchanged."""

import numpy as np
import pytest
import warp as wp

from coupling.smoothing import PorositySmoother, smoothing_steps


def smooth(field, bandwidth, spacing, periodic=(False, False, False)):
    f = wp.array(field, dtype=wp.float64, device="cpu")
    PorositySmoother(bandwidth, spacing, field.shape, periodic, wp.float64, "cpu")(f)
    return f.numpy()


def moments(field, spacing):
    """Total, centroid and variance per axis of a field on cells of ``spacing``."""
    axes = [(np.arange(n) + 0.5) * h for n, h in zip(field.shape, spacing)]
    total = field.sum()
    centre = [np.einsum("ijk,i->", field, axes[0]) / total, np.einsum("ijk,j->", field, axes[1]) / total,
              np.einsum("ijk,k->", field, axes[2]) / total]
    variance = [np.einsum("ijk,i->", field, (axes[0] - centre[0]) ** 2) / total,
                np.einsum("ijk,j->", field, (axes[1] - centre[1]) ** 2) / total,
                np.einsum("ijk,k->", field, (axes[2] - centre[2]) ** 2) / total]
    return total, np.array(centre), np.array(variance)


@pytest.mark.parametrize("spacing", [(1e-3, 1e-3, 1e-3), (0.5e-3, 1e-3, 2e-3), (2.5e-3, 2.5e-3, 2.5e-3)])
def test_a_deposit_spreads_by_the_kernel_variance_on_any_grid(spacing):
    """A block of solid in the middle of a large grid: the total is kept to round-off, the centroid
    stays, and the variance grows by b^2/2 per axis exactly (the discrete heat equation's second
    moment grows by 2 tau for any spacing), so the smoothing has the same width on every grid."""
    b = 3e-3
    dims = tuple(int(round(0.06 / h)) for h in spacing)
    solid = np.zeros(dims)
    mid = [n // 2 for n in dims]
    solid[mid[0] - 1:mid[0] + 1, mid[1] - 1:mid[1] + 1, mid[2] - 1:mid[2] + 1] = 0.6
    smoothed = smooth(1.0 - solid, b, spacing)
    total0, centre0, var0 = moments(solid, spacing)
    total, centre, var = moments(1.0 - smoothed, spacing)
    assert total == pytest.approx(total0, rel=1e-12)
    np.testing.assert_allclose(centre, centre0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(var - var0, b * b / 2, rtol=1e-9)
    assert smoothed.min() >= 0.4 - 1e-15 and smoothed.max() <= 1.0 + 1e-15  # no new extrema


def test_walls_reflect_and_periodic_axes_wrap():
    """Against a wall the void volume stays in the grid (no flux); across a periodic boundary the
    deposit spreads to the other side by the same kernel."""
    spacing, b = (1e-3, 1e-3, 1e-3), 2e-3
    solid = np.zeros((4, 4, 24))
    solid[:, :, 0] = 0.5  # a layer against the z- wall
    walled = 1.0 - smooth(1.0 - solid, b, spacing)
    assert walled.sum() == pytest.approx(solid.sum(), rel=1e-12)
    profile = walled.mean(axis=(0, 1))
    assert profile[0] > profile[1] > profile[2] > profile[5] > 0.0  # decays away from the wall
    # the same with z periodic: half of it crosses to the top cells, symmetric about the layer
    wrapped = (1.0 - smooth(1.0 - solid, b, spacing, periodic=(True, True, True))).mean(axis=(0, 1))
    np.testing.assert_allclose(wrapped[1:6], wrapped[-1:-6:-1], rtol=1e-12)
    assert wrapped.sum() == pytest.approx(profile.sum(), rel=1e-12)


def test_step_count_and_validation():
    steps, dtau = smoothing_steps(3e-3, (1e-3, 1e-3, 1e-3))
    assert steps * dtau == pytest.approx(0.25 * 9e-6) and dtau <= 1e-6 / 6 * (1 + 1e-12)
    import warpdem as wd

    scene = wd.Scene()
    scene.set_domain((0, 0, 0), (0.01, 0.01, 0.01))
    with pytest.raises(ValueError, match=r"add_fluid smoothing_length = -0.001: must lie in \(0.0, .*\] \[m\]"):
        scene.add_fluid(cells=(2, 2, 2), smoothing_length=-1e-3)
    scene.add_fluid(cells=(2, 2, 2), smoothing_length=2e-3)
    from warpdem.scene.toml import scene_from_dict, scene_to_dict

    assert scene_from_dict(scene_to_dict(scene)).fluid.smoothing_length == 2e-3
    scene.add_fluid(cells=(2, 2, 2))
    assert "smoothing_length" not in scene_to_dict(scene)["fluid"]  # off: the scene file is as before


def test_a_coupled_bed_with_smoothing_keeps_the_momentum_identity():
    """The smoothed porosity feeds the drag laws, the interstitial velocity and the fluid alike,
    so the fluid's push on the particles over the area is still the pressure drop (0.5 %), with
    the bed ending mid-cell; the porosity the fields report is the smoothed one the run used,
    and it holds the bed's void volume."""
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    from test_coupling_edges import balance, lattice_bed

    cell = 3e-3
    sim, eps, length, width = lattice_bed(cell, "velocity", 0, offset=0.4 * cell, smoothing=2e-3)
    sim.run(duration=0.03)
    dp, push, superficial = balance(sim, width)
    assert push == pytest.approx(dp, rel=0.005)
    porosity = sim.fluid.fields()["porosity"]
    from coupling.porosity import porosity_field

    cells = np.array(porosity.shape)
    raw = porosity_field(sim.positions(), sim.radii(), (0, 0, 0), (width / 2, width / 2, cell), tuple(cells),
                         periodic=(True, True, False))
    assert porosity.sum() == pytest.approx(raw.sum(), rel=1e-12)  # the void volume kept
    assert np.abs(np.diff(porosity.mean(axis=(0, 1)))).max() < np.abs(np.diff(raw.mean(axis=(0, 1)))).max()
