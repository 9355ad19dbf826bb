"""CUDA checks (opt-in: ``python -m pytest -m gpu``): graphs, determinism, agreement with the CPU."""

import numpy as np
import pytest
import warp as wp
from helpers import periodic_gas

import warpdem as wd

pytestmark = pytest.mark.gpu


@pytest.fixture(scope="module")
def cuda():
    if not wp.get_cuda_device_count():
        pytest.skip("no CUDA device")
    return "cuda:0"


def _run(device, steps=600, **kw):
    scene_kw = {k: kw.pop(k) for k in list(kw) if k in ("precision",)}
    sim = wd.Simulation(periodic_gas(friction=0.5, restitution=0.5, speed=0.5, **scene_kw), device=device, **kw)
    sim.step(steps)
    return sim


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_cuda_runs_are_bitwise_reproducible(cuda, precision):
    a, b = _run(cuda, precision=precision), _run(cuda, precision=precision)
    assert a.solver.rebuild_count > 5
    assert np.array_equal(a.positions(), b.positions())
    assert np.array_equal(a.angular_velocities(), b.angular_velocities())


def test_graph_replay_equals_plain_launches(cuda):
    a, b = _run(cuda, graph=True), _run(cuda, graph=False)
    assert a.solver._graph is not None and b.solver._graph is None
    assert np.array_equal(a.positions(), b.positions())


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_cuda_tuned_step_is_bitwise_the_plain_step(cuda, precision, monkeypatch):
    """The vector loads and stores, the hoisted material, the lean launch, the block size and the
    register cap (step_tuning.py) change nothing on CUDA either."""
    from warpdem.engine.tuning import ENVIRONMENT_VARIABLE

    runs = {}
    for name, tuning in (("default", ""), ("all", "packed_gather=1,packed_motion=1,block_dim=64,max_registers=72"),
                         ("plain", "packed_gather=0,packed_motion=0,hoist_material=0,lean_launch=0,block_dim=256,"
                                   "max_registers=0")):
        monkeypatch.setenv(ENVIRONMENT_VARIABLE, tuning)
        runs[name] = _run(cuda, precision=precision)
    assert runs["default"].solver.rebuild_count > 5
    for name in ("all", "plain"):
        assert np.array_equal(runs[name].positions(), runs["default"].positions()), name
        assert np.array_equal(runs[name].angular_velocities(), runs["default"].angular_velocities()), name


def test_overflow_inside_a_graph_block_regrows(cuda):
    a, b = _run(cuda, neighbor_capacity=1), _run(cuda, neighbor_capacity=64)
    assert np.array_equal(a.positions(), b.positions())


def _needs_cpu_compiler():
    if getattr(wp._src.context.runtime, "llvm", None) is None:  # a Warp build without its CPU compiler
        pytest.skip("this Warp installation cannot compile CPU kernels")


def test_cuda_agrees_with_cpu_in_float64(cuda):
    """Same kernels; only the compilers' floating-point contraction differs: round-off only."""
    _needs_cpu_compiler()
    a, b = _run(cuda, steps=300, precision="float64"), _run("cpu", steps=300, precision="float64")
    assert np.abs(a.positions() - b.positions()).max() < 1e-12
    assert np.abs(a.velocities() - b.velocities()).max() < 1e-8


def test_cuda_non_finite_value_raises(cuda):
    sim = _run(cuda, steps=64)
    v = sim.solver.state.velocity.numpy()
    v[3] = np.inf
    sim.solver.state.velocity.assign(v)
    with pytest.raises(wd.SimulationError, match="at step 65"):
        sim.step(128)
    assert sim.step_count == 64 and np.isfinite(sim.positions()).all()


def test_cuda_superquadric_runs_are_reproducible_and_match_the_cpu(cuda):
    """Superquadrics on CUDA: bitwise repeat runs, and float64 CUDA = CPU to round-off."""
    from test_superquadric_engine import _cluster

    def run(device, precision):
        sim = wd.Simulation(_cluster(precision=precision), device=device)
        sim.run(duration=0.05)
        return sim

    a, b = run(cuda, "float32"), run(cuda, "float32")
    assert np.array_equal(a.positions(), b.positions()) and np.array_equal(a.orientations(), b.orientations())
    assert a.monitor().nonconverged_contacts == 0
    if getattr(wp._src.context.runtime, "llvm", None) is None:
        pytest.skip("this Warp installation cannot compile CPU kernels")
    gpu, cpu = run(cuda, "float64"), run("cpu", "float64")
    assert np.abs(gpu.positions() - cpu.positions()).max() < 1e-9
    assert np.abs(gpu.orientations() - cpu.orientations()).max() < 1e-7
    assert gpu.monitor().nonconverged_contacts == 0


def test_cuda_specimen_servo_is_reproducible_and_matches_the_cpu(cuda):
    """The wall loads are summed with integer atomics, so two CUDA runs give the same bits
    though the threads add in any order; in float64 the CUDA run follows the CPU run."""
    from test_specimen_box import _loose_specimen

    def run(device, precision, steps=3000):
        sim = wd.Simulation(_loose_specimen(precision=precision)[0], device=device)
        sim.specimen.control(stress={"x": 5e4, "y": 5e4, "z": 5e4})
        sim.run(steps=steps)
        return sim

    # the steps test_specimen_box's CPU servo takes to 50 kPa at the default step and wall speed
    a, b = run(cuda, "float32", 12000), run(cuda, "float32", 12000)
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.specimen.wall_positions(), b.specimen.wall_positions())
    np.testing.assert_allclose(a.specimen.stress(), 5e4, rtol=0.05)
    _needs_cpu_compiler()
    g, c = run(cuda, "float64"), run("cpu", "float64")
    np.testing.assert_allclose(g.specimen.wall_positions(), c.specimen.wall_positions(), rtol=0, atol=1e-9)


def test_cuda_periodic_cell_servo_is_reproducible_and_matches_the_cpu(cuda):
    """A deformable cell's loads are converted particle by particle and summed with integer
    atomics: two CUDA runs give the same bits, cell lengths included; in float64 the CUDA run
    follows the CPU run."""
    from test_periodic_cell import _cloud

    def run(device, precision):
        sim = wd.Simulation(_cloud(precision=precision), device=device)
        sim.specimen.control(stress={"x": 5e4, "y": 5e4, "z": 5e4})
        sim.run(steps=1500)
        return sim

    a, b = run(cuda, "float32"), run(cuda, "float32")
    np.testing.assert_array_equal(a.positions(), b.positions())
    np.testing.assert_array_equal(a.specimen.spans(), b.specimen.spans())
    assert a.specimen.volumetric_strain() > 0.01  # the servo compressed the cell
    _needs_cpu_compiler()
    g, c = run(cuda, "float64"), run("cpu", "float64")
    np.testing.assert_allclose(g.specimen.spans(), c.specimen.spans(), rtol=0, atol=1e-9)  # as the box walls


def test_cuda_coupled_run_is_reproducible_and_matches_the_cpu(cuda):
    # the settling cloud of test_coupling_io on the GPU (Warp and JAX sharing device memory):
    # two CUDA runs are bitwise equal, and the CPU run agrees to round-off (float64 everywhere)
    jax = pytest.importorskip("jax")
    jax.config.update("jax_enable_x64", True)
    from test_coupling_io import cloud_scene

    def run(device):
        sim = wd.Simulation(cloud_scene(), device=device)
        sim.step(300)
        return sim.positions(), sim.fluid.fields()["pressure"], sim.fluid.drag_totals()

    a, b = run(cuda), run(cuda)
    on_particles, on_fluid = a[2]
    assert np.abs(on_particles + on_fluid).max() < 1e-9 * np.abs(on_particles).max()
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    _needs_cpu_compiler()
    c = run("cpu")
    assert np.allclose(a[0], c[0], rtol=0, atol=1e-9)
    assert np.allclose(a[1], c[1], rtol=1e-6, atol=1e-9)


def test_cuda_mesh_walls_are_reproducible_and_match_the_plane(cuda):
    """Mesh walls on CUDA (BVH queries inside the captured rebuild, moving-mesh trigger): a turning,
    rising mesh under a pile reproduces bitwise; a flat mesh floor equals the plane there too."""
    from test_mesh_walls import _floor_mesh, _rolling_spheres, _scene, turning_mesh_pile

    a, b = (wd.Simulation(turning_mesh_pile(), device=cuda) for _ in range(2))
    a.step(4000)
    b.step(4000)
    assert (a.contacts()["mesh"] == 0).sum() >= 5 and a.solver.rebuild_count > 3
    assert np.array_equal(a.positions(), b.positions()) and np.array_equal(a.mesh_loads()[0], b.mesh_loads()[0])
    on_plane = _rolling_spheres(_scene())
    on_plane.add_plane((0, 0, 0), (0, 0, 1), "glass")
    on_mesh = _rolling_spheres(_scene())
    _floor_mesh(on_mesh)
    plane, mesh = (wd.Simulation(s, device=cuda, dt=5e-5, allow_overlap=True) for s in (on_plane, on_mesh))
    plane.step(8000)
    mesh.step(8000)
    np.testing.assert_allclose(mesh.positions(), plane.positions(), rtol=0, atol=1e-9)


def test_cuda_superquadrics_on_a_mesh_match_the_plane(cuda):
    """Superquadric-triangle contacts on CUDA: grains tumbling onto a flat mesh move as on the plane."""
    from test_superquadric_mesh import _scene, _tumbling_grains

    from warpdem.walls.mesh.shapes import rectangle

    on_plane = _tumbling_grains(_scene())
    on_plane.add_plane((0, 0, 0), (0, 0, 1), "sand")
    on_mesh = _tumbling_grains(_scene())
    v, t = rectangle((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (9, 7))
    on_mesh.add_mesh(v, "sand", triangles=t)
    plane, mesh = (wd.Simulation(s, device=cuda, dt=2e-5) for s in (on_plane, on_mesh))
    plane.step(10000)
    mesh.step(10000)
    np.testing.assert_allclose(mesh.positions(), plane.positions(), rtol=0, atol=1e-9)
