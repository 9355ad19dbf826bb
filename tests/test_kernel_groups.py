"""Kernel arguments in named groups (engine/groups.py) and the one contact sweep
(engine/step_kernels.py): a report is the force the next step applies."""

import numpy as np
import pytest
import warp as wp

import warpdem as wd
from warpdem.engine import groups
from warpdem.walls.mesh import shapes as mesh_shapes


def test_launch_inputs_follow_the_kernels_argument_names():
    scene = wd.Scene(gravity=(0, 0, -9.81), precision="float64")
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5)
    scene.add_spheres([[0.0, 0.0, 0.002]], 0.001, "glass")
    sim = wd.Simulation(scene, device="cpu")
    kernel, named = sim.solver.step_kernel, sim.solver.step_groups(0)
    ordered = groups.by_name(kernel, dict(reversed(list(named.items()))))
    assert ordered == [named[arg.label] for arg in kernel.adj.args]
    assert len(ordered) == 13  # was 67 positional arrays and scalars
    del named["walls"]
    with pytest.raises(TypeError, match="walls"):
        groups.by_name(kernel, named)


def _pile(precision, superquadrics):
    scene = wd.Scene(gravity=(0, 0, -9.81), precision=precision, rolling="constant_torque")
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.5,
                       rolling_friction=0.1)
    positions = wd.packing.lattice_positions((0.0, 0.0, 0.0004), (0.008, 0.008, 0.008), 0.0023,
                                             jitter=1e-4, seed=3)
    if superquadrics:
        half = len(positions) // 2
        scene.add_spheres(positions[:half], 0.0009, "glass")
        scene.add_superquadrics(positions[half:], (0.001, 0.0008, 0.0006), (0.6, 0.8), "glass",
                                orientations=wd.packing.random_orientations(len(positions) - half, seed=4))
    else:
        scene.add_spheres(positions, wd.packing.uniform_radii(len(positions), 0.0008, 0.001, seed=4), "glass")
    scene.add_box((0.0, 0.0, 0.0), (0.008, 0.008, 0.02), "glass")
    vertices, triangles = mesh_shapes.rectangle((-0.001, -0.001, 0.0004), (0.005, 0.0, 0.0), (0.0, 0.01, 0.0),
                                                divisions=(2, 2))
    scene.add_mesh(vertices, "glass", triangles=triangles)  # half a floor above the box's
    return wd.Simulation(scene, device="cpu")


@pytest.mark.parametrize("precision, superquadrics", [("float64", False), ("float64", True)])
def test_reported_contact_forces_are_the_applied_ones(precision, superquadrics):
    """The report's per-particle force sum (host, float64) is the force the step then applies,
    read back from the velocity change m (v1 - v0) / dt - m g: pairs, walls and mesh contacts."""
    sim = _pile(precision, superquadrics)
    sim.step(int(0.03 / sim.dt))  # falling and settling: every kind of contact present
    c = sim.contacts()
    assert (c["wall"] >= 0).any() and (c["j"] >= 0).any() and (c["mesh"] >= 0).any()
    force, _ = sim.contact_forces(c)
    m, v0 = sim.masses(), sim.velocities()
    sim.step(1)
    applied = m[:, None] * (sim.velocities() - v0) / sim.dt - m[:, None] * np.array([0.0, 0.0, -9.81])
    scale = np.abs(force).max()
    assert scale > 0
    np.testing.assert_allclose(applied, force, rtol=0, atol=1e-9 * scale)
