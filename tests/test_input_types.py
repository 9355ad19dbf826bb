"""Hostile input (issue 24, first part): values of the wrong type are errors naming the field, not
coerced (a string is not a truth value, true is not 1 kg/m^3); run lengths are checked; the CLI
turns every error into one paragraph with a documented exit code (--debug: the traceback)."""

import math
import re

import pytest
from helpers import run_cli

import warpdem as wd
from warpdem.apps import cli
from warpdem.scene.toml import scene_from_dict

BASE = {"materials": {"glass": {"density": 2500.0, "young": 1e7, "poisson": 0.3}},
        "spheres": [{"material": "glass", "positions": [[0.0, 0.0, 0.0]], "radius": 1e-3}],
        "domain": {"lo": [-0.01, -0.01, -0.01], "hi": [0.01, 0.01, 0.01]}}


def with_(section, key, value):
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    if section == "glass":
        data["materials"] = {"glass": {**BASE["materials"]["glass"], key: value}}
    elif section is None:
        data[key] = value
    else:
        data[section] = {**data.get(section, {}), key: value}
    return data


@pytest.mark.parametrize("value, found", [(True, "not a true/false value"), ("heavy", "not a string"),
                                          ([2500.0], "not a list")])
def test_a_number_field_refuses_other_types(value, found):
    with pytest.raises(ValueError, match=rf"material 'glass' density = .*must be a number \[kg/m\^3\], {found}"):
        scene_from_dict(with_("glass", "density", value))


@pytest.mark.parametrize("section, key, value", [("domain", "periodic", "yes"), ("domain", "periodic", [1, 0, 0]),
                                                 (None, "clip_normal_force", "false"),
                                                 ("run", "allow_overlap", "false")])
def test_a_flag_refuses_strings_and_numbers(section, key, value):
    with pytest.raises(ValueError, match="must be (three )?true(/| or )false"):
        scene_from_dict(with_(section, key, value))


@pytest.mark.parametrize("key, value, message", [
    ("duration", -1.0, r"\[run\] duration = -1.0: must be a finite number > 0 \[s\]"),
    ("duration", math.nan, r"\[run\] duration = nan: must be a finite number > 0"),
    ("duration", "long", r"\[run\] duration = 'long': must be a number \[s\], not a string"),
    ("steps", -3, r"\[run\] steps = -3: must be a whole number > 0"),
    ("steps", 2.5, r"\[run\] steps = 2.5: must be a whole number > 0"),
    ("steps", True, r"\[run\] steps = True: must be a whole number > 0"),
    ("dt", 0.0, r"\[run\] dt = 0.0: must be a finite number > 0 \[s\]"),
])
def test_run_lengths_are_checked(key, value, message):
    with pytest.raises(ValueError, match=message):
        scene_from_dict(with_("run", key, value))


def test_valid_values_still_pass():
    scene = scene_from_dict(with_("run", "steps", 10))
    assert scene.run_settings["steps"] == 10 and scene.materials["glass"].density == 2500.0
    wd.Scene().set_domain((0, 0, 0), (1, 1, 1), periodic=(True, False, True))


@pytest.mark.parametrize("triangles, message", [
    ([[0, 1, 2.5]], r"triangles\[0\] = \[0.0, 1.0, 2.5\]: indices must be whole numbers"),
    ([[0, 1, True]], "true/false or text"), ([[0, 1, "2"]], "true/false or text"),
    ([[0, 1, 2, 3]], r"expected shape \(N, 3\)")])
def test_triangle_indices_are_whole_numbers_not_truncated(triangles, message):
    mesh = {"material": "glass", "vertices": [[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], "triangles": triangles}
    with pytest.raises(ValueError, match=message):
        scene_from_dict({**BASE, "meshes": [mesh]})
    scene = scene_from_dict({**BASE, "meshes": [{**mesh, "triangles": [[0, 1, 2.0]]}]})  # a whole float is an index
    assert sorted(scene.meshes[0].triangles[0].tolist()) == [0, 1, 2]  # (the winding may be reoriented)


def test_read_errors_name_the_file(tmp_path):
    """Scene text that is not UTF-8, a particle file that is missing or not numbers, a results
    file that is not HDF5 or not complete: each message names the file."""
    from warpdem.scene.toml import scene_from_toml

    (tmp_path / "binary.toml").write_bytes(bytes(range(200, 256)))
    with pytest.raises(ValueError, match=r"scene file '.*binary.toml': not UTF-8 text \(byte 0xc8 at position 0\)"):
        scene_from_toml(tmp_path / "binary.toml")
    block = '[materials.glass]\ndensity = 2500.0\nyoung = 1e7\npoisson = 0.3\n[[spheres]]\nmaterial = "glass"\n'
    (tmp_path / "csv.toml").write_text(block + 'radius = 1e-3\nfile = "grains.csv"\n')
    with pytest.raises(ValueError, match=r"scene file '.*csv.toml': \[\[spheres\]\] #1 file = 'grains.csv': cannot "
                                         r"read '.*grains.csv'"):
        scene_from_toml(tmp_path / "csv.toml")
    (tmp_path / "grains.csv").write_text("# x, y, z\n0.0, 0.0, zero\n")
    with pytest.raises(ValueError, match=r"'.*grains.csv' is not comma-separated numbers x, y, z\[, radius\]"):
        scene_from_toml(tmp_path / "csv.toml")
    (tmp_path / "fake.h5").write_text("not HDF5")
    with pytest.raises(OSError, match=r"results file '.*fake.h5': cannot be opened as HDF5"):
        wd.read_results(tmp_path / "fake.h5")
    import h5py

    with h5py.File(tmp_path / "empty.h5", "w") as f:
        f.attrs["format"] = "warpdem-results"
    with pytest.raises(ValueError, match=r"results file '.*empty.h5': incomplete or damaged"):
        wd.read_results(tmp_path / "empty.h5")
    out = _cli("export", "empty.h5", "--vtu", "v", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "empty.h5" in out.stderr and "Traceback" not in out.stderr


def _cli(*args, cwd):
    return run_cli(*args, cwd=cwd)


def test_cli_exit_codes(tmp_path, monkeypatch):
    (tmp_path / "long.toml").write_text('[run]\nduration = "long"\n')
    out = _cli("run", "long.toml", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "Traceback" not in out.stderr
    assert "[run] duration = 'long': must be a number [s], not a string" in out.stderr
    debug = _cli("--debug", "run", "long.toml", cwd=tmp_path)
    assert debug.returncode == 1 and "Traceback" in debug.stderr
    (tmp_path / "ok.toml").write_text("[run]\nsteps = 10\n")
    out = _cli("run", "ok.toml", "--duration", "-1", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "--duration = -1.0: must be a finite number > 0 [s]" in out.stderr

    def fails(kind):
        def command(args):
            raise kind("on purpose")
        return command

    monkeypatch.setattr(cli, "cmd_info", fails(wd.SimulationError))
    assert cli.main(["info"]) == cli.EXIT_RUN
    monkeypatch.setattr(cli, "cmd_info", fails(KeyError))
    assert cli.main(["info"]) == cli.EXIT_INTERNAL


PILE = """[materials.glass]
density = 2500.0
young = 1.0e7
poisson = 0.3

[[spheres]]
material = "glass"
positions = [[0.0, 0.0, 0.002], [0.0025, 0.0, 0.002]]
radius = 0.001

[[planes]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "glass"

[run]
steps = 200
"""


def test_resume_refuses_another_scenes_checkpoint(tmp_path):
    (tmp_path / "a.toml").write_text(PILE)
    (tmp_path / "b.toml").write_text(PILE.replace("radius = 0.001", "radius = 0.0009").replace("steps = 200", "steps = 400"))
    first = _cli("run", "a.toml", "--device", "cpu", "--out", "a", "--no-progress", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    (tmp_path / "a.toml").write_text(PILE.replace("steps = 200", "steps = 400"))  # [run] may change
    again = _cli("run", "a.toml", "--device", "cpu", "--out", "a2", "--no-progress", "--resume", "a/checkpoint.h5",
                 cwd=tmp_path)
    assert again.returncode == 0 and "resumed from a/checkpoint.h5 at step 200" in again.stdout, again.stderr
    other = _cli("run", "b.toml", "--device", "cpu", "--out", "b", "--no-progress", "--resume", "a/checkpoint.h5",
                 cwd=tmp_path)
    assert other.returncode == cli.EXIT_INPUT and "written for another scene" in other.stderr
    assert "spheres" in other.stderr or "radius" in other.stderr  # names where it differs
    forced = _cli("run", "b.toml", "--device", "cpu", "--out", "b", "--no-progress", "--resume", "a/checkpoint.h5",
                  "--scene-from-checkpoint", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    res = wd.read_results(tmp_path / "b" / "results_from_step200.h5")
    assert res["attrs"]["scene"].startswith("# the scene of checkpoint a/checkpoint.h5")
    assert res["radius"][0] == 0.001  # the checkpoint's particles, as the provenance says


def test_a_damaged_checkpoint_is_a_checkpoint_error_and_stale_temp_files_go(tmp_path):
    import os

    import h5py

    from warpdem.io.checkpoint import CheckpointError
    from warpdem.scene.toml import scene_from_text

    sim = wd.Simulation(scene_from_text(PILE), device="cpu")
    sim.run(steps=10)
    stale = tmp_path / ".ck.h5.tmp999999999"
    stale.write_text("left by a killed writer")
    sim.save_checkpoint(tmp_path / "ck.h5")
    assert not stale.exists()
    with h5py.File(tmp_path / "ck.h5", "a") as f:
        del f.attrs["sha256"]  # as if a bit flip had renamed the attribute
    with pytest.raises(CheckpointError, match="cannot be read .*KeyError"):
        wd.Simulation.from_checkpoint(tmp_path / "ck.h5")
    os.remove(tmp_path / "ck.h5")


def test_an_output_directory_that_does_not_exist_is_an_error_before_the_run(tmp_path):
    (tmp_path / "s.toml").write_text(PILE + '\n[output]\ncheckpoint = "nowhere/ck.h5"\n')
    out = _cli("run", "s.toml", "--device", "cpu", "--out", "o", "--no-progress", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "[output] checkpoint = 'nowhere/ck.h5'" in out.stderr
    assert "particle-steps/s" not in out.stdout  # refused before any step


def test_run_length_limits_and_dry_run(tmp_path, monkeypatch):
    (tmp_path / "long.toml").write_text(PILE.replace("steps = 200", "duration = 1.0e4"))
    out = _cli("run", "long.toml", "--device", "cpu", "--out", "o", "--no-progress", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "More than 1e+08 steps needs --yes" in out.stderr
    assert "on one CPU core" in out.stderr
    (tmp_path / "stiff.toml").write_text(PILE.replace("young = 1.0e7", "young = 1.0e300"))
    out = _cli("run", "stiff.toml", "--device", "cpu", "--out", "o", "--no-progress", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "Traceback" not in out.stderr, out.stderr
    (tmp_path / "empty.toml").write_text("[run]\nsteps = 10\n")
    out = _cli("run", "empty.toml", "--device", "cpu", "--out", "o", cwd=tmp_path)
    assert out.returncode == cli.EXIT_INPUT and "has no particles" in out.stderr
    (tmp_path / "ok.toml").write_text(PILE)
    dry = _cli("run", "ok.toml", "--device", "cpu", "--out", "dry", "--dry-run", cwd=tmp_path)
    assert dry.returncode == 0 and "dry run: 200 steps" in dry.stdout and "numerical safety" in dry.stdout
    # --yes carries through to the run itself (Simulation.run checks lengths too): a limit below
    # this run's 200 steps refuses it without --yes and runs it with
    from warpdem import budget

    monkeypatch.setattr(budget, "LONG_RUN_STEPS", 100)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", "ok.toml", "--device", "cpu", "--out", "short", "--no-progress"]) == cli.EXIT_INPUT
    assert cli.main(["run", "ok.toml", "--device", "cpu", "--out", "long", "--no-progress", "--yes"]) == 0
    assert not (tmp_path / "dry").exists()


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v)))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml_text(data: dict) -> str:
    """A small TOML writer for the fuzz test (tables, arrays of tables, plain values)."""
    lines = [f'"{k}" = {_toml_value(v)}' for k, v in data.items()
             if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f'\n["{k}"]')
            lines += [f'"{kk}" = {_toml_value(vv)}' for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines.append(f'\n[["{k}"]]')
                lines += [f'"{kk}" = {_toml_value(vv)}' for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def _leaves(tree, path=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(tree, list) and tree and all(isinstance(x, (dict, list)) for x in tree):
        for i, v in enumerate(tree):
            yield from _leaves(v, path + (i,))
    else:
        yield path


HOSTILE = ["x", True, False, -1, 0, 2.5, 1e300, -1e300, math.nan, math.inf, [], {}, [1.0], 10**30, ""]


def test_fuzzed_scene_files_give_an_error_or_a_dry_run_never_a_traceback(tmp_path, capsys):
    import copy
    import tomllib

    base = tomllib.loads(PILE + '\n[domain]\nlo = [-0.01, -0.01, -0.001]\nhi = [0.01, 0.01, 0.02]\n')
    assert _toml_text(base) and tomllib.loads(_toml_text(base)) == base
    leaves = list(_leaves(base))
    rng = __import__("random").Random(7)
    outcomes = {}
    for case in range(200):
        data = copy.deepcopy(base)
        path = rng.choice(leaves)
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        kind = rng.random()
        if kind < 0.1:
            del parent[path[-1]]
        elif kind < 0.2 and isinstance(parent, dict):
            parent["unknwn"] = 1.0
        else:
            parent[path[-1]] = rng.choice(HOSTILE)
        scene = tmp_path / f"case{case}.toml"
        scene.write_text(_toml_text(data))
        code = cli.main(["run", str(scene), "--dry-run", "--device", "cpu", "--out", str(tmp_path / "o"),
                         "--no-progress"])
        err = capsys.readouterr().err
        assert code in (0, cli.EXIT_INPUT), (path, parent.get(path[-1]) if isinstance(parent, dict) else None, err)
        if code:  # one line naming what is wrong: the key, or the block or table it is in
            assert err.startswith("warpdem: error: ") and "Traceback" not in err, err
            assert any(str(p) in err for p in path if isinstance(p, str)) or "#" in err, (path, err)
        outcomes[code] = outcomes.get(code, 0) + 1
    assert outcomes.get(cli.EXIT_INPUT, 0) >= 100  # most mutations are caught


def test_the_api_refuses_a_run_of_impossible_length():
    """Simulation.run checks its length as the CLI does: steps are whole numbers > 0, and a
    duration of more than LONG_RUN_STEPS steps (a duration in the wrong unit) needs allow_long."""
    from warpdem.budget import LONG_RUN_STEPS

    sim = wd.Simulation(scene_from_dict(BASE), device="cpu")
    for steps in (-3, 2.5, True):
        with pytest.raises(ValueError, match=r"run steps = .*: must be a whole number > 0"):
            sim.run(steps=steps)
    with pytest.raises(ValueError, match=r"the run is .* steps .* More than " + re.escape(f"{LONG_RUN_STEPS:.0e}")
                                         + r" steps needs allow_long=True"):
        sim.run(duration=3600.0)
    assert sim.step_count == 0
