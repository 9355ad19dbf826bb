"""warpdem.parallel over real MPI ranks (mpiexec -n 2..4 on this machine); skipped without mpi4py."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mpi4py")


def _mpiexec():
    here = Path(sys.executable).parent / "mpiexec"  # the mpich wheel installs it beside python
    return str(here) if here.exists() else shutil.which("mpiexec")


def _run(script: str, ranks: int, *arguments: str):
    mpiexec = _mpiexec()
    if mpiexec is None:
        pytest.skip("no mpiexec")
    path = Path(__file__).with_name(script)
    result = subprocess.run([mpiexec, "-n", str(ranks), sys.executable, str(path), *arguments], capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f"ok on {ranks} ranks" in result.stdout


@pytest.mark.parametrize("ranks", [2, 3, 4])
def test_ghost_exchange_and_migration_over_mpi(ranks):
    """Each rank's ghosts and fields against the whole-cloud answer; migration loses and doubles
    nothing (tests/mpi_exchange_check.py)."""
    _run("mpi_exchange_check.py", ranks)


@pytest.mark.parametrize("ranks", [2, 3, 4])
def test_runs_on_several_ranks_are_the_single_rank_runs(ranks):
    """A falling pile with friction and walls, a periodic gas across its seam and an oblique
    impact, on K ranks (slabs, re-decomposed at every list rebuild, particles migrating with
    their contact history) against one Simulation: the same to round-off; Chung & Ooi's T1 and
    T3 impacts spread over the slabs, and the gas again, with rows sorted by id: bitwise
    (tests/mpi_runner_check.py)."""
    _run("mpi_runner_check.py", ranks)


@pytest.mark.parametrize("ranks", [2, 4])
@pytest.mark.parametrize("specimen", ["box", "cell"])
def test_stages_on_several_ranks_are_the_single_rank_stages(specimen, ranks):
    """`warpdem run` of a scene's [[stages]] (radius expansion with a friction change, isotropic
    compression, a hold, drained shear) in a specimen box or a deformable periodic cell on K
    ranks: every stage file bitwise one rank's, and the shear stage rerun from the ranks'
    checkpoint of the hold on other boxes bitwise the same (tests/mpi_stages_check.py)."""
    _run("mpi_stages_check.py", ranks, specimen)


PILE = """# 200 spheres falling into a box (the MPI command-line tests)
gravity = [0.0, 0.0, -9.81]
precision = "float64"

[materials.glass]
density = 2500.0
young = 5.0e7
poisson = 0.25
friction = 0.5
restitution = 0.5

[[spheres]]
material = "glass"
lattice = { lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.03], spacing = 0.0024, jitter = 0.0002, count = 200 }
radius_range = [0.0008, 0.0011]
seed = 3

[[boxes]]
lo = [-0.0001, -0.0001, -0.0001]
hi = [0.0121, 0.0121, 0.04]
material = "glass"

[run]
steps = 8000
dt = 6.0e-6          # s: ~0.2 of the Rayleigh time, the step the step counts here were chosen for

[output]
interval = 0.002
"""

STATE = ("position", "velocity", "angular_velocity")


def _warpdem(tmp_path, ranks: int, *args, tuning="rows_by_id=1"):
    import os

    env = {**os.environ, "WARPDEM_STEP_TUNING": tuning}
    command = [sys.executable, "-m", "warpdem", "run", "pile.toml", "--no-progress", *args]
    if ranks > 1:
        mpiexec = _mpiexec()
        if mpiexec is None:
            pytest.skip("no mpiexec")
        command = [mpiexec, "-n", str(ranks), *command]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result.stdout


def test_mpirun_warpdem_run_equals_one_rank_bitwise_and_restarts_on_other_ranks(tmp_path):
    """`mpiexec -n 3 warpdem run pile.toml` (the unchanged scene file) writes the results file of
    one rank's run, state bitwise the same at every snapshot with rows sorted by particle id (the
    force sums then do not depend on the decomposition); a run stopped half way on 2 ranks and
    resumed from its checkpoint on 4 (a 2 x 1 x 2 grid of boxes) ends bitwise where the one-rank
    run does; `warpdem merge`
    rebuilds the results file from the parts."""
    import numpy as np

    import warpdem as wd

    (tmp_path / "pile.toml").write_text(PILE)
    _warpdem(tmp_path, 1, "--out", "one")
    out = _warpdem(tmp_path, 3, "--out", "three")
    assert "3 MPI ranks, slabs along z" in out and "load imbalance" in out
    one, three = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "three/results.h5")
    assert len(one["time"]) == len(three["time"]) == 26 and three["attrs"]["ranks"] == 3  # 0, every 325 steps, 8000
    assert one["coordination_number"][-1] > 0.5  # landing and piling up: contacts, across the cuts too
    for name in (*STATE, "time", "step", "kinetic_energy", "coordination_number", "max_overlap_ratio"):
        np.testing.assert_array_equal(three[name], one[name], err_msg=name)
    np.testing.assert_allclose(three["wall_force"], one["wall_force"], rtol=0, atol=1e-12 * np.abs(one["wall_force"]).max())
    np.testing.assert_array_equal(three["radius"], one["radius"])
    counts = three["rank_particle_count"]  # (snapshots, ranks): the load balance over the run
    assert counts.shape == (26, 3) and (counts.sum(axis=1) == 200).all()
    assert (counts.max(axis=1) / counts.mean(axis=1) - 1 < 0.1).all()  # the cuts follow the particles

    # half way on 2 ranks (the checkpoint), the rest on 4
    half = 4000 * float(one["attrs"]["dt"])
    _warpdem(tmp_path, 2, "--out", "two", "--duration", repr(half))
    out = _warpdem(tmp_path, 4, "--out", "two", "--resume", "two/checkpoint.h5", "--grid", "2x1x2")
    assert "resumed from two/checkpoint.h5 at step 4000" in out and "on 4 ranks" in out
    assert "4 MPI ranks, 2 x 1 x 2 boxes" in out
    resumed = wd.read_results(tmp_path / "two/results_from_step4000.h5")
    assert resumed["step"][-1] == one["step"][-1] == 8000
    for name in STATE:
        np.testing.assert_array_equal(resumed[name][-1], one[name][-1], err_msg=name)

    merged = subprocess.run([sys.executable, "-m", "warpdem", "merge", "three/results.parts.json", "--out",
                             "again.h5"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert merged.returncode == 0, merged.stderr
    again = wd.read_results(tmp_path / "again.h5")
    for name in (*STATE, "kinetic_energy", "wall_force"):
        np.testing.assert_array_equal(again[name], three[name], err_msg=name)


def test_mpirun_dry_run_and_a_resume_from_another_scenes_checkpoint(tmp_path):
    """Under mpirun, --dry-run builds the ranks' simulations, reports the split and the steps, and
    writes nothing; --resume refuses a distributed checkpoint of another scene (exit 2), naming
    the first difference, as a one-rank run does."""
    mpiexec = _mpiexec()
    if mpiexec is None:
        pytest.skip("no mpiexec")
    (tmp_path / "pile.toml").write_text(PILE)
    out = _warpdem(tmp_path, 2, "--out", "dry", "--dry-run")
    assert "dry run on 2 ranks: owned particles per rank [" in out and "8000 steps of 6.0000e-06 s would follow" in out
    assert not (tmp_path / "dry").exists()
    _warpdem(tmp_path, 2, "--out", "two", "--duration", "0.0006")
    (tmp_path / "pile.toml").write_text(PILE.replace("density = 2500.0", "density = 2600.0"))
    refused = subprocess.run([mpiexec, "-n", "2", sys.executable, "-m", "warpdem", "run", "pile.toml", "--resume",
                              "two/checkpoint.h5", "--out", "two", "--no-progress"], cwd=tmp_path, capture_output=True,
                             text=True, timeout=600)
    assert refused.returncode == 2, refused.stderr[-2000:]
    assert ("the checkpoint was written for another scene (first difference: materials.glass.density: 2500.0 in the "
            "checkpoint, 2600.0 in the scene file)") in refused.stderr
    assert not (tmp_path / "two/results_from_step100.h5").exists()


def test_without_id_sorted_rows_several_ranks_agree_to_round_off(tmp_path):
    """With the default list order (touching pairs first: memory order decides the force sums'
    order) 2 ranks and one differ by round-off, which the pile's collisions amplify (~100x per 300
    steps once they start): not bitwise - what rows_by_id is for - and still far below a physical
    difference at step 7000 (4e-8 m; a missing contact history: 1e-4 m in 600 steps)."""
    import numpy as np

    import warpdem as wd

    (tmp_path / "pile.toml").write_text(PILE.replace("steps = 8000", "steps = 7000"))
    _warpdem(tmp_path, 1, "--out", "one", tuning="")
    _warpdem(tmp_path, 2, "--out", "two", tuning="")
    one, two = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "two/results.h5")
    difference = np.abs(two["position"] - one["position"]).max()
    print(f"max |dx| {difference:.3e} m")
    assert 0 < difference < 1e-3 * 0.0008, difference


def test_fixed_posts_stay_put_on_several_ranks_as_on_one(tmp_path):
    """The pile falling onto nine posts of a fixed material: on 2 ranks (posts on both sides of
    the cut, grains migrating over them) bitwise the one-rank run, the posts where they began."""
    import numpy as np

    import warpdem as wd

    posts = [[x, y, 0.002] for x in (0.002, 0.006, 0.010) for y in (0.002, 0.006, 0.010)]
    scene = (PILE.replace("steps = 8000", "steps = 6000")
             .replace("lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.03]", "lo = [0.0, 0.0, 0.0045], hi = [0.012, 0.012, 0.0345]")
             .replace("[[spheres]]", "[materials.post]\ndensity = 2500.0\nyoung = 5.0e7\npoisson = 0.25\nfixed = true\n\n"
                      f"[[spheres]]\nmaterial = \"post\"\npositions = {posts}\nradius = 0.001\n\n[[spheres]]", 1))
    (tmp_path / "pile.toml").write_text(scene)
    _warpdem(tmp_path, 1, "--out", "one")
    _warpdem(tmp_path, 2, "--out", "two")
    one, two = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "two/results.h5")
    assert one["fixed"].sum() == 9 and np.array_equal(two["fixed"], one["fixed"])
    for name in STATE:
        np.testing.assert_array_equal(two[name], one[name], err_msg=name)
    held = one["fixed"].astype(bool)
    np.testing.assert_array_equal(two["position"][-1][held], np.array(posts))
    assert np.abs(two["velocity"][-1][held]).max() == 0.0
    assert one["coordination_number"][-1] > 0.1  # landed: contacts (on the posts and the floor)


def test_how_the_distributed_runner_cuts():
    from warpdem.parallel.run import launched_on_several_ranks, parse_grid

    assert parse_grid("2x1x2", 4) == (2, 1, 2) and parse_grid(None, 4) is None
    with pytest.raises(ValueError, match="3 boxes for 4 MPI ranks"):
        parse_grid("3x1x1", 4)
    with pytest.raises(ValueError, match="KXxKYxKZ"):
        parse_grid("2x2", 4)
    assert launched_on_several_ranks() in (False, True)  # (depends on how pytest was started)


def test_ranks_of_a_host_spread_over_its_gpus():
    from warpdem.parallel.run import rank_device

    assert [rank_device("cuda", r, 4) for r in range(6)] == ["cuda:0", "cuda:1", "cuda:2", "cuda:3", "cuda:0", "cuda:1"]
    assert rank_device("cuda:1", 3, 4) == "cuda:1" and rank_device("cpu", 2, 0) == "cpu"
    with pytest.raises(ValueError, match="no CUDA device"):
        rank_device("cuda", 0, 0)


def test_a_signal_stops_every_rank_with_a_checkpoint_that_resumes_bitwise(tmp_path):
    """SIGINT to mpiexec (which forwards it to the ranks): all ranks stop at the same step, write
    the checkpoint and the merged results, exit 130; resumed on 3 ranks the run ends bitwise where
    the one-rank run does."""
    import numpy as np

    import warpdem as wd

    (tmp_path / "pile.toml").write_text(PILE)
    _warpdem(tmp_path, 1, "--out", "one")
    out, err = _interrupted(tmp_path, "two", snapshots=2)
    assert "interrupted: SIGINT at step" in err and "checkpoint written to two/checkpoint.h5" in err
    stopped = wd.read_results(tmp_path / "two/results.h5")
    one = wd.read_results(tmp_path / "one/results.h5")
    step = int(stopped["step"][-1])
    assert 0 < step < 8000
    out = _warpdem(tmp_path, 3, "--out", "two", "--resume", "two/checkpoint.h5")
    assert f"resumed from two/checkpoint.h5 at step {step}" in out
    resumed = wd.read_results(tmp_path / f"two/results_from_step{step}.h5")
    for name in STATE:
        np.testing.assert_array_equal(resumed[name][-1], one[name][-1], err_msg=name)


def _interrupted(tmp_path, out: str, snapshots: int) -> tuple:
    """Run pile.toml on 2 ranks (rows by id) into ``out``, send SIGINT to mpiexec once every part
    has ``snapshots`` snapshots; asserts exit code 130 and returns (stdout, stderr)."""
    import os
    import signal
    import time

    env = {**os.environ, "WARPDEM_STEP_TUNING": "rows_by_id=1"}
    run = subprocess.Popen([_mpiexec(), "-n", "2", sys.executable, "-m", "warpdem", "run", "pile.toml", "--out",
                            out, "--no-progress"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and run.poll() is None and _snapshots_written(tmp_path / out) < snapshots:
        time.sleep(0.2)
    run.send_signal(signal.SIGINT)
    stdout, stderr = run.communicate(timeout=300)
    assert run.returncode == 130, stdout[-2000:] + stderr[-2000:]
    return stdout, stderr


def _snapshots_written(folder) -> int:
    """The fewest snapshots any results part in ``folder`` holds so far (0 if none is there)."""
    import h5py

    counts = []
    for rank in (0, 1):
        try:
            with h5py.File(folder / f"results.rank{rank}.h5", "r", libver="latest", swmr=True) as f:
                counts.append(f["snapshots/step"].shape[0])
        except (OSError, KeyError):
            return 0
    return min(counts)


def test_the_parts_of_a_killed_run_merge(tmp_path):
    """SIGKILL to the ranks of a run: no merge, no final checkpoint; `warpdem merge` then writes
    the snapshots every part completed, equal to the one-rank run's at the same steps."""
    import os
    import signal
    import time

    import numpy as np

    import warpdem as wd

    (tmp_path / "pile.toml").write_text(PILE)
    _warpdem(tmp_path, 1, "--out", "one")
    env = {**os.environ, "WARPDEM_STEP_TUNING": "rows_by_id=1"}
    run = subprocess.Popen([_mpiexec(), "-n", "2", sys.executable, "-m", "warpdem", "run", "pile.toml", "--out",
                            "two", "--no-progress"], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and run.poll() is None and _snapshots_written(tmp_path / "two") < 3:
        time.sleep(0.2)
    os.killpg(run.pid, signal.SIGKILL)  # mpiexec and both ranks at once
    run.wait(timeout=60)
    assert not (tmp_path / "two/results.h5").exists()
    merged = subprocess.run([sys.executable, "-m", "warpdem", "merge", "two/results.parts.json"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)
    assert merged.returncode == 0, merged.stderr
    killed, one = wd.read_results(tmp_path / "two/results.h5"), wd.read_results(tmp_path / "one/results.h5")
    k = len(killed["step"])
    assert 2 <= k < len(one["step"])
    np.testing.assert_array_equal(killed["step"], one["step"][:k])
    np.testing.assert_array_equal(killed["position"], one["position"][:k])


def test_contacts_and_paraview_files_of_a_run_on_several_ranks(tmp_path):
    """`[output] contacts` and `vtu` under mpirun: every contact once in the merged file, the
    one-rank run's contacts bitwise (rows sorted by id; ordered by (i, j, wall, mesh) in both),
    the same ParaView files as one rank's; `warpdem export` of the parts' index merges them."""
    import numpy as np

    import warpdem as wd

    scene = PILE.replace("interval = 0.002",
                         "interval = 0.004\ncontacts = true\nvtu = \"vtu\"")
    (tmp_path / "pile.toml").write_text(scene)
    _warpdem(tmp_path, 1, "--out", "one")
    _warpdem(tmp_path, 2, "--out", "two")
    one, two = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "two/results.h5")
    assert len(one["contacts"]) == len(two["contacts"]) >= 3
    assert len(two["contacts"][-1]["i"]) > 100  # the pile has landed: contacts across the cut too
    for a, b in zip(one["contacts"], two["contacts"]):
        order = np.lexsort((a["mesh"], a["wall"], a["j"], a["i"]))
        for name in b:
            np.testing.assert_array_equal(b[name], a[name][order], err_msg=name)
    vtu_one, vtu_two = sorted(p.name for p in (tmp_path / "one/vtu").iterdir()), \
        sorted(p.name for p in (tmp_path / "two/vtu").iterdir())
    assert vtu_one == vtu_two and "contacts.pvd" in vtu_two and "particles.pvd" in vtu_two
    exported = subprocess.run([sys.executable, "-m", "warpdem", "export", "two/results.parts.json", "--vtu",
                               "again"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert exported.returncode == 0, exported.stderr
    assert "merged the parts" in exported.stdout and (tmp_path / "again/particles.pvd").exists()


GRAINS = """# superquadrics (blocky) and spheres falling into a box (the MPI command-line tests)
gravity = [0.0, 0.0, -9.81]
precision = "float64"

[materials.sand]
density = 2600.0
young = 5.0e7
poisson = 0.25
friction = 0.5
restitution = 0.5

[[spheres]]
material = "sand"
lattice = { lo = [0.0, 0.0, 0.0], hi = [0.012, 0.012, 0.0026], spacing = 0.0026, jitter = 0.0002 }
radius = 0.0009
seed = 1

[[superquadrics]]
material = "sand"
lattice = { lo = [0.0, 0.0, 0.004], hi = [0.012, 0.012, 0.013], spacing = 0.003 }
half_axes = [0.0013, 0.001, 0.0008]
exponents = [0.6, 0.8]
random_orientations = true
seed = 2

[[boxes]]
lo = [-0.0015, -0.0015, -0.0015]
hi = [0.0135, 0.0135, 0.03]
material = "sand"

[run]
steps = 8000
dt = 6.0e-6          # s: ~0.2 of the Rayleigh time, the step the step counts here were chosen for

[output]
interval = 0.01
"""


def test_superquadrics_under_mpirun_equal_one_rank_and_restart_on_other_ranks(tmp_path):
    """A pile of superquadrics and spheres (`[[superquadrics]]` in the scene file): 2 ranks write
    one rank's results bitwise at every snapshot (orientations and kinetic energy included, rows
    sorted by id); a 2-rank run stopped by SIGINT (its checkpoint taken where the lists were just
    rebuilt) and resumed on 3 ranks ends bitwise where one rank does."""
    import numpy as np

    import warpdem as wd

    (tmp_path / "pile.toml").write_text(GRAINS)
    _warpdem(tmp_path, 1, "--out", "one")
    _warpdem(tmp_path, 2, "--out", "two")
    one, two = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "two/results.h5")
    assert len(one["time"]) == len(two["time"]) >= 4 and one["coordination_number"][-1] > 0.3
    assert not np.allclose(one["orientation"][-1], one["orientation"][0])  # they turned
    for name in (*STATE, "orientation", "kinetic_energy", "coordination_number"):
        np.testing.assert_array_equal(two[name], one[name], err_msg=name)

    _interrupted(tmp_path, "stop", snapshots=2)
    step = int(wd.read_results(tmp_path / "stop/results.h5")["step"][-1])
    assert 0 < step < 8000
    out = _warpdem(tmp_path, 3, "--out", "stop", "--resume", "stop/checkpoint.h5")
    assert f"resumed from stop/checkpoint.h5 at step {step}" in out
    resumed = wd.read_results(tmp_path / f"stop/results_from_step{step}.h5")
    for name in (*STATE, "orientation"):
        np.testing.assert_array_equal(resumed[name][-1], one[name][-1], err_msg=name)


SEEPAGE = """# spheres settling through upward seepage in a laterally periodic column (the MPI fluid test)
gravity = [0.0, 0.0, -9.81]
precision = "float64"

[materials.sand]
density = 2650.0
young = 1.0e7
poisson = 0.3
friction = 0.5
restitution = 0.2

[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.006, 0.006, 0.024]
periodic = [true, true, false]

[[planes]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "sand"

[[spheres]]
material = "sand"
lattice = { lo = [0.0005, 0.0005, 0.002], hi = [0.0055, 0.0055, 0.018], spacing = 0.00125, jitter = 0.0001, count = 150 }
radius_range = [0.0003, 0.0006]
seed = 5

[fluid]
density = 1000.0
viscosity = 1.0e-3
cells = [3, 3, 12]
coupling_interval = 10

[fluid.boundaries]
"x-" = "periodic"
"x+" = "periodic"
"y-" = "periodic"
"y+" = "periodic"
"z-" = { kind = "velocity", value = 0.002 }
"z+" = "pressure"

[run]
steps = 4000
dt = 5.0e-6          # s: ~0.2 of the Rayleigh time, the step the step counts here were chosen for

[output]
interval = 0.004
"""


def test_a_smoothed_porosity_under_mpirun_equals_one_rank(tmp_path):
    """The porosity's diffusion smoothing ([fluid] smoothing_length) runs on the fluid every rank
    holds, after the deposits are summed: 2 ranks write one rank's results bitwise, the smoothed
    porosity included, and it is smoother than the raw one of the same scene."""
    import numpy as np

    import warpdem as wd

    text = SEEPAGE.replace("coupling_interval = 10", "coupling_interval = 10\nsmoothing_length = 0.003")
    text = text.replace("steps = 4000", "steps = 400").replace("interval = 0.004", "interval = 0.001")
    (tmp_path / "pile.toml").write_text(text)
    _warpdem(tmp_path, 1, "--out", "one")
    _warpdem(tmp_path, 2, "--out", "two", "--grid", "2x1x1")
    one, two = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "two/results.h5")
    for name in (*STATE, "fluid_porosity", "fluid_pressure", "fluid_velocity"):
        np.testing.assert_array_equal(two[name], one[name], err_msg=name)
    (tmp_path / "pile.toml").write_text(text.replace("smoothing_length = 0.003\n", ""))
    _warpdem(tmp_path, 1, "--out", "raw", "--duration", repr(float(one["time"][1])))
    raw = wd.read_results(tmp_path / "raw/results.h5")
    profile = lambda eps: eps.mean(axis=(0, 1))  # noqa: E731
    assert np.abs(np.diff(profile(one["fluid_porosity"][1]))).max() < \
        np.abs(np.diff(profile(raw["fluid_porosity"][1]))).max()


def test_a_coupled_scene_under_mpirun_equals_one_rank_and_restarts_on_other_ranks(tmp_path):
    """A pore fluid on several ranks (every rank holds the whole fluid, the deposits summed over
    the ranks): `mpiexec -n 2 warpdem run` of spheres settling through upward seepage writes one
    rank's results bitwise at every snapshot, the fluid's porosity, pressure and velocity fields
    included; a 2-rank run stopped half way (its checkpoint holds the fluid and the force it held
    on each particle) and resumed on 3 ranks ends bitwise where one rank does."""
    import numpy as np

    import warpdem as wd

    (tmp_path / "pile.toml").write_text(SEEPAGE)
    _warpdem(tmp_path, 1, "--out", "one")
    out = _warpdem(tmp_path, 2, "--out", "two", "--grid", "2x1x1")
    assert "fluid" in out and "steps of" in out  # the fluid's summary
    one, two = wd.read_results(tmp_path / "one/results.h5"), wd.read_results(tmp_path / "two/results.h5")
    assert len(one["time"]) == len(two["time"]) >= 5
    assert np.abs(one["fluid_pressure"][-1]).max() > 1.0  # the seepage pushes [Pa]
    for name in (*STATE, "kinetic_energy", "fluid_porosity", "fluid_pressure", "fluid_velocity"):
        np.testing.assert_array_equal(two[name], one[name], err_msg=name)

    half = 2005 * float(one["attrs"]["dt"])  # between two fluid steps: the held force must carry over
    _warpdem(tmp_path, 2, "--out", "half", "--duration", repr(half), "--grid", "2x1x1")
    out = _warpdem(tmp_path, 3, "--out", "half", "--resume", "half/checkpoint.h5", "--grid", "3x1x1")
    assert "resumed from half/checkpoint.h5 at step 2005" in out
    resumed = wd.read_results(tmp_path / "half/results_from_step2005.h5")
    assert resumed["step"][-1] == 4000
    for name in (*STATE, "fluid_pressure"):
        np.testing.assert_array_equal(resumed[name][-1], one[name][-1], err_msg=name)
