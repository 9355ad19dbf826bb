"""Coupled CFD-DEM runs on the CPU against VALIDATION.md: a settling sphere (Schiller-Naumann),
a fixed deposited bed (Ergun), upward seepage until heave (Terzaghi's critical gradient), the
momentum exchanged between the phases, and the errors a user can make."""

import subprocess
import sys

import numpy as np
import pytest

jax = pytest.importorskip("jax")
jax.config.update("jax_enable_x64", True)  # tests only: the library never sets it

from helpers import legacy_dt  # noqa: E402

import warpdem as wd  # noqa: E402
from warpdem.analysis.volume import porosity as box_porosity  # noqa: E402
from warpdem.scene.generate import random_packing  # noqa: E402
from warpdem.specimen.procedures import run_to_equilibrium  # noqa: E402

RHO_F, MU, G = 1000.0, 1.0e-3, 9.81
LATERAL = {"x-": "periodic", "x+": "periodic", "y-": "periodic", "y+": "periodic"}


def schiller_naumann_terminal_velocity(d, rho_p):
    """The speed where Schiller-Naumann drag balances the buoyant weight (bisection)."""
    weight = (rho_p - RHO_F) * G * np.pi / 6 * d**3
    lo, hi = 1e-9, 10.0
    for _ in range(200):
        v = 0.5 * (lo + hi)
        re = RHO_F * v * d / MU
        drag = 0.5 * 24 / re * (1 + 0.15 * re**0.687) * RHO_F * np.pi / 4 * d**2 * v * v
        lo, hi = (v, hi) if drag < weight else (lo, v)
    return 0.5 * (lo + hi)


def settling_scene(two_way, law="ergun_wen_yu"):
    # a 0.1 mm glass bead in water, cells of 10 diameters, laterally periodic, walls at the ends
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=2500.0, young=1e5, poisson=0.3)
    scene.set_domain((0, 0, 0), (0.01, 0.01, 0.02), periodic=(True, True, False))
    scene.add_spheres([[0.0052, 0.0047, 0.016]], [5e-5], "glass")
    scene.add_fluid(density=RHO_F, viscosity=MU, cells=(10, 10, 20), drag_law=law, coupling_interval=5,
                    boundaries={**LATERAL, "z-": "wall", "z+": "wall"}, two_way=two_way)
    return wd.Simulation(scene, device="cpu", dt=2e-5)


def test_reference_terminal_velocity():
    assert schiller_naumann_terminal_velocity(1e-4, 2500.0) == pytest.approx(7.2941e-3, rel=1e-4)


def test_settling_sphere_one_way_reaches_schiller_naumann():
    # the fluid stays at rest (one way); drag (Wen-Yu = Schiller-Naumann times eps^-1.65, eps =
    # 0.9995 in the bead's cell) and buoyancy from the pressure-gradient force balance the weight
    sim = settling_scene(two_way=False)
    sim.step(2000)  # 40 ms, 29 response times m / k
    expected = schiller_naumann_terminal_velocity(1e-4, 2500.0)
    assert -sim.velocities()[0, 2] == pytest.approx(expected, rel=0.02)
    assert abs(sim.velocities()[0, 2] / expected + 1) > 1e-4  # the cell porosity's effect is there (~3e-4)


def test_settling_sphere_two_way_slip_and_momentum_exchange():
    sim = settling_scene(two_way=True)
    sim.step(2000)
    f = sim.fluid
    expected = schiller_naumann_terminal_velocity(1e-4, 2500.0)
    # the fluid around the bead is dragged along (an unresolved model's self-induced velocity,
    # ~1 % at 10 diameters a cell): the drag sees the slip, which matches the law
    drag = f.particle_drag_force.numpy()[0]
    k = f.particle_drag_coefficient.numpy()[0]
    slip = drag / k  # u(x_p) - v_p
    assert slip[2] == pytest.approx(expected, rel=0.02)
    assert -sim.velocities()[0, 2] > expected  # the fluid moves down with the bead
    on_particles, on_fluid = f.drag_totals()
    assert np.abs(on_particles + on_fluid).max() < 1e-9 * np.abs(on_particles).max()
    assert f.info["continuity"] < 1e-12


@pytest.fixture(scope="module")
def deposited_bed():
    """~2450 spheres, d = 0.9-1.1 mm, deposited dry in a 12 mm laterally periodic box (~15 mm deep)."""
    length = 12e-3
    diameters = 1e-3 * np.random.default_rng(0).uniform(0.9, 1.1, 4000)
    positions, radii = random_packing((0, 0, 0), (length, length, 60e-3), diameters, porosity=0.85, seed=2)
    scene = wd.Scene(precision="float32")
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0, 0, 0), (length, length, 60e-3), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    # the bed the coupled validations were derived on: the step and the force-only stop of earlier
    # versions (a lightly loaded float32 bed stays agitated at ~1e-3 of its elastic energy, which
    # the fluid does not feel; legacy_dt is stable at its tiny overlaps)
    sim = wd.Simulation(scene, device="cpu", dt=legacy_dt(scene))
    sim.run(duration=0.12)
    run_to_equilibrium(sim, unbalanced=0.01, max_time=0.3, kinetic_ratio=None)
    return sim.positions(), sim.radii(), length


def bed_scene(bed, bottom, precision="float64", interval=20):
    positions, radii, length = bed
    scene = wd.Scene(precision=precision)
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3, friction=0.5, restitution=0.2)
    scene.set_domain((0, 0, 0), (length, length, 60e-3), periodic=(True, True, False))
    scene.add_plane((0, 0, 0), (0, 0, 1), "sand")
    scene.add_spheres(positions, radii, "sand")
    # cells of 4 mm (~4 diameters); the bed fills the lowest ~3.7 cells of 8
    scene.add_fluid(density=RHO_F, viscosity=MU, lo=(0, 0, 0), hi=(length, length, 32e-3), cells=(3, 3, 8),
                    drag_law="ergun_wen_yu", coupling_interval=interval,
                    boundaries={**LATERAL, "z-": bottom, "z+": "pressure"})
    # the step the seepage validations were derived at (the bed is lightly loaded: stable there)
    return wd.Simulation(scene, device="cpu", allow_overlap=True, dt=legacy_dt(scene))


def periodic_images(positions, radii, length):
    shifts = [(i * length, j * length, 0.0) for i in (-1, 0, 1) for j in (-1, 0, 1)]
    return np.concatenate([positions + s for s in shifts]), np.tile(radii, len(shifts))


@pytest.mark.parametrize("superficial", [1e-3, 1e-2])
def test_fixed_bed_pressure_gradient_matches_ergun(deposited_bed, superficial):
    # particles held in place (fluid steps only) under a prescribed inflow; the pressure gradient
    # between the centres of cells 1 and 2 (6-10 mm, clear of the wall layer and the surface)
    # against Ergun with the Sauter diameter at the porosity the fluid uses there: half of each
    # cell's (the drag acts per cell). Not the slab's geometric porosity: the cells' (4-12 mm)
    # differ from it by up to 0.005 from one deposited bed to the next, which Ergun's
    # (1 - n)^2 / n^3 turns into 5 % of gradient (ten beds, seeds and list orders: 0.95-1.02
    # against the slab; two of them 0.996-1.000 against the cells). The cell porosity itself is
    # test_coupling_porosity's.
    sim = bed_scene(deposited_bed, {"kind": "velocity", "value": superficial})
    f = sim.fluid
    f.dt = 2e-3  # the fluid's own step (no DEM steps are taken)
    for _ in range(150):
        f.exchange()
    fields = f.fields()
    p = fields["pressure"].mean(axis=(0, 1))
    h = 4e-3
    gradient = -(p[2] - p[1]) / h
    positions, radii, length = deposited_bed
    d32 = 2 * np.sum(radii**3) / np.sum(radii**2)

    def ergun(n):
        return (150 * MU * (1 - n) ** 2 * superficial / (n**3 * d32**2)
                + 1.75 * RHO_F * (1 - n) * superficial**2 / (n**3 * d32))

    cells = fields["porosity"].mean(axis=(0, 1))
    slab = box_porosity(*periodic_images(positions, radii, length), (0, 0, 1.5 * h), (length, length, 2.5 * h))
    assert abs(0.5 * (cells[1] + cells[2]) - slab) < 0.01  # the same region, roughly
    assert gradient == pytest.approx(0.5 * (ergun(cells[1]) + ergun(cells[2])), rel=0.01)
    assert f.info["continuity"] < 1e-12


def test_upward_seepage_heaves_at_the_critical_gradient(deposited_bed):
    # the bottom head is ramped (a traced boundary value) from 0.6 to 1.4 of the critical one over
    # 0.1 s; the bed heaves when its weight on the bottom wall vanishes
    positions, radii, length = deposited_bed
    solid = float(np.sum(4 / 3 * np.pi * radii**3))
    bed_height = float(np.max(positions[:, 2] + radii))
    porosity = 1 - solid / (length * length * bed_height)
    gs = 2650.0 / RHO_F
    critical = (gs - 1) * (1 - porosity)  # Terzaghi
    head_c = critical * RHO_F * G * bed_height  # excess pressure at the bottom at i_c [Pa]
    sim = bed_scene(deposited_bed, {"kind": "pressure", "value": 0.6 * head_c, "rate": 8 * head_c})
    buoyant_weight = (2650.0 - RHO_F) * G * solid
    heave = None
    top0 = np.sort(sim.positions()[:, 2])[-50:].mean()
    while sim.time < 0.12:
        sim.step(200)
        if heave is None and abs(sim.wall_forces()[0, 2]) < 0.01 * buoyant_weight:
            heave = sim.scene.fluid.boundary_values(sim.time)[2, 0] / (RHO_F * G * bed_height)
    assert heave is not None, "the bed never left the bottom"
    assert heave == pytest.approx(critical, rel=0.10)
    assert np.sort(sim.positions()[:, 2])[-50:].mean() - top0 > 1e-4  # and it rises afterwards


def test_dry_scene_imports_no_jax():
    code = ("import sys, warpdem as wd\n"
            "s = wd.Scene(); s.add_material('m', density=2500.0, young=1e7, poisson=0.3)\n"
            "s.add_spheres([[0, 0, 0.1]], [0.01], 'm')\n"
            "wd.Simulation(s, device='cpu').step(3)\n"
            "assert 'jax' not in sys.modules and 'coupling.coupled' not in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_float64_fluid_without_x64_is_a_clear_error():
    code = ("import warpdem as wd\n"
            "s = wd.Scene(precision='float64'); s.add_material('m', density=2500.0, young=1e7, poisson=0.3)\n"
            "s.set_domain((0, 0, 0), (0.04, 0.04, 0.04))\n"
            "s.add_spheres([[0.02, 0.02, 0.02]], [0.001], 'm')\n"
            "s.add_fluid(cells=(4, 4, 4))\n"
            "try:\n    wd.Simulation(s, device='cpu')\nexcept ValueError as e:\n"
            "    assert 'jax_enable_x64' in str(e), e\nelse:\n    raise SystemExit('no error')\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_fluid_scene_errors():
    scene = wd.Scene()
    scene.add_material("m", density=2500.0, young=1e7, poisson=0.3)
    scene.set_domain((0, 0, 0), (0.04, 0.04, 0.04), periodic=(True, True, False))
    scene.add_spheres([[0.02, 0.02, 0.02]], [0.001], "m")
    with pytest.raises(ValueError, match="periodic on both sides"):
        scene.add_fluid(cells=(4, 4, 4), boundaries={"x-": "periodic"})
    with pytest.raises(ValueError, match="unknown side"):
        scene.add_fluid(cells=(4, 4, 4), boundaries={"top": "pressure"})
    with pytest.raises(ValueError, match="kind"):
        scene.add_fluid(cells=(4, 4, 4), boundaries={"z-": "porous"})
    scene.add_fluid(cells=(4, 4, 4))  # walls along x, y while the domain is periodic there
    with pytest.raises(ValueError, match="periodic along x"):
        scene.validate()
    scene.add_fluid(cells=(20, 20, 4), boundaries={**LATERAL})
    with pytest.warns(UserWarning, match="3-5 diameters"):
        scene.validate()
    scene.add_fluid(cells=(4, 4, 4), boundaries={**LATERAL}, coupling_interval=10**8, precision="float32")
    with pytest.raises(ValueError, match="viscous limit"):
        wd.Simulation(scene, device="cpu", dt=1e-6)


def test_coupling_interval_above_the_response_time_warns():
    # the bead's response time m/k is 1.4 ms; fluid steps of 5 ms hold the drag too long
    scene = wd.Scene(precision="float64")
    scene.add_material("glass", density=2500.0, young=1e5, poisson=0.3)
    scene.set_domain((0, 0, 0), (0.01, 0.01, 0.02), periodic=(True, True, False))
    scene.add_spheres([[0.005, 0.005, 0.015]], [5e-5], "glass")
    scene.add_fluid(cells=(10, 10, 20), coupling_interval=250, boundaries={**LATERAL})
    sim = wd.Simulation(scene, device="cpu", dt=2e-5)
    sim.step(250)
    tau = sim.fluid.response_time()
    assert tau == pytest.approx(2500 * 1e-4**2 / (18 * MU), rel=0.05)  # Stokes: rho d^2 / (18 mu)
    with pytest.warns(wd.NumericalSafetyWarning, match=f"coupling_interval <= {int(0.5 * tau / 2e-5)}"):
        sim.monitor()


def test_superquadrics_enter_as_spheres_of_equal_volume():
    from coupling.drag import drag_coefficient
    from warpdem.shapes.superquadric.shape import volume as superquadric_volume

    scene = wd.Scene(precision="float64", gravity=(0, 0, 0))
    scene.add_material("sand", density=2650.0, young=1e7, poisson=0.3)
    scene.set_domain((0, 0, 0), (0.03, 0.03, 0.03), periodic=(True, True, True))
    axes, exponents = (2e-3, 1.5e-3, 1e-3), (0.6, 0.8)
    scene.add_superquadrics([[0.015, 0.015, 0.015], [0.0095, 0.0212, 0.0201]], axes, exponents=exponents,
                            material="sand", velocities=[[0, 0, -0.01], [0.005, 0, 0]])
    scene.add_fluid(cells=(3, 3, 3), drag_law="beetstra", boundaries={side: "periodic" for side in
                                                                       ("x-", "x+", "y-", "y+", "z-", "z+")})
    sim = wd.Simulation(scene, device="cpu")
    f = sim.fluid
    f.exchange()  # at the initial state (no DEM step)
    v = superquadric_volume(*axes, *exponents)
    porosity = f.fields()["porosity"]
    assert (1 - porosity).sum() * 1e-2**3 == pytest.approx(2 * v, rel=1e-9)
    d = (6 * v / np.pi) ** (1 / 3)
    velocities = sim.solver.state.velocity.numpy()  # sorted order, as the exchange saw them
    k = f.particle_drag_coefficient.numpy()
    ids = sim.solver.state.particle_id.numpy()
    cells = (sim.solver.state.position.numpy() // 1e-2).astype(int)
    for p in range(2):
        eps = porosity[tuple(cells[p])]
        slip = np.linalg.norm(velocities[p])  # the fluid was at rest at the first exchange
        assert k[p] == pytest.approx(float(drag_coefficient("beetstra", d, eps, slip, RHO_F, MU)), rel=1e-9), ids[p]
