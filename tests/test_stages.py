"""Multi-stage workflows from a scene file: run in order, each stage's end written, rerun from one."""

import h5py
import numpy as np
import pytest

from warpdem.scene.toml import scene_from_text
from warpdem.specimen import stages

SCENE = """
gravity = [0.0, 0.0, 0.0]
[materials.sand]
density = 2650.0
young = 3e8
poisson = 0.25
friction = 0.5
restitution = 0.3
[materials.platen]
young = 3e9
poisson = 0.25
restitution = 0.3
[[spheres]]
material = "sand"
seed = 3
random_packing = { lo = [0.0, 0.0, 0.0], hi = [0.006, 0.006, 0.006], porosity = 0.75, uniform = [0.8e-3, 1.0e-3] }
[[boxes]]
lo = [0.0, 0.0, 0.0]
hi = [0.006, 0.006, 0.006]
material = "platen"
specimen = true
[[stages]]
name = "consolidate"
procedure = "isotropic_compression"
p0 = 5e4
friction = 0.1
[[stages]]
name = "hold"
procedure = "run"
steps = 256
[[stages]]
name = "shear"
procedure = "shear"
sigma3 = 5e4
axial_strain_rate = 2.0
axial_strain = 0.01
records = 4
"""


def test_stages_run_in_order_and_a_later_stage_reruns_from_its_predecessor(tmp_path, capsys):
    scene = scene_from_text(SCENE)
    assert [s["name"] for s in scene.stages] == ["consolidate", "hold", "shear"]
    stages.run_stages(scene, "cpu", tmp_path, progress=False)
    files = [stages.stage_file(tmp_path, k, n) for k, n in enumerate(["consolidate", "hold", "shear"])]
    assert all(f.exists() for f in files)
    with h5py.File(files[0]) as f:
        assert f.attrs["procedure"] == "isotropic_compression" and "reached" in f.attrs["report"]
        np.testing.assert_allclose(f["state/stress"][()], 5e4, rtol=0.01)
    with h5py.File(files[2]) as f:
        first_run = f["record/axial_strain"][()], f["record/q"][()]
    # the hold stage's end is the shear stage's start: same particles, walls where they were
    held = stages.read_stage_scene(files[1], scene)
    assert held.particles.count == scene.particles.count
    assert np.all(np.ptp(held.particles.position, axis=0) < 0.006)  # compressed
    # from the previous stage's checkpoint: the same bits as the full run
    stages.run_stages(scene, "cpu", tmp_path, from_stage="shear", progress=False)
    with h5py.File(files[2]) as f:
        rerun = f["record/axial_strain"][()], f["record/q"][()]
    np.testing.assert_array_equal(rerun[0], first_run[0])
    np.testing.assert_array_equal(rerun[1], first_run[1])
    # another scene's checkpoint is refused, naming the first difference; the particles' state
    # (which the earlier stages moved) is not compared, their count is
    denser = scene_from_text(SCENE.replace("density = 2650.0", "density = 2700.0"))
    with pytest.raises(ValueError, match=r"--from-stage 'shear': stage 2's .*hold.ckpt: the checkpoint was written for "
                                         r"another scene \(first difference: materials.sand.density: 2650.0 in the "
                                         r"checkpoint, 2700.0 in the scene file\)"):
        stages.run_stages(denser, "cpu", tmp_path, from_stage="shear", progress=False)
    fewer = scene_from_text(SCENE.replace("porosity = 0.75", "porosity = 0.8"))
    with pytest.raises(ValueError, match=r"first difference: particle count: \d+ in the checkpoint, \d+ in the scene"):
        stages.run_stages(fewer, "cpu", tmp_path, from_stage="shear", progress=False)
    # a dry run builds the start of the stages, reports and lists them, and writes nothing
    capsys.readouterr()
    before = sorted((p.name, p.stat().st_mtime_ns) for p in tmp_path.iterdir())
    stages.run_stages(scene, "cpu", tmp_path, from_stage="shear", progress=False, dry_run=True)
    said = capsys.readouterr().out
    assert "numerical safety" in said and "stage 3/3 'shear': shear" in said and "nothing was run or written" in said
    assert "stage 2/3" not in said and sorted((p.name, p.stat().st_mtime_ns) for p in tmp_path.iterdir()) == before
    stages.run_stages(scene, "cpu", tmp_path / "dry", progress=False, dry_run=True)
    assert "stage 1/3 'consolidate'" in capsys.readouterr().out and not (tmp_path / "dry").exists()
    # without it (here: the checkpoint is another kind's, a run over MPI ranks'), from the stage
    # file's scene: fresh contacts, the same test but not the same bits
    checkpoint = stages.stage_checkpoint(tmp_path, 1, "hold")
    checkpoint.unlink()
    with h5py.File(checkpoint, "w") as f:
        f.attrs["format"] = "warpdem-distributed-checkpoint"
    stages.run_stages(scene, "cpu", tmp_path, from_stage="shear", progress=False)
    assert "its checkpoint is a distributed run's: fresh contacts" in capsys.readouterr().out
    with h5py.File(files[2]) as f:
        rerun = f["record/axial_strain"][()], f["record/q"][()]
        assert f["record/q"][0] > 0.0  # the start state carries the consolidation stress
    np.testing.assert_allclose(rerun[0], first_run[0], atol=1e-6)
    np.testing.assert_allclose(rerun[1], first_run[1], rtol=0.3, atol=0.05 * 5e4)


@pytest.mark.parametrize("stage, message", [
    ({"name": "a", "procedure": "bake"}, "procedure = 'bake'"),
    ({"name": "a", "procedure": "shear", "speed": 1}, "unknown key 'speed'"),
    ({"name": "a b", "procedure": "run", "steps": 1}, "letters, digits"),
    ({"name": "a", "procedure": "run"}, "exactly one of duration"),
])
def test_stage_errors(stage, message):
    with pytest.raises(ValueError, match=message):
        stages.check_stages([stage])
    with pytest.raises(ValueError, match="used by an earlier stage"):
        stages.check_stages([{"name": "a", "procedure": "run", "steps": 1}] * 2)


def test_from_stage_needs_the_earlier_files(tmp_path):
    with pytest.raises(ValueError, match="is missing"):
        stages.run_stages(scene_from_text(SCENE), "cpu", tmp_path, from_stage="shear", progress=False)
    with pytest.raises(ValueError, match="no such stage"):
        stages.run_stages(scene_from_text(SCENE), "cpu", tmp_path, from_stage="bake", progress=False)


@pytest.mark.parametrize("stage, message", [
    ({"procedure": "run", "duration": "long"}, r"\[\[stages\]\] #1 \(run\) duration = 'long': must be a number \[s\], not a string"),
    ({"procedure": "run", "steps": 2.5}, r"steps = 2.5: must be a whole number > 0"),
    ({"procedure": "isotropic_compression", "p0": True}, r"p0 = True: must be a number \[Pa\], not a true/false value"),
    ({"procedure": "isotropic_compression", "p0": -5e4}, r"p0 = -50000.0: must be a finite number > 0 \[Pa\]"),
    ({"procedure": "radius_expansion", "porosity": 1.5}, r"porosity = 1.5: must lie in \(0.0, 1.0\)"),
    ({"procedure": "shear", "sigma3": 5e4, "axial_strain_rate": 1.0, "axial_strain": float("nan")},
     r"axial_strain = nan: must be a finite number"),
    ({"procedure": "shear", "sigma3": 5e4, "axial_strain_rate": 1.0, "axial_strain": 0.1, "axis": "w"},
     r"axis = 'w': must be one of 'x', 'y', 'z'"),
    ({"procedure": "shear", "sigma3": 5e4, "axial_strain_rate": 1.0, "axial_strain": 0.1, "progress": "yes"},
     r"progress = 'yes': must be true or false"),
    ({"procedure": "equilibrium", "condition": "stable"}, r"condition: a Python function, not a scene-file value"),
    ({"procedure": "equilibrium", "friction": -0.1}, r"friction = -0.1: must lie in \[0.0, 10.0\]"),
])
def test_stage_values_are_checked_when_the_file_is_read(stage, message):
    """A stage's values by type and range before anything is built (not when the stage runs)."""
    with pytest.raises(ValueError, match=message):
        stages.check_stages([{"name": "a", **stage}])


def test_the_stage_schema_names_the_procedures_parameters():
    """The scene layer's table of stage keys (warpdem.scene.stage_schema) is each procedure's
    signature (warpdem.specimen.procedures) after the simulation, and run's duration or steps."""
    import inspect

    from warpdem.scene.stage_schema import PROCEDURE_KEYS

    from warpdem.scene.stage_schema import COMMON_KEYS, VALUE_CHECKS

    assert set(PROCEDURE_KEYS) == {"run", *stages.PROCEDURES}
    assert {k for keys in PROCEDURE_KEYS.values() for k in keys} | set(COMMON_KEYS) - {"name", "procedure"} \
        == set(VALUE_CHECKS)  # every key a file may give has its value check
    for name, function in stages.PROCEDURES.items():
        assert PROCEDURE_KEYS[name] == tuple(list(inspect.signature(function).parameters)[1:]), name
