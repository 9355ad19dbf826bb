"""A bed's edges in the coupled model: a fixed lattice bed under upward seepage, with free fluid
above and below or resting on the inlet. The momentum identity (the fluid's force on the
particles over the cross-section is the pressure drop between the boundaries) for velocity and
pressure inlets; the whole-bed pressure drop against Ergun where the bed's ends lie on cell faces;
the read-outs (per-particle force by part, face fluxes, boundary pressures)."""

import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)  # tests only: the library never sets it

import warpdem as wd  # noqa: E402

RHO, MU = 1000.0, 1.0e-3
D, SPACING, LAYERS, U = 0.95e-3, 1.0e-3, 16, 0.005  # a simple cubic lattice of 16 layers


def ergun(eps, superficial, length):
    """Ergun's pressure drop [Pa] over ``length`` of a bed of porosity ``eps`` at ``superficial``."""
    return (150 * MU * (1 - eps) ** 2 * superficial / (eps**3 * D**2)
            + 1.75 * RHO * (1 - eps) * superficial**2 / (eps**3 * D)) * length


def lattice_bed(cell, inlet, below, offset=0.0, two_way=True, smoothing=None):
    """A 4 x 4 x 16 lattice of fixed spheres whose bottom is ``below`` cells + ``offset`` [m] above
    the inlet, cells ``cell`` [m] tall, three clear cells above; laterally periodic. Returns the
    Simulation, the bed's porosity, its length [m] and width [m]."""
    width = 4 * SPACING
    z0 = below * cell + offset
    i, j, k = np.meshgrid(np.arange(4), np.arange(4), np.arange(LAYERS), indexing="ij")
    positions = np.stack([(i + 0.5) * SPACING, (j + 0.5) * SPACING, z0 + (k + 0.5) * SPACING], -1).reshape(-1, 3)
    length = LAYERS * SPACING
    cells_z = int(np.ceil((z0 + length) / cell - 1e-9)) + 3
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=2500.0, young=1e7, poisson=0.3, fixed=True)
    scene.set_domain((0, 0, 0), (width, width, cells_z * cell), periodic=(True, True, False))
    scene.add_spheres(positions, np.full(len(positions), D / 2), "glass")
    eps = 1 - len(positions) * np.pi / 6 * D**3 / (width * width * length)
    bottom = ({"kind": "velocity", "value": U} if inlet == "velocity"
              else {"kind": "pressure", "value": ergun(eps, U, length)})
    scene.add_fluid(density=RHO, viscosity=MU, lo=(0, 0, 0), hi=(width, width, cells_z * cell), cells=(2, 2, cells_z),
                    drag_law="ergun_wen_yu", coupling_interval=20, two_way=two_way, smoothing_length=smoothing,
                    boundaries={**{s: "periodic" for s in ("x-", "x+", "y-", "y+")}, "z-": bottom,
                                "z+": {"kind": "pressure", "value": 0.0}})
    return wd.Simulation(scene, device="cpu", safety_warnings=False), eps, length, width


def balance(sim, width):
    """(pressure drop between the z boundaries [Pa], the fluid's push on the particles over the
    area [Pa], the superficial velocity through the top [m/s])."""
    f = sim.fluid
    fields = f.fields()
    dp = fields["boundary_pressure_z-"].mean() - fields["boundary_pressure_z+"].mean()
    forces = f.particle_forces()
    push = (forces["drag"] + forces["pressure_gradient"])[:, 2].sum() / width**2
    return dp, push, float(fields["flux_z"][:, :, -1].mean())


@pytest.mark.parametrize("inlet, cell, below", [("velocity", 2e-3, 2), ("velocity", 4e-3, 0),
                                                ("pressure", 2e-3, 0), ("pressure", 4e-3, 2)])
def test_whole_bed_pressure_drop_is_ergun_when_the_bed_ends_on_cell_faces(inlet, cell, below):
    # before: the face between a bed cell and a clear one took their mean porosity for the
    # velocity the particles read and for the pressure gradient the fluid carries; the bed's
    # end cells lost up to half their pressure drop (0.83-0.93 of Ergun here)
    sim, eps, length, width = lattice_bed(cell, inlet, below)
    sim.run(duration=0.1)
    dp, push, superficial = balance(sim, width)
    assert superficial == pytest.approx(U, rel=0.01)
    assert push == pytest.approx(dp, rel=0.005)  # the momentum identity
    assert dp == pytest.approx(ergun(eps, superficial, length), rel=0.01)
    assert not np.abs(sim.velocities()).any()  # the bed is fixed


def test_momentum_identity_with_the_bed_ending_mid_cell():
    # A bed whose ends lie inside cells: the identity still holds, and particles in the cells the
    # bed fills get Ergun's drag at the cell's porosity. The particles in the part-filled end cells
    # read that cell's porosity, diluted by its clear part: with Ergun's convex (1 - eps)/eps^3 the
    # whole bed then falls short of Ergun at the bed's porosity (see docs/coupling.md, Bed edges)
    cell = 3e-3
    sim, eps, length, width = lattice_bed(cell, "velocity", 0, offset=0.4 * cell)
    sim.run(duration=0.06)
    dp, push, superficial = balance(sim, width)
    assert push == pytest.approx(dp, rel=0.005)
    porosity = sim.fluid.fields()["porosity"].mean(axis=(0, 1))
    z = sim.positions()[:, 2]
    home = (z // cell).astype(int)
    on_face = np.abs(z / cell - np.round(z / cell)) < 1e-6  # which cell's: rounding decides
    full = np.isclose(porosity[home], eps, atol=1e-9) & ~on_face
    assert full.sum() >= 0.6 * len(z)
    k = wd_drag(eps)
    drag = sim.fluid.particle_forces()["drag"][:, 2]
    np.testing.assert_allclose(drag[full], k * superficial / eps, rtol=0.005)


def wd_drag(eps):
    from coupling.drag import drag_coefficient

    return float(drag_coefficient("ergun_wen_yu", D, eps, U / eps, RHO, MU))


def test_fluid_readouts_add_up():
    sim, eps, length, width = lattice_bed(2e-3, "velocity", 1)
    sim.run(duration=0.03)
    f = sim.fluid
    fields = f.fields()
    assert fields["flux_z"].shape == (2, 2, len(fields["pressure"][0, 0]) + 1)
    np.testing.assert_allclose(fields["flux_z"], U, rtol=1e-6)  # continuity: the same flux through every face
    parts = f.particle_forces()
    buoyancy = RHO * 9.81 * np.pi / 6 * D**3
    np.testing.assert_allclose(parts["buoyancy"][:, 2], buoyancy, rtol=1e-9)
    np.testing.assert_allclose(parts["drag"] + parts["pressure_gradient"] + parts["buoyancy"], parts["total"],
                               rtol=0, atol=1e-12)
    assert (parts["drag"][:, 2] > 0).all() and (parts["pressure_gradient"][:, 2] > 0).all()  # upward seepage
    g = np.asarray(f.pressure_gradient[2])[:, :, 0]  # the inlet face's gradient: the fluid's momentum balance
    np.testing.assert_allclose(fields["boundary_pressure_z-"], fields["pressure"][:, :, 0] - 0.5 * 2e-3 * g)
    assert fields["boundary_pressure_z+"] == pytest.approx(0.0)


def test_one_way_reports_the_porosity_the_drag_reads():
    sim, eps, length, width = lattice_bed(2e-3, "velocity", 1, two_way=False)
    sim.run(duration=0.01)
    porosity = sim.fluid.fields()["porosity"].mean(axis=(0, 1))
    assert porosity.min() == pytest.approx(eps)  # not the clear fluid's ones the flow was solved with
