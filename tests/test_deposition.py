"""Gravity deposition into a box reaches a plausible random packing (VALIDATION.md bands)."""

import numpy as np
import pytest

import warpdem as wd
from warpdem.analysis import packing_fraction_in_box
from warpdem.scene.packing import lattice_positions, uniform_radii

W = 0.02  # box width [m]


def _deposit(friction, count=1000, duration=0.35):
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=friction, restitution=0.3)
    scene.add_material("wall", young=2e11, poisson=0.3, friction=friction, restitution=0.3)
    pos = lattice_positions((0, 0, 0), (W, W, 0.08), 0.0026, jitter=0.0002, seed=7, count=count)
    scene.add_spheres(pos, uniform_radii(count, 0.0008, 0.0012, seed=8), "glass")
    scene.add_box((-1e-4, -1e-4, -1e-4), (W + 1e-4, W + 1e-4, 0.1), "wall")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=duration)
    x, r = sim.positions(), sim.radii()
    top = np.percentile(x[:, 2] + r, 95)
    margin = 0.003  # about 1.5 diameters from walls, floor and free surface
    phi = packing_fraction_in_box(x, r, (margin, margin, margin), (W - margin, W - margin, top - margin))
    bulk = np.all((x > margin) & (x < [W - margin, W - margin, top - margin]), axis=1)
    c = sim.contacts()
    pairs = c["wall"] < 0
    per_particle = np.bincount(np.concatenate([c["i"][pairs], c["j"][pairs]]), minlength=len(r))
    return sim, phi, per_particle[bulk].mean()


def test_frictional_deposition_packing():
    """mu = 0.5: a loose-to-medium random packing, between random loose (0.536-0.555 at high
    friction) and random close packing (0.634-0.64); coordination between 4 (isostatic, infinite
    friction) and 6 (frictionless)."""
    sim, phi, z = _deposit(0.5)
    assert sim.kinetic_energy() < 1e-7  # settled: < 1e-4 of the potential energy released
    assert 0.55 < phi < 0.635
    assert 4.0 < z < 6.0


@pytest.mark.slow
def test_frictionless_deposition_is_denser():
    _, phi_rough, z_rough = _deposit(0.5)
    sim, phi, z = _deposit(0.0, duration=0.6)
    assert phi > phi_rough + 0.02 and 0.60 < phi < 0.645
    assert z > z_rough + 0.5 and z < 6.5
