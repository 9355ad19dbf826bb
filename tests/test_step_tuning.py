"""The step kernel's tuning options (warpdem/step_tuning.py) change its speed, never its results."""

import numpy as np
import pytest
from helpers import legacy_dt, periodic_gas

import warpdem as wd
from warpdem.simulation import RankPart
from warpdem.engine.tuning import ENVIRONMENT_VARIABLE, StepTuning
from warpdem.scene.packing import lattice_positions

PLAIN = "packed_gather=0,packed_motion=0,hoist_material=0,lean_launch=0"
ALL = "packed_gather=1,packed_motion=1,hoist_material=1,lean_launch=1"


def _walled_pile(materials: int):
    """Spheres falling into a box with friction (rebuilds, wall and pair springs); ``materials``
    particle materials (one: the hoisted pair parameters; two: per-contact lookups)."""
    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float32")
    for name, young in (("a", 5e7), ("b", 2e7)):
        scene.add_material(name, density=2500.0, young=young, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_material("wall", young=2e11, poisson=0.3, friction=0.4, restitution=0.6)
    r = 1e-3
    pos = lattice_positions((0, 0, 0), (0.012, 0.012, 0.03), 2.2 * r, jitter=0.2 * r, seed=4)
    v = np.random.default_rng(5).normal(0.0, 0.3, pos.shape) - [0.0, 0.0, 0.5]
    half = len(pos) // 2
    scene.add_spheres(pos[:half], r, "a", velocities=v[:half])
    scene.add_spheres(pos[half:], 0.8 * r, "a" if materials == 1 else "b", velocities=v[half:])
    scene.add_box((-r, -r, -r), (0.013, 0.013, 0.04), "wall")
    return scene


def _run(scene, steps, tuning, monkeypatch):
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, tuning)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene), safety_warnings=False)
    sim.step(steps)
    return sim


@pytest.mark.parametrize("scene", ["pile, one material", "pile, two materials", "periodic gas"])
def test_tuned_step_is_bitwise_the_plain_step(scene, monkeypatch):
    make = {"pile, one material": lambda: _walled_pile(1), "pile, two materials": lambda: _walled_pile(2),
            "periodic gas": lambda: periodic_gas(precision="float32", friction=0.5, restitution=0.5, speed=0.5)}[scene]
    plain = _run(make(), 3000, PLAIN, monkeypatch)
    assert not plain.solver.tuning.packed_gather
    tunings = ["", ALL] if scene.startswith("pile") else [""]  # the default, every option
    for tuning in tunings:
        tuned = _run(make(), 3000, tuning, monkeypatch)
        assert tuned.solver.tuning == StepTuning.parse(tuning)
        assert tuned.model.config.one_particle_material == (scene != "pile, two materials")
        assert tuned.solver.rebuild_count > 3 and len(tuned.contacts()["i"]) > 3
        for name in ("positions", "velocities", "angular_velocities"):
            assert np.array_equal(getattr(tuned, name)(), getattr(plain, name)()), (tuning, name)


def test_touching_pairs_first_changes_only_the_order_of_the_force_sums(monkeypatch):
    """Rows list the pairs touching at the rebuild first: right after one, a row's touching
    entries are exactly its first ones; the run agrees with the unsorted list to round-off."""
    kw = {"precision": "float64", "friction": 0.5, "restitution": 0.5, "speed": 0.5}
    sorted_run = _run(periodic_gas(**kw), 400, "", monkeypatch)
    unsorted_run = _run(periodic_gas(**kw), 400, "touching_first=0", monkeypatch)
    assert sorted_run.solver.tuning.touching_first and not unsorted_run.solver.tuning.touching_first
    assert sorted_run.solver.rebuild_count > 10
    assert np.abs(sorted_run.positions() - unsorted_run.positions()).max() < 1e-12 * 0.002
    assert np.abs(sorted_run.angular_velocities() - unsorted_run.angular_velocities()).max() < 1e-8
    pile = _run(_walled_pile(1), 3000, "", monkeypatch)
    solver = pile.solver
    solver.rebuild_now(pile.step_count)
    nl, state = solver.neighbors, solver.state
    x, r = state.position.numpy().astype(np.float64), state.radius.numpy().astype(np.float64)
    count, neighbor = nl.count.numpy(), nl.neighbor.numpy()
    rows_with_both = 0
    for i in range(len(count)):
        j = neighbor[: count[i], i]
        touching = np.linalg.norm(x[j] - x[i], axis=1) < r[j] + r[i]
        leading = int(touching.sum())
        assert touching[:leading].all() and not touching[leading:].any(), i
        rows_with_both += 0 < leading < count[i]
    assert rows_with_both > 100


def test_tuning_from_the_environment(monkeypatch):
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, "packed_gather=1, block_dim=128")
    t = StepTuning.from_environment()
    assert t.packed_gather and t.block_dim == 128 and t.hoist_material
    assert StepTuning.parse(t.describe()) == t
    with pytest.raises(ValueError, match="unknown option 'packd'"):
        StepTuning.parse("packd=1")
    with pytest.raises(ValueError, match="use 0 or 1"):
        StepTuning.parse("packed_gather=yes")


def _mixed_pile(order=None):
    """The walled pile of two sizes in float64, its particles added in ``order`` (default: as made)."""
    scene = _walled_pile(2)
    p = scene.particles
    order = np.arange(p.count) if order is None else order
    x, r, v, m = p.position[order], p.radius[order], p.velocity[order], p.material[order]
    out = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    for name, material in scene.materials.items():
        out.materials[name] = material
    names = scene.material_names()
    for k in range(len(order)):
        out.add_spheres(x[k:k + 1], r[k:k + 1], names[m[k]], velocities=v[k:k + 1])
    out.planes = scene.planes
    return out


def test_rows_by_id_make_the_force_sums_independent_of_the_particle_order(monkeypatch):
    """With rows sorted by particle id, the pile with its particles given in another order (the
    ids passed as global_ids, as one MPI rank's local Simulation does) and binned on another cell
    grid (a larger domain) follows the original bitwise; with the default rows the cells are
    visited in another order, a particle with three or more contacts sums them in another order,
    and the round-off grows through the collisions. After a rebuild every row is sorted by the
    partners' keys."""
    order = np.random.default_rng(8).permutation(_walled_pile(2).particles.count)
    results = {}
    for tuning in ("rows_by_id=1", ""):
        monkeypatch.setenv(ENVIRONMENT_VARIABLE, tuning)
        pile = _mixed_pile()
        original = wd.Simulation(pile, device="cpu", dt=legacy_dt(pile), safety_warnings=False)
        moved = _mixed_pile(order)
        moved.set_domain((-0.0173, -0.0091, -0.0127), (0.031, 0.029, 0.05))  # another cell grid
        shuffled = wd.Simulation(moved, device="cpu", dt=legacy_dt(pile), safety_warnings=False, part=RankPart(global_ids=order))
        original.step(4000)
        shuffled.step(4000)
        assert original.solver.rebuild_count > 3 and len(original.contacts()["i"]) > 50
        results[tuning] = max(np.abs(getattr(shuffled, name)() - getattr(original, name)()[order]).max()
                              for name in ("positions", "velocities", "angular_velocities"))
        if tuning:
            nl, state = shuffled.solver.neighbors, shuffled.solver.state
            key = order[state.particle_id.numpy()]  # the key of each particle in memory order
            count, neighbor = nl.count.numpy(), nl.neighbor.numpy()
            assert all((np.diff(key[neighbor[:count[i], i]]) > 0).all() for i in range(len(count)))
    assert results["rows_by_id=1"] == 0.0
    assert results[""] > 0.0
