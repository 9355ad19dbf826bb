"""Checkpoints: an exact restart (bitwise on the same device), clear errors for bad files, and
crash safety (a kill at any moment leaves the previous checkpoint usable)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

import warpdem as wd
from warpdem.io.checkpoint import CheckpointError
from warpdem.scene.packing import lattice_positions, random_orientations, uniform_radii


def _pile():
    """Spheres falling into a box with friction: contacts forming, walls, rebuilds."""
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.4)
    scene.add_material("steel", young=2e11, poisson=0.3, friction=0.3, restitution=0.5)
    pos = lattice_positions((0, 0, 0), (0.02, 0.02, 0.01), 0.0022, jitter=0.0002, seed=1, count=150)
    # thrown down at 0.3 m/s: the lowest layer lands (1 mm) within the first ~1000 steps
    scene.add_spheres(pos, uniform_radii(len(pos), 0.0008, 0.001, seed=2), "glass",
                      velocities=np.tile([0.0, 0.0, -0.3], (len(pos), 1)))
    scene.add_box((-0.001, -0.001, -0.001), (0.021, 0.021, 0.02), "steel")
    return scene


def _servo_box():
    from test_specimen_box import _loose_specimen

    return _loose_specimen(count=150)[0]


def _superquadrics():
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("sand", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.4)
    pos = lattice_positions((0, 0, 0), (0.02, 0.02, 0.01), 0.0028, jitter=0.0002, seed=3, count=60)
    scene.add_superquadrics(pos, (0.0012, 0.0009, 0.0008), exponents=(0.6, 0.8), material="sand",
                            orientations=random_orientations(len(pos), 4), velocities=np.tile([0.0, 0.0, -0.5], (len(pos), 1)))
    scene.add_box((-0.001, -0.001, -0.001), (0.021, 0.021, 0.02), "sand")
    return scene


def _cell():
    from test_periodic_cell import _cloud

    return _cloud()


def _control(sim):
    if sim.specimen is not None:
        sim.specimen.control(stress={"x": 5e4, "y": 5e4, "z": 5e4})


@pytest.mark.parametrize("build", [_pile, _servo_box, _superquadrics, _cell])
def test_resume_continues_bitwise(build, tmp_path):
    """A run of 2 x 3000 steps with a checkpoint and a restart in between (not at a block's end)
    is the uninterrupted run to the last bit: particles, contact history, wall and cell control."""
    straight = wd.Simulation(build(), device="cpu")
    _control(straight)
    straight.step(6000)
    first = wd.Simulation(build(), device="cpu")
    _control(first)
    first.step(3000)
    first.save_checkpoint(tmp_path / "run.ckpt")
    resumed = wd.Simulation.from_checkpoint(tmp_path / "run.ckpt")
    assert resumed.step_count == 3000 and resumed.time == first.time
    resumed.step(3000)
    # each run rebuilds here if its next step would (contacts() does that rebuild now): both alike
    contacts = straight.contacts(), resumed.contacts()
    assert straight.solver.rebuild_count > 2 and len(contacts[0]["i"]) >= 5  # contacts live across the cut
    for key in contacts[0]:
        np.testing.assert_array_equal(contacts[1][key], contacts[0][key])
    for read in ("positions", "velocities", "angular_velocities", "orientations"):
        np.testing.assert_array_equal(getattr(resumed, read)(), getattr(straight, read)())
    np.testing.assert_array_equal(resumed.wall_forces(), straight.wall_forces())
    assert resumed.solver.rebuild_count == straight.solver.rebuild_count
    if straight.specimen is not None:
        np.testing.assert_array_equal(resumed.specimen.spans(), straight.specimen.spans())


def test_resume_after_radius_growth_continues_bitwise(tmp_path):
    """Grown radii (scale_radii) and a servo: the restart keeps the model's fixed-point wall-load
    units and grid origin as the run set them at its start (a model built from the grown scene
    derives other units, and the servo then moves the walls by other round-off)."""
    def grown():
        sim = wd.Simulation(_servo_box(), device="cpu")
        _control(sim)
        sim.scale_radii(1.08)
        return sim

    straight = grown()
    straight.step(3000)
    first = grown()
    first.step(1500)
    first.save_checkpoint(tmp_path / "run.ckpt")
    resumed = wd.Simulation.from_checkpoint(tmp_path / "run.ckpt")
    resumed.step(1500)
    np.testing.assert_array_equal(resumed.positions(), straight.positions())
    np.testing.assert_array_equal(resumed.specimen.spans(), straight.specimen.spans())


def test_bad_checkpoints_give_clear_errors(tmp_path):
    sim = wd.Simulation(_pile(), device="cpu")
    sim.step(100)
    good = sim.save_checkpoint(tmp_path / "good.ckpt")
    data = good.read_bytes()
    (tmp_path / "cut.ckpt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated|damaged"):
        wd.Simulation.from_checkpoint(tmp_path / "cut.ckpt")
    # flip bits inside the position data: HDF5 still opens it, the checksum does not match
    with h5py.File(good, "r") as f:
        offset = f["state/position"].id.get_offset()
    damaged = bytearray(data)
    damaged[offset + 8] ^= 0xFF
    (tmp_path / "flip.ckpt").write_bytes(bytes(damaged))
    with pytest.raises(CheckpointError, match="checksum"):
        wd.Simulation.from_checkpoint(tmp_path / "flip.ckpt")
    other = tmp_path / "other.ckpt"
    other.write_bytes(data)
    with h5py.File(other, "a") as f:
        f.attrs["warpdem_version"] = "0.0.1"
    with pytest.raises(CheckpointError, match="only with the version that wrote it"):
        wd.Simulation.from_checkpoint(other)
    results = tmp_path / "results.h5"
    with wd.HDF5Writer(results) as out:
        out.write(sim)
    with pytest.raises(CheckpointError, match="not a warpdem checkpoint"):
        wd.Simulation.from_checkpoint(results)


WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    import warpdem as wd
    from test_checkpoint import _pile
    sim = wd.Simulation(_pile(), device="cpu")
    while True:
        sim.step(64)
        sim.save_checkpoint({path!r})
        print("step", sim.step_count, flush=True)
""")


def _next_tagged(stream, tag):
    """The next stdout line starting with ``tag`` (Warp may print its banner first)."""
    for line in stream:
        if line.startswith(tag):
            return line.split()[1:]
    raise AssertionError(f"the child process ended before printing {tag!r}")


def test_a_kill_during_checkpointing_leaves_a_usable_checkpoint(tmp_path):
    """A process that checkpoints over and over is killed (SIGKILL) at arbitrary moments: every
    time, the checkpoint on disk loads, and it is one of the states it wrote."""
    path = tmp_path / "loop.ckpt"
    script = WRITER.format(tests=os.path.dirname(__file__), path=str(path))
    rng = np.random.default_rng(0)
    for trial in range(3):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        steps = [int(_next_tagged(proc.stdout, "step")[0]) for _ in range(2)]  # two checkpoints written
        time.sleep(rng.uniform(0.0, 0.3))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        sim = wd.Simulation.from_checkpoint(path)
        assert sim.step_count % 64 == 0 and sim.step_count >= steps[0]


RUNNER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    import warpdem as wd
    from test_checkpoint import _pile
    sim = wd.Simulation(_pile(), device="cpu")
    print("start now", flush=True)
    sim.run(duration=100.0, checkpoint={path!r}, checkpoint_interval=0.002)
""")


def test_sigint_writes_a_checkpoint_before_stopping(tmp_path):
    path = tmp_path / "run.ckpt"
    proc = subprocess.Popen([sys.executable, "-c", RUNNER.format(tests=os.path.dirname(__file__), path=str(path))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _next_tagged(proc.stdout, "start")
    deadline = time.time() + 120
    while not path.exists() and time.time() < deadline:  # the periodic checkpoint
        time.sleep(0.1)
    periodic = wd.Simulation.from_checkpoint(path).step_count
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0 and "KeyboardInterrupt" in err and "checkpoint written" in err
    final = wd.Simulation.from_checkpoint(path)
    assert final.step_count > periodic
