"""Each bad input raises ValueError naming the field, the value, the range and the unit."""

import math

import numpy as np
import pytest

import warpdem as wd


def _scene(**kw):
    scene = wd.Scene(**kw)
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5,
                       normal_stiffness=1e4)
    return scene


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"density": -1.0}, r"density = -1.0: must be a finite number > 0 \[kg/m\^3\]"),
        ({"density": 0.0}, r"density = 0.0: must be a finite number > 0"),
        ({"young": 0.0}, r"young = 0.0: must be a finite number > 0 \[Pa\]"),
        ({"young": math.inf}, r"young = inf: must be a finite number > 0 \[Pa\]"),
        ({"normal_stiffness": -5.0}, r"normal_stiffness = -5.0: must be a finite number > 0 \[N/m\]"),
        ({"poisson": 0.5}, r"poisson = 0.5: must lie in \(-1.0, 0.5\)"),
        ({"poisson": -1.0}, r"poisson = -1.0: must lie in \(-1.0, 0.5\)"),
        ({"friction": -0.1}, r"friction = -0.1: must lie in \[0.0, inf\)"),
        ({"restitution": 0.0}, r"restitution = 0.0: must lie in \(0.0, 1.0\]"),
        ({"restitution": 1.2}, r"restitution = 1.2: must lie in \(0.0, 1.0\]"),
        ({"rolling_friction": -1}, r"rolling_friction = -1: must lie in"),
    ],
)
def test_material_values(kwargs, message):
    scene = wd.Scene()
    props = {"density": 2500.0, "young": 5e7, "poisson": 0.25, **kwargs}
    with pytest.raises(ValueError, match=message):
        scene.add_material("m", **props)


def test_stiffness_ratio_outside_soil_range_warns():
    with pytest.warns(UserWarning, match="stiffness_ratio = 0.3: outside 0.66-1.0"):
        wd.Scene().add_material("m", density=1.0, normal_stiffness=1.0, stiffness_ratio=0.3)


def test_scene_options():
    with pytest.raises(ValueError, match="contact = 'hooke': must be one of 'hertz_mindlin', 'linear'"):
        wd.Scene(contact="hooke")
    with pytest.raises(ValueError, match="precision = 'float16'"):
        wd.Scene(precision="float16")
    with pytest.raises(ValueError, match=r"gravity\[0\] = \[nan, 0.0, 0.0\]: must be finite"):
        wd.Scene(gravity=(math.nan, 0, 0))


def test_particles():
    scene = _scene()
    with pytest.raises(ValueError, match=r"radii\[1\] = -0.001: must be a finite number > 0 \[m\]"):
        scene.add_spheres([[0, 0, 0], [1, 1, 1]], [0.001, -0.001], "glass")
    with pytest.raises(ValueError, match=r"radii\[0\] = 0.0"):
        scene.add_spheres([[0, 0, 0]], 0.0, "glass")
    with pytest.raises(ValueError, match=r"positions\[1\] = \[inf, 0.0, 0.0\]: must be finite \[m\]"):
        scene.add_spheres([[0, 0, 0], [np.inf, 0, 0]], 0.001, "glass")
    with pytest.raises(ValueError, match=r"add_spheres material = 'sand': unknown material \(known: 'glass'\)"):
        scene.add_spheres([[0, 0, 0]], 0.001, "sand")
    with pytest.raises(ValueError, match=r"velocities: expected shape \(1, 3\)"):
        scene.add_spheres([[0, 0, 0]], 0.001, "glass", velocities=[[0, 0]])
    with pytest.raises(ValueError, match="unknown material"):
        scene.add_plane((0, 0, 0), (0, 0, 1), "steel")
    with pytest.raises(ValueError, match="unknown material"):
        scene.set_pair("glass", "steel", friction=0.1)
    with pytest.raises(ValueError, match="friction = -1: must lie in"):
        scene.set_pair("glass", "glass", friction=-1)


def test_particles_outside_walls_or_domain():
    scene = _scene()
    scene.add_spheres([[0.5, 0.5, 0.5], [0.5, 0.5, 1.5]], 0.01, "glass")
    scene.add_box((0, 0, 0), (1, 1, 1), "glass")
    with pytest.raises(ValueError, match=r"particle 1 at \[0.5, 0.5, 1.5\] \[m\] lies outside wall 5"):
        wd.Simulation(scene, device="cpu")
    scene = _scene()
    scene.add_spheres([[0.5, 0.5, 0.5], [0.5, 2.0, 0.5]], 0.01, "glass")
    scene.set_domain((0, 0, 0), (1, 1, 1))
    with pytest.raises(ValueError, match=r"particle 1 at \[0.5, 2.0, 0.5\] \[m\] lies outside the domain"):
        wd.Simulation(scene, device="cpu")


def test_initial_overlaps_count_and_worst():
    scene = _scene()
    scene.add_spheres([[0, 0, 0], [0.0019, 0, 0], [0.1, 0, 0], [0.1015, 0, 0]], 0.001, "glass")
    with pytest.raises(ValueError, match=r"2 contacts overlap at the start; worst is particle 2 with particle 3, "
                                         r"overlap 0.0005 m = 0.5 of the radius"):
        wd.Simulation(scene, device="cpu")
    wd.Simulation(scene, device="cpu", allow_overlap=True)  # accepted when asked for


def test_time_step_above_critical():
    """Above one contact's stable step: refused, naming the limit; between the dense-packing
    limit and it: a safety finding (tests/test_timestep.py)."""
    scene = _scene()
    scene.add_spheres([[0, 0, 0]], 0.001, "glass")
    sim = wd.Simulation(scene, device="cpu")
    with pytest.raises(ValueError, match=r"dt = .* s: above the stable step of a single contact of this scene, .* s"):
        wd.Simulation(scene, device="cpu", dt=1.01 * sim.time_step_limits.single_contact)
    with pytest.raises(ValueError, match=r"dt_factor = 1.5: must lie in \(0.0, 1.0\]"):
        wd.Simulation(scene, device="cpu", dt_factor=1.5)


def test_law_needs_its_material_data():
    scene = wd.Scene(contact="linear")
    scene.add_material("m", density=2500.0, young=5e7, poisson=0.25)
    scene.add_spheres([[0, 0, 0]], 0.001, "m")
    with pytest.raises(ValueError, match=r"material 'm' normal_stiffness = None: contact='linear' needs it \[N/m\]"):
        wd.Simulation(scene, device="cpu")
    scene = wd.Scene()
    scene.add_material("m", density=2500.0, normal_stiffness=1e3)
    scene.add_spheres([[0, 0, 0]], 0.001, "m")
    with pytest.raises(ValueError, match=r"material 'm' young = None: contact='hertz_mindlin' needs it \[Pa\]"):
        wd.Simulation(scene, device="cpu")


def test_unknown_toml_keys_are_listed(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('contact = "linear"\ngravty = [0, 0, -9.81]\n')
    with pytest.raises(ValueError, match=r"scene file '.*s.toml': top level: unknown key\(s\) gravty; valid keys are gravity, contact"):
        wd.Scene.from_toml(path)
    path.write_text('[materials.glass]\ndensity = 2500.0\nyoungs = 1e7\n')
    with pytest.raises(ValueError, match=r"\[materials.glass\]: unknown key\(s\) youngs; valid keys are density, young"):
        wd.Scene.from_toml(path)
    path.write_text('[run]\nduraton = 1.0\n')
    with pytest.raises(ValueError, match=r"\[run\]: unknown key\(s\) duraton"):
        wd.Scene.from_toml(path)
    path.write_text('contact = "linear"\n[[spheres]]\nmaterial="x"\n')
    with pytest.raises(ValueError, match="give exactly one of positions, lattice, file or random_packing"):
        wd.Scene.from_toml(path)
    path.write_text("contact = \n")
    with pytest.raises(ValueError, match="not valid TOML"):
        wd.Scene.from_toml(path)


def test_an_error_in_a_block_names_the_block_first(tmp_path):
    """An API message that happens to mention the block's kind (add_spheres for [[spheres]]) still
    gets the block's number in front: a file with several blocks says which one."""
    path = tmp_path / "s.toml"
    path.write_text('[materials.glass]\ndensity = 2500.0\nyoung = 1e7\npoisson = 0.3\nfriction = 0.5\n'
                    'restitution = 0.5\n'
                    '[[spheres]]\nmaterial = "glass"\npositions = [[0.0, 0.0, 0.0]]\nradius = 0.001\n'
                    '[[spheres]]\nmaterial = "glass"\npositions = [[0.01, 0.0, 0.0]]\nradius = -0.001\n')
    with pytest.raises(ValueError, match=r"^scene file '.*s.toml': \[\[spheres\]\] #2: .*radi"):
        wd.Scene.from_toml(path)
