"""A coupled scene's files: TOML round trip, bitwise restart from a checkpoint taken between two
fluid steps, fluid fields in the results file and in ParaView output."""

import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)  # tests only: the library never sets it

import warpdem as wd  # noqa: E402
from warpdem.scene.toml import scene_from_dict, scene_to_dict  # noqa: E402


def cloud_scene(smoothing_length=None):
    """30 glass beads (d = 1 mm) settling in a closed water-filled box, cells of 4 mm (the
    porosity smoothed over ``smoothing_length`` [m] if given)."""
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=2500.0, young=1e7, poisson=0.3, friction=0.4, restitution=0.3)
    scene.set_domain((0, 0, 0), (0.012, 0.012, 0.024))
    scene.add_box((0, 0, 0), (0.012, 0.012, 0.024), "glass")
    rng = np.random.default_rng(5)
    grid = np.stack(np.meshgrid(*(np.arange(3),) * 2, np.arange(4), indexing="ij"), -1).reshape(-1, 3)[:30]
    positions = 0.002 + grid * [0.004, 0.004, 0.003] + 0.0005 * rng.random((30, 3)) + [0, 0, 0.01]
    scene.add_spheres(positions, np.full(30, 5e-4), "glass")
    scene.add_fluid(cells=(3, 3, 6), coupling_interval=5, drag_law="beetstra",
                    boundaries={"z+": {"kind": "pressure", "value": 0.0}}, smoothing_length=smoothing_length)
    return scene


def test_fluid_survives_the_toml_round_trip():
    scene = cloud_scene()
    again = scene_from_dict(scene_to_dict(scene))
    assert again.fluid == scene.fluid


@pytest.mark.parametrize("smoothing_length", [None, 3e-3])
def test_coupled_restart_is_bitwise(tmp_path, smoothing_length):
    straight = wd.Simulation(cloud_scene(smoothing_length), device="cpu")
    straight.step(300)
    first = wd.Simulation(cloud_scene(smoothing_length), device="cpu")
    first.step(132)  # between two fluid steps (every 5): the held fluid force must come back
    first.save_checkpoint(tmp_path / "c.h5")
    resumed = wd.Simulation.from_checkpoint(tmp_path / "c.h5")
    assert resumed.scene.fluid.smoothing_length == smoothing_length  # the checkpoint's scene keeps it
    resumed.step(168)
    assert np.array_equal(resumed.positions(), straight.positions())
    assert np.array_equal(resumed.velocities(), straight.velocities())
    for name, value in straight.fluid.fields().items():
        assert np.array_equal(resumed.fluid.fields()[name], value), name
    assert np.abs(straight.velocities()).max() > 1e-3  # the beads are moving


def test_fluid_fields_in_results_and_paraview(tmp_path):
    sim = wd.Simulation(cloud_scene(), device="cpu")
    with wd.HDF5Writer(tmp_path / "r.h5") as writer:
        sim.run(steps=100, output=writer, output_interval=50 * sim.dt)
    res = wd.read_results(tmp_path / "r.h5")
    assert res["fluid_porosity"].shape == (3, 3, 3, 6)
    assert res["fluid_velocity"].shape == (3, 3, 3, 6, 3)
    assert np.array_equal(res["fluid_pressure"][-1], sim.fluid.fields()["pressure"])
    assert res["fluid_porosity"][-1].min() < 0.99  # the beads are in the field
    from warpdem.io.vtu import export_vtu

    written = export_vtu(tmp_path / "r.h5", tmp_path / "vtu")
    assert len(written["fluid"]) == 3 and (tmp_path / "vtu" / "fluid.pvd").exists()
    import meshio

    mesh = meshio.read(written["fluid"][-1])
    assert mesh.cells[0].type == "hexahedron" and len(mesh.cells[0].data) == 54
    assert np.allclose(mesh.cell_data["porosity"][0], res["fluid_porosity"][-1].reshape(-1))


def test_warpdem_run_of_a_coupled_scene_file(tmp_path):
    from warpdem.apps.cli import main

    text = """
precision = "float64"
[materials.glass]
density = 2500.0
young = 1e7
poisson = 0.3
[[spheres]]
material = "glass"
positions = [[0.006, 0.006, 0.012], [0.0062, 0.0058, 0.016]]
radius = 5e-4
[[boxes]]
lo = [0.0, 0.0, 0.0]
hi = [0.012, 0.012, 0.024]
material = "glass"
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.012, 0.012, 0.024]
[fluid]
cells = [3, 3, 6]
coupling_interval = 5
[fluid.boundaries]
"z+" = {kind = "pressure", value = 0.0}
[run]
steps = 200
[output]
interval = 1e-3
vtu = "vtu"
"""
    (tmp_path / "scene.toml").write_text(text)
    assert main(["run", str(tmp_path / "scene.toml"), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    res = wd.read_results(tmp_path / "out" / "results.h5")
    assert res["fluid_pressure"].shape[1:] == (3, 3, 6)
    assert res["velocity"][-1][:, 2].max() < 0  # both beads sink
    assert (tmp_path / "out" / "vtu" / "fluid.pvd").exists()
