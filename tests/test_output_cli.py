"""HDF5 results, their survival of a killed run, scene files and the command line."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest
from helpers import periodic_gas, run_cli

import warpdem as wd
from warpdem.apps.cli import NO_CUDA_DRIVER

SCENE_TOML = textwrap.dedent(
    """
    gravity = [0.0, 0.0, -9.81]
    contact = "linear"

    [materials.sand]
    density = 2650.0
    normal_stiffness = 1.0e4
    friction = 0.5
    restitution = 0.4

    [materials.steel]
    normal_stiffness = 1.0e6
    friction = 0.3

    [[pairs]]
    materials = ["sand", "steel"]
    friction = 0.2

    [[spheres]]
    material = "sand"
    lattice = { lo = [0.0, 0.0, 0.0], hi = [0.02, 0.02, 0.02], spacing = 0.0025, jitter = 0.0002 }
    radius = 0.001
    seed = 4

    [[boxes]]
    lo = [-0.0001, -0.0001, -0.0001]
    hi = [0.0201, 0.0201, 0.03]
    material = "steel"

    [run]
    duration = 0.02
    dt = 1.0e-5                   # s: 500 steps an output interval (a dt_factor would not divide it)

    [output]
    interval = 0.005
    contacts = true
    """
)


def test_results_file_round_trip(tmp_path):
    sim = wd.Simulation(periodic_gas(friction=0.3, restitution=0.5), device="cpu")
    with wd.HDF5Writer(tmp_path / "r.h5", contacts=True) as w:
        sim.run(steps=400, output=w, output_interval=100 * sim.dt)
    res = wd.read_results(tmp_path / "r.h5")
    assert list(res["step"]) == [0, 100, 200, 300, 400]
    assert np.array_equal(res["position"][-1], sim.positions())
    assert np.array_equal(res["velocity"][-1], sim.velocities())
    assert res["radius"] == pytest.approx(sim.radii())
    assert res["kinetic_energy"][-1] == pytest.approx(sim.kinetic_energy())
    c = sim.contacts()
    assert np.array_equal(res["contacts"][-1]["i"], c["i"])
    assert res["contacts"][-1]["normal_force"] == pytest.approx(c["normal_force"])
    assert res["attrs"]["format_version"] == 3 and res["attrs"]["contact"] == "hertz_mindlin"
    np.testing.assert_allclose(res["wall_point"][-1], sim.wall_points())


KILL_SCRIPT = textwrap.dedent(
    """
    import sys, warp as wp
    wp.config.quiet = True
    sys.path.insert(0, {tests!r})
    import warpdem as wd
    from helpers import periodic_gas
    sim = wd.Simulation(periodic_gas(count_per_axis=10, length=0.06), device="cpu")
    with wd.HDF5Writer(sys.argv[1], contacts=True) as w:
        print("started", flush=True)
        sim.run(steps=10**7, output=w, output_interval=sim.dt * 5)
    """
)


@pytest.mark.parametrize("delay", [0.3, 0.7, 1.1])
def test_killed_run_leaves_readable_file(tmp_path, delay):
    """SIGKILL at an arbitrary moment while snapshots are being appended."""
    script = tmp_path / "run.py"
    script.write_text(KILL_SCRIPT.format(tests=os.path.dirname(__file__)))
    path = tmp_path / "killed.h5"
    proc = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE, text=True)
    try:
        while proc.stdout.readline().strip() != "started":  # skip anything Warp prints first
            assert proc.poll() is None
        time.sleep(delay)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    res = wd.read_results(path)
    k = len(res["step"])
    assert k >= 1
    assert list(res["step"]) == [5 * i for i in range(k)]
    assert res["position"].shape == (k, 1000, 3) and np.isfinite(res["position"]).all()
    assert len(res["contacts"]) == k
    if delay == 0.3:  # the writer's "open for write" flag: plain h5py refuses the file until it is repaired
        with pytest.raises(OSError, match="already open for write"):
            h5py.File(path, "r")
        out = _cli("repair", "killed.h5", "--out", "repaired.h5", cwd=tmp_path)
        assert out.returncode == 0 and f"{k} complete snapshots" in out.stdout, out.stderr
        with h5py.File(tmp_path / "repaired.h5", "r") as f:  # plain h5py now
            assert f["snapshots/position"].shape == (k, 1000, 3)
            assert f["contacts/first"].shape == (k,)
        repaired = wd.read_results(tmp_path / "repaired.h5")
        for name in ("step", "position", "velocity", "kinetic_energy"):
            np.testing.assert_array_equal(repaired[name], res[name])
        for a, b in zip(repaired["contacts"], res["contacts"]):
            np.testing.assert_array_equal(a["normal_force"], b["normal_force"])
        assert repaired["attrs"].keys() == res["attrs"].keys()
        assert _cli("repair", "missing.h5", cwd=tmp_path).returncode == 2


def _cli(*args, cwd):
    return run_cli(*args, cwd=cwd)


def test_cli_run_scene_file(tmp_path):
    (tmp_path / "scene.toml").write_text(SCENE_TOML)
    out = _cli("run", "scene.toml", "--device", "cpu", "--out", "res", "--no-progress", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    short = _cli("run", "scene.toml", "--device", "cpu", "--out", "short", "--duration", "0.002", cwd=tmp_path)
    assert short.returncode == 0, short.stderr
    end = float(short.stdout.split("(to t = ")[1].split(" s")[0])
    assert abs(end - 0.002) < 1e-5  # --duration overrides the file's [run] duration
    assert NO_CUDA_DRIVER not in out.stderr  # Warp's native line, on a machine without a GPU
    for line in ("particle-steps/s", "dt ", "x critical", "max overlap ratio", "kinetic energy"):
        assert line in out.stdout
    res = wd.read_results(tmp_path / "res" / "results.h5")
    assert len(res["step"]) == 5 and res["position"].shape[1] == 512
    assert res["attrs"]["scene"].startswith("\ngravity")
    assert (res["contacts"][-1]["wall"] >= 0).any()  # particles rest on the floor


def test_cli_errors_and_info(tmp_path):
    (tmp_path / "bad.toml").write_text("gravty = [0, 0, 1]\n")
    out = _cli("run", "bad.toml", cwd=tmp_path)
    assert out.returncode == 2 and "unknown key(s) gravty" in out.stderr
    out = _cli("run", "missing.toml", cwd=tmp_path)
    assert out.returncode == 2 and "cannot be read" in out.stderr
    out = _cli("info", cwd=tmp_path)
    assert out.returncode == 0 and "warp    1.19.0" in out.stdout and "cpu" in out.stdout


def test_demo_scene_is_valid(tmp_path):
    out = _cli("demo", "--write-scene", "demo.toml", cwd=tmp_path)
    assert out.returncode == 0
    scene = wd.Scene.from_toml(tmp_path / "demo.toml")
    assert scene.particles.count == 5000 and len(scene.planes) == 6
    scene.validate()
    # the README's main job must not trip its own safety checks on its first screen
    assert not wd.Simulation(scene, device="cpu").safety_report().findings


def test_scene_to_dict_round_trip():
    from warpdem.scene.toml import scene_from_dict

    a = periodic_gas(friction=0.3)
    b = scene_from_dict(a.to_dict())
    assert np.array_equal(a.particles.position, b.particles.position)
    assert np.array_equal(a.particles.angular_velocity, b.particles.angular_velocity)
    assert b.domain == a.domain and b.materials == a.materials


def test_import_does_not_load_jax():
    code = "import sys, warpdem, coupling; assert 'jax' not in sys.modules; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr


def test_cli_resume_from_a_checkpoint(tmp_path):
    """A short run leaves OUT/checkpoint.h5; --resume continues it to the scene's end, writing
    the rest of the results to results_from_stepN.h5; the end equals the uninterrupted run."""
    (tmp_path / "scene.toml").write_text(SCENE_TOML)
    full = _cli("run", "scene.toml", "--device", "cpu", "--out", "full", "--no-progress", cwd=tmp_path)
    part = _cli("run", "scene.toml", "--device", "cpu", "--out", "part", "--no-progress", "--duration", "0.004",
                cwd=tmp_path)
    assert full.returncode == 0 and part.returncode == 0, part.stderr
    assert (tmp_path / "part" / "checkpoint.h5").exists()
    rest = _cli("run", "scene.toml", "--device", "cpu", "--out", "part", "--no-progress", "--resume",
                "part/checkpoint.h5", cwd=tmp_path)
    assert rest.returncode == 0, rest.stderr
    assert "resumed from part/checkpoint.h5" in rest.stdout
    end = wd.read_results(tmp_path / "full" / "results.h5")
    step = wd.Simulation.from_checkpoint(tmp_path / "part" / "checkpoint.h5").step_count  # the end, rewritten
    files = sorted((tmp_path / "part").glob("results_from_step*.h5"))
    assert len(files) == 1
    resumed = wd.read_results(files[0])
    assert resumed["step"][-1] == end["step"][-1] == step
    np.testing.assert_array_equal(resumed["position"][-1], end["position"][-1])
