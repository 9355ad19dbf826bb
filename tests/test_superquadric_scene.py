"""Superquadric input: checks with clear errors, blockiness and exponents, TOML, results file."""

import math

import numpy as np
import pytest

import warpdem as wd
from warpdem.scene.toml import scene_from_dict, scene_from_text
from warpdem.shapes.superquadric import shape as sq


def _scene():
    scene = wd.Scene(contact="linear")
    scene.add_material("sand", density=2650.0, normal_stiffness=1e4, friction=0.5)
    scene.add_material("wall", normal_stiffness=1e4)
    return scene


def test_bad_superquadric_input_names_field_range_and_reason():
    scene = _scene()
    with pytest.raises(ValueError, match=r"eps1 = 1.5: must lie in \[0.1, 1.0\] \(blockiness n = 2/eps in \[2, 20\]\)"
                                         r".*ridges of infinite curvature"):
        scene.add_superquadrics([[0, 0, 0]], (1, 1, 1), exponents=(1.5, 1.0), material="sand")
    with pytest.raises(ValueError, match=r"eps2 = 0.05: must lie in \[0.1, 1.0\]"):
        scene.add_superquadrics([[0, 0, 0]], (1, 1, 1), exponents=(1.0, 0.05), material="sand")
    with pytest.raises(ValueError, match=r"eps1 = 0.08: must lie"):  # blockiness 25 -> eps 0.08
        scene.add_superquadrics([[0, 0, 0]], (1, 1, 1), blockiness=(25.0, 2.0), material="sand")
    with pytest.raises(ValueError, match=r"half_axes\[1\] = \[1.0, -1.0, 1.0\]: must be > 0 \[m\]"):
        scene.add_superquadrics([[0, 0, 0], [1, 0, 0]], [(1, 1, 1), (1, -1, 1)], exponents=(1, 1), material="sand")
    with pytest.raises(ValueError, match="give exactly one of exponents"):
        scene.add_superquadrics([[0, 0, 0]], (1, 1, 1), material="sand")
    with pytest.raises(ValueError, match=r"orientations\[0\] = \[1.0, 1.0, 0.0, 0.0\]: a unit quaternion \(w, x, y, z\)"):
        scene.add_superquadrics([[0, 0, 0]], (1, 1, 1), exponents=(1, 1), material="sand", orientations=[[1, 1, 0, 0]])
    with pytest.raises(ValueError, match="density = None"):
        scene.add_superquadrics([[0, 0, 0]], (1, 1, 1), exponents=(1, 1), material="wall")
    assert scene.particles.count == 0  # nothing half-added


def test_blockiness_is_two_over_exponent_and_shapes_are_shared():
    scene = _scene()
    a = scene.add_superquadrics([[0, 0, 0], [1, 0, 0]], (0.02, 0.01, 0.01), blockiness=(4.0, 8.0), material="sand")
    b = scene.add_superquadrics([[2, 0, 0]], (0.02, 0.01, 0.01), exponents=(0.5, 0.25), material="sand")
    assert list(a) == [0, 1] and list(b) == [2]
    assert scene.shapes == [wd.scene.SuperquadricShape((0.02, 0.01, 0.01), (0.5, 0.25))]
    assert scene.shapes[0].blockiness == (4.0, 8.0)
    assert np.all(scene.particles.shape == 0)


@pytest.mark.parametrize("shape", [(0.02, 0.01, 0.01, 1.0, 1.0), (0.01, 0.01, 0.01, 0.2, 0.2),
                                   (0.02, 0.015, 0.01, 0.4, 0.8)])
def test_bounding_radius_contains_the_body(shape):
    r = sq.bounding_radius(*shape)
    far = np.linalg.norm(sq.surface_points(*shape, count=600), axis=1).max()
    assert far <= r <= far * 1.003


TOML = """
contact = "linear"
[materials.sand]
density = 2650.0
normal_stiffness = 1e4
[[spheres]]
material = "sand"
positions = [[0.0, 0.0, 0.1]]
radius = 0.005
[[superquadrics]]
material = "sand"
positions = [[0.05, 0.0, 0.1], [0.1, 0.0, 0.1]]
half_axes = [0.01, 0.007, 0.005]
blockiness = [4.0, 2.0]
random_orientations = true
seed = 3
[[planes]]
point = [0, 0, 0]
normal = [0, 0, 1]
material = "sand"
"""


def test_toml_superquadrics_and_round_trip():
    scene = scene_from_text(TOML)
    p = scene.particles
    assert list(p.shape) == [-1, 0, 0] and scene.shapes[0].exponents == (0.5, 1.0)
    assert np.allclose(np.linalg.norm(p.orientation, axis=1), 1.0) and not np.allclose(p.orientation[1], p.orientation[2])
    again = scene_from_dict(scene.to_dict())
    for name in ("position", "orientation", "shape", "radius"):
        assert np.array_equal(getattr(again.particles, name), getattr(p, name))
    assert again.shapes == scene.shapes
    with pytest.raises(ValueError, match=r"\[\[superquadrics\]\] #1: unknown key\(s\) axes"):
        scene_from_text(TOML.replace("half_axes", "axes"))


def test_results_file_has_orientations_and_shapes(tmp_path):
    scene = scene_from_text(TOML)
    sim = wd.Simulation(scene, device="cpu")
    with wd.HDF5Writer(tmp_path / "r.h5", contacts=True) as w:
        sim.run(duration=0.05, output=w)
    res = wd.read_results(tmp_path / "r.h5")
    assert np.array_equal(res["orientation"][-1], sim.orientations())
    assert list(res["shape"]) == [-1, 0, 0]
    assert res["shape_half_axes"].tolist() == [[0.01, 0.007, 0.005]]
    assert res["shape_exponents"].tolist() == [[0.5, 1.0]]
    assert res["orientation"][0][0].tolist() == [1.0, 0.0, 0.0, 0.0]  # the sphere
    assert math.isclose(np.linalg.norm(res["orientation"][-1][1]), 1.0, rel_tol=1e-6)
