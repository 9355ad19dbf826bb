"""Chung & Ooi (2011) benchmark tests T1-T3 (VALIDATION.md), Hertz-Mindlin and linear laws.

Time step: 1 % of the Rayleigh step, about 1/300 of the contact time, so the discretisation error
of the leapfrog scheme in overlap, force and duration is O((dt/tc)^2) ~ 1e-5: the 0.5 % target
leaves ample room, and contact start/end are interpolated between steps.
"""

import math

import numpy as np
import pytest
from helpers import RIGID, e_star_pair, hertz_impact, legacy_dt, single_sphere_on_plane, track_contact

import warpdem as wd

T1 = {  # material: (E, nu, rho, dmax [m], Fmax [N], tc [s]) from VALIDATION.md
    "glass": (48e9, 0.20, 2800.0, 274.11e-6, 10.697e3, 40.34e-6),
    "limestone": (20e9, 0.25, 2500.0, 368.30e-6, 7.108e3, 54.20e-6),
}
T2 = {
    "aluminium": (70e9, 0.30, 2699.0, 49.72e-6, 11.370e3, 731.7e-6),
    "magnesium": (40e9, 0.35, 1800.0, 52.12e-6, 7.233e3, 767.1e-6),
}


@pytest.mark.parametrize("name", list(T1))
def test_t1_head_on_spheres(name, device):
    young, nu, rho, d_ref, f_ref, t_ref = T1[name]
    r, v = 0.01, 10.0
    scene = wd.Scene(gravity=(0, 0, 0), precision="float64")
    scene.add_material(name, density=rho, young=young, poisson=nu, friction=0.0, restitution=1.0)
    gap0 = 2e-5
    scene.add_spheres([[-r - gap0, 0, 0], [r + gap0, 0, 0]], r, name, velocities=[[v, 0, 0], [-v, 0, 0]])
    sim = wd.Simulation(scene, device=device, dt=legacy_dt(scene, 0.01))

    def gap(s):
        x = s.positions()
        return float(np.linalg.norm(x[1] - x[0]) - 2 * r)

    dmax, fmax, tc = track_contact(sim, 2000, gap)
    mass = rho * 4 / 3 * math.pi * r**3
    d_th, f_th, t_th = hertz_impact(e_star_pair(young, nu, young, nu), r / 2, mass / 2, 2 * v)
    # the closed forms reproduce the published numbers, and the run reproduces both
    assert d_th == pytest.approx(d_ref, rel=1e-3) and f_th == pytest.approx(f_ref, rel=1e-3)
    assert t_th == pytest.approx(t_ref, rel=1e-3)
    assert dmax == pytest.approx(d_th, rel=5e-3)
    assert fmax == pytest.approx(f_th, rel=5e-3)
    assert tc == pytest.approx(t_th, rel=5e-3)
    # elastic and frictionless: the spheres leave with the approach speed
    assert np.abs(sim.velocities()[:, 0]) == pytest.approx([v, v], rel=1e-4)


@pytest.mark.parametrize("name", list(T2))
def test_t2_sphere_on_rigid_plane(name, device):
    young, nu, rho, d_ref, f_ref, t_ref = T2[name]
    r, v = 0.1, 0.2
    scene = single_sphere_on_plane(
        {"density": rho, "young": young, "poisson": nu, "friction": 0.0, "restitution": 1.0}, r, r + 2e-6, -v
    )
    sim = wd.Simulation(scene, device=device, dt=legacy_dt(scene, 0.01))
    dmax, fmax, tc = track_contact(sim, 5000, lambda s: float(s.positions()[0, 2] - r))
    mass = rho * 4 / 3 * math.pi * r**3
    d_th, f_th, t_th = hertz_impact(young / (1 - nu**2), r, mass, v)
    assert d_th == pytest.approx(d_ref, rel=1e-3) and f_th == pytest.approx(f_ref, rel=1e-3)
    assert t_th == pytest.approx(t_ref, rel=1e-3)
    assert dmax == pytest.approx(d_th, rel=5e-3)
    assert fmax == pytest.approx(f_th, rel=5e-3)
    assert tc == pytest.approx(t_th, rel=5e-3)


T3_MATERIALS = {"alumina": (380e9, 0.23, 4000.0), "cast_iron": (100e9, 0.25, 7000.0)}


def _restitution(material, e_in, contact, clip, device):
    young, nu, rho = T3_MATERIALS[material]
    r, v = 2.5e-3, 3.9
    mat = {"density": rho, "young": young, "poisson": nu, "friction": 0.0, "restitution": e_in,
           "normal_stiffness": 1e7}
    wall = {"young": RIGID, "poisson": 0.3, "normal_stiffness": RIGID, "friction": 0.0, "restitution": 1.0}
    scene = single_sphere_on_plane(mat, r, r + 1e-7, -v, contact=contact, wall=wall, clip_normal_force=clip,
                                   pair={"normal_stiffness": 1e7})
    sim = wd.Simulation(scene, device=device, dt=legacy_dt(scene, 0.01))
    track_contact(sim, 20000, lambda s: float(s.positions()[0, 2] - r))
    return sim.velocities()[0, 2] / v


@pytest.mark.parametrize("material", list(T3_MATERIALS))
@pytest.mark.parametrize("contact", ["hertz_mindlin", "linear"])
@pytest.mark.parametrize("e_in", [0.1, 0.3, 0.5, 0.7, 0.9, 0.98])
def test_t3_restitution_unclipped_is_exact(material, contact, e_in, device):
    """With an unclipped normal force the damping mapping restitutes e exactly (VALIDATION T3)."""
    assert _restitution(material, e_in, contact, False, device) == pytest.approx(e_in, abs=5e-3)


@pytest.mark.parametrize("e_in, e_clipped", [(0.2, 0.325), (0.5, 0.550), (0.8, 0.808)])
def test_t3_restitution_clipped_hertz(e_in, e_clipped, device):
    """Clipping the force at zero (the default) ends the contact early: e_out > e_in, as published."""
    assert _restitution("alumina", e_in, "hertz_mindlin", True, device) == pytest.approx(e_clipped, abs=5e-3)
