"""Monitors: non-finite values stop the run naming step and particle; large overlaps warn."""

import warnings

import numpy as np
import pytest
from helpers import legacy_dt, periodic_gas

import warpdem as wd


def test_non_finite_value_raises_with_step_particle_and_keeps_last_good_state(tmp_path):
    sim = wd.Simulation(periodic_gas(), device="cpu")
    sim.step(10)
    # corrupt particle 42 on the device, as an unstable scene would
    s = sim.solver.state
    slot = int(np.flatnonzero(s.particle_id.numpy() == 42)[0])
    v = s.velocity.numpy()
    v[slot] = (np.nan, 0.0, 0.0)
    s.velocity.assign(v)
    good = sim.positions()
    writer = wd.HDF5Writer(tmp_path / "r.h5")
    with pytest.raises(wd.SimulationError, match=r"non-finite .* at step 11 .* particle 42\. Usual causes: a time step"):
        sim.run(steps=100, output=writer, output_interval=sim.dt * 5)
    writer.close()
    assert sim.step_count == 10  # the failing step is not counted
    assert np.array_equal(np.isfinite(sim.positions()), np.isfinite(good))
    assert np.array_equal(sim.positions(), good)
    res = wd.read_results(tmp_path / "r.h5")
    assert list(res["step"]) == [10, 10]  # the start, and the last good state written on failure


def test_large_overlap_warns(tmp_path):
    def colliding_pair(**kw):
        scene = wd.Scene(gravity=(0, 0, 0))
        scene.add_material("soft", density=2500.0, young=1e6, poisson=0.25, friction=0.0, restitution=0.9)
        scene.add_spheres([[0, 0, 0], [0.0021, 0, 0]], 0.001, "soft", velocities=[[1, 0, 0], [-1, 0, 0]])
        return wd.Simulation(scene, device="cpu", dt=legacy_dt(scene, 0.1), **kw)

    sim = colliding_pair()  # the Hertz estimate of the peak overlap is 0.3 of the radius
    with pytest.warns(wd.NumericalSafetyWarning, match=r"max overlap .* of the radius exceeds 0.05; stiffen"):
        for _ in range(50):
            sim.step(1)
            sim.monitor()
    sim = colliding_pair()
    with warnings.catch_warnings():
        warnings.simplefilter("error", wd.NumericalSafetyWarning)  # a user can make it an error
        with pytest.raises(wd.NumericalSafetyWarning):
            for _ in range(50):
                sim.step(1)
                sim.monitor()
    sim = colliding_pair(overlap_action="error")  # or asks for an error directly
    with pytest.raises(wd.SimulationError, match="max overlap"):
        sim.run(duration=0.01, output_interval=sim.dt, output=wd.HDF5Writer(tmp_path / "o.h5"))


def test_monitor_reports_coordination_and_wall_force():
    """A resting column of 3 spheres on the floor: 2 contacts, wall force = total weight."""
    r, g = 0.005, 9.81
    scene = wd.Scene(gravity=(0, 0, -g), precision="float64")
    scene.add_material("s", density=2500.0, young=1e7, poisson=0.25, friction=0.3, restitution=0.2)
    scene.add_spheres([[0, 0, r], [0, 0, 3 * r], [0, 0, 5 * r]], r, "s")
    scene.add_plane((0, 0, 0), (0, 0, 1), "s")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.2)
    mon = sim.monitor()
    weight = sim.masses().sum() * g
    assert mon.contact_count == 2 and mon.coordination_number == pytest.approx(4 / 3)
    assert mon.wall_forces[0] == pytest.approx([0, 0, -weight], rel=1e-6, abs=1e-12)
    assert mon.kinetic_energy < 1e-12
