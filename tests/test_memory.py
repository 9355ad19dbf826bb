"""Memory before allocation (issue 24): the per-particle estimate is what a Simulation allocates,
re-measured here by summing its arrays; a scene beyond the free memory is refused with its
numbers before anything is allocated (not killed by the operating system minutes later)."""

import subprocess
import sys

import numpy as np
import pytest
import warp as wp
from helpers import periodic_gas

import warpdem as wd
from warpdem import budget as memory

pytestmark = pytest.mark.filterwarnings("ignore::warpdem.NumericalSafetyWarning")  # (the gas collides fast)


def allocated_bytes(obj, seen=None) -> int:
    """The bytes of every Warp array reachable from ``obj`` through warpdem objects, lists, dicts."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, wp.array):
        return obj.size * wp.types.type_size_in_bytes(obj.dtype)
    if isinstance(obj, (list, tuple)):
        return sum(allocated_bytes(o, seen) for o in obj)
    if isinstance(obj, dict):
        return sum(allocated_bytes(o, seen) for o in obj.values())
    if hasattr(obj, "__dict__") and type(obj).__module__.startswith("warpdem"):
        return sum(allocated_bytes(o, seen) for o in vars(obj).values())
    return 0


@pytest.mark.parametrize("precision", ["float32", "float64"])
@pytest.mark.parametrize("walls, capacity", [(False, 16), (False, 32), (True, 16)])
def test_the_estimate_is_what_a_simulation_allocates(precision, walls, capacity):
    scene = periodic_gas(count_per_axis=10, length=0.06)
    scene.precision = precision
    if walls:
        scene.set_domain((0, 0, 0), (0.06,) * 3, periodic=(False, False, False))
        scene.add_box((0, 0, 0), (0.06,) * 3, next(iter(scene.materials)))
    sim = wd.Simulation(scene, device="cpu", neighbor_capacity=capacity)
    measured = allocated_bytes(sim)
    assert sim.memory_estimate == memory.simulation_bytes(1000, precision, capacity, 6 if walls else 0)
    assert sim.memory_estimate == pytest.approx(measured, rel=0.1)


def test_a_simulation_beyond_the_free_memory_is_refused_before_allocating(monkeypatch):
    scene = periodic_gas(count_per_axis=10, length=0.06)
    monkeypatch.setattr(memory, "available_host_bytes", lambda: 2**20)
    with pytest.raises(ValueError, match=r"a simulation of 1000 particles \(float64, 16 neighbours a particle\) needs "
                                         r"at least 1.89 MiB of memory; device cpu has 1 MiB free: use fewer"):
        wd.Simulation(scene, device="cpu")


def test_a_lattice_of_billions_of_sites_is_refused_at_once(tmp_path):
    """The issue's case (a spacing that implies ~1e9 particles was OOM-killed after ~55 s), at 8e9
    sites so that no machine fits it: refused in about a second, exit code 2, the numbers named."""
    with pytest.raises(ValueError, match=r"\(8e\+09 sites\) needs at least 715 GiB of memory; this machine has .* "
                                         r"free: use a larger spacing"):
        wd.packing.lattice_positions((0, 0, 0), (1, 1, 1), 5e-4)
    (tmp_path / "big.toml").write_text(
        '[materials.sand]\ndensity = 2650.0\nyoung = 1e8\npoisson = 0.3\n[[spheres]]\nmaterial = "sand"\n'
        'radius = 1e-5\nlattice = {lo = [0, 0, 0], hi = [1, 1, 1], spacing = 5e-4}\n[run]\nduration = 1.0\n')
    out = subprocess.run([sys.executable, "-m", "warpdem", "run", "big.toml", "--dry-run", "--device", "cpu"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "needs at least" in out.stderr and "Traceback" not in out.stderr, out.stderr
    assert np.isfinite(memory.available_host_bytes() or 0.0)
