"""Drag laws: the Ergun branch reproduces the textbook Ergun pressure drop of a packed bed; the
single-sphere limits are Schiller-Naumann (Wen-Yu), Dallavalle (Di Felice) and Stokes (Beetstra)."""

import numpy as np
import pytest

from coupling.drag import drag_coefficient

RHO, MU, D = 1000.0, 1e-3, 1e-3  # water, 1 mm sand


@pytest.mark.parametrize("eps, superficial", [(0.36, 1e-3), (0.42, 5e-3), (0.5, 2e-2)])
def test_ergun_branch_gives_the_ergun_pressure_drop(eps, superficial):
    """Particles at rest, interstitial velocity U / eps: the drag on the particles of a unit bed
    volume, n k u, equals eps times the Ergun gradient
    dP/L = 150 mu U (1-eps)^2 / (eps^3 d^2) + 1.75 rho U^2 (1-eps) / (eps^3 d)."""
    u = superficial / eps
    k = drag_coefficient("ergun_wen_yu", D, eps, u, RHO, MU)
    per_volume = (1 - eps) / (np.pi / 6 * D**3)  # particles per m^3
    ergun = (150 * MU * superficial * (1 - eps) ** 2 / (eps**3 * D**2)
             + 1.75 * RHO * superficial**2 * (1 - eps) / (eps**3 * D))
    assert per_volume * k * u == pytest.approx(eps * ergun, rel=1e-12)


def test_single_sphere_limits():
    """A lone sphere (eps -> 1): Wen-Yu becomes Schiller-Naumann, F = 3 pi mu d u (1 + 0.15
    Re^0.687); Di Felice becomes the Dallavalle drag 1/2 C_d rho A u^2, which at Re -> 0 is
    23.04/24 of Stokes."""
    for u in (1e-4, 1e-2, 0.3):
        re = RHO * D * u / MU
        wen_yu = drag_coefficient("ergun_wen_yu", D, 1.0 - 1e-12, u, RHO, MU)
        assert wen_yu == pytest.approx(3 * np.pi * MU * D * (1 + 0.15 * re**0.687), rel=1e-9)
        cd = (0.63 + 4.8 / np.sqrt(re)) ** 2
        di_felice = drag_coefficient("di_felice", D, 1.0, u, RHO, MU)
        assert di_felice == pytest.approx(0.5 * cd * RHO * np.pi / 4 * D**2 * u, rel=1e-12)
    creeping = drag_coefficient("di_felice", D, 1.0, 1e-9, RHO, MU)
    assert creeping / (3 * np.pi * MU * D) == pytest.approx(23.04 / 24, rel=1e-3)


def test_beetstra_limits():
    """Beetstra et al. (2007): a lone sphere in creeping flow feels Stokes' drag 3 pi mu d u; in
    a dense creeping bed its drag is close to the Carman-Kozeny value, 180/150 = 1.2 times Ergun's
    viscous term (measured 1.21), and it varies smoothly with eps (no switch)."""
    lone = drag_coefficient("beetstra", D, 1.0 - 1e-12, 1e-9, RHO, MU)
    assert lone == pytest.approx(3 * np.pi * MU * D, rel=1e-5)
    for eps in (0.36, 0.45):
        dense = drag_coefficient("beetstra", D, eps, 1e-9, RHO, MU)
        ergun = drag_coefficient("ergun_wen_yu", D, eps, 1e-9, RHO, MU)
        assert 1.1 < dense / ergun < 1.3
    eps = np.linspace(0.35, 0.99, 200)
    k = drag_coefficient("beetstra", D, eps, 0.01, RHO, MU)
    assert np.all(np.diff(k) < 0) and np.max(np.abs(np.diff(np.log(k)))) < 0.05  # smooth, no jump


def test_drag_grows_as_the_bed_densifies():
    eps = np.linspace(0.35, 0.95, 13)
    for law in ("ergun_wen_yu", "di_felice", "beetstra"):
        k = drag_coefficient(law, D, eps, 0.01, RHO, MU)
        assert np.all(np.diff(k[eps < 0.8]) < 0) and np.all(np.diff(k[eps >= 0.8]) < 0), law
    with pytest.raises(ValueError, match="drag law 'stokes'"):
        drag_coefficient("stokes", D, 0.5, 0.01, RHO, MU)
