"""Fixed materials: particles that never move while contacts (and a fluid) still act on them and
are reported; their place in the scene file, the results, checkpoints and MPI ranks."""

import numpy as np
import pytest

import warpdem as wd
from warpdem.scene.toml import scene_from_dict, scene_to_dict
from warpdem.specimen.procedures import unbalanced_force_ratio


def post_and_grain(fixed=True):
    """A grain dropped onto a post of a fixed material (both glass-like, 1 mm radius)."""
    scene = wd.Scene(precision="float64")
    scene.add_material("grain", density=2600.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.add_material("post", density=2600.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2, fixed=fixed)
    scene.set_domain((-0.01, -0.01, -0.01), (0.01, 0.01, 0.02))
    scene.add_spheres([[0.0, 0.0, 0.0]], [1e-3], "post")
    scene.add_spheres([[2e-4, 0.0, 2.2e-3]], [1e-3], "grain")
    return scene


def test_a_fixed_particle_stays_put_and_carries_the_load():
    sim = wd.Simulation(post_and_grain(), device="cpu")
    assert sim.model.config.fixed_particles
    start = sim.positions()[0].copy()
    sim.run(duration=0.02)
    assert np.array_equal(sim.positions()[0], start)  # bitwise where it was
    assert not sim.velocities()[0].any() and not sim.angular_velocities()[0].any()
    assert sim.positions()[1, 2] < 2e-3  # the grain landed (and rolls off the post's top)
    force, _ = sim.contact_forces()
    assert force[0, 2] < 0  # the post feels the grain: its contact force is reported
    np.testing.assert_allclose(force[0], -force[1], rtol=0, atol=1e-15)


def test_a_loaded_fixed_particle_does_not_count_as_unbalanced():
    scene = post_and_grain()
    scene.particles.position[1] = [0.0, 0.0, 1.999e-3]  # the grain balanced on top (1 um overlap)
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    sim.run(duration=0.03)
    weight = sim.masses()[1] * 9.81
    force, _ = sim.contact_forces()
    assert force[0, 2] == pytest.approx(-weight, rel=1e-3)  # settled: the post carries the weight
    assert unbalanced_force_ratio(sim) < 1e-3  # the post's (fixed) reaction is not an imbalance


def test_scenes_without_fixed_materials_compile_none_of_it_and_write_no_key():
    scene = post_and_grain(fixed=False)
    assert not wd.Simulation(scene, device="cpu").model.config.fixed_particles
    assert all("fixed" not in m for m in scene_to_dict(scene)["materials"].values())
    again = scene_from_dict(scene_to_dict(post_and_grain()))
    assert again.materials["post"].fixed and not again.materials["grain"].fixed
    assert again.fixed_particles().tolist() == [True, False]


def test_fixed_must_be_true_or_false_and_cannot_follow_a_deforming_cell():
    scene = wd.Scene()
    with pytest.raises(ValueError, match=r"material 'post' fixed = 'yes': must be true or false"):
        scene.add_material("post", density=2600.0, young=1e7, poisson=0.3, fixed="yes")
    with pytest.raises(ValueError, match=r"\[materials.post\].*unknown key"):
        scene_from_dict({"materials": {"post": {"density": 2600.0, "young": 1e7, "fixd": True}}})
    scene = wd.Scene(precision="float64")
    scene.add_material("post", density=2600.0, young=1e7, poisson=0.3, fixed=True)
    scene.set_domain((0, 0, 0), (0.01, 0.01, 0.01), periodic=(True, True, True), deformable=True)
    scene.add_spheres([[0.005, 0.005, 0.005]], [1e-3], "post")
    with pytest.raises(ValueError, match="fixed materials in a deformable periodic cell"):
        wd.Simulation(scene, device="cpu")


def test_fixed_particles_in_the_results_paraview_and_a_bitwise_restart(tmp_path):
    straight = wd.Simulation(post_and_grain(), device="cpu")
    straight.run(steps=600)
    first = wd.Simulation(post_and_grain(), device="cpu")
    first.run(steps=300)
    first.save_checkpoint(tmp_path / "half.h5")
    resumed = wd.Simulation.from_checkpoint(tmp_path / "half.h5", device="cpu")
    assert resumed.model.config.fixed_particles
    resumed.run(steps=300)
    assert np.array_equal(resumed.positions(), straight.positions())
    assert np.array_equal(resumed.velocities(), straight.velocities())

    with wd.HDF5Writer(tmp_path / "results.h5") as out:
        out.write(straight)
    res = wd.read_results(tmp_path / "results.h5")
    assert res["fixed"].tolist() == [1, 0]
    from warpdem.io.vtu import export_vtu

    written = export_vtu(tmp_path / "results.h5", tmp_path / "vtu")
    import meshio

    mesh = meshio.read(written["particles"][0])
    assert mesh.point_data["fixed"].tolist() == [1, 0]
