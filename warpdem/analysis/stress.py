"""Love-Weber average stress and its invariants (float64, host).

Sign convention: **compression positive**, as in soil mechanics (a confined specimen has positive
p and principal stresses). The mean stress over a volume V holding the particles P is

    sigma = -(1/V) sum_{p in P} sum_{c of p} (x_c - x_p) (x) f_c        [Pa]

with f_c the contact force on p at contact point x_c. Summed over both particles of a pair this
is the branch-vector form -(1/V) sum_c d_c (x) f_c (d = x_j - x_i, f the force on i), which is
what a periodic cell uses; walls enter through their contacts' lever arms. The dynamic term
(-m v'v'/V) is left out: element tests are quasi-static (inertial number < 1e-3), where it is
negligible. Returned symmetrised (the antisymmetric part vanishes at rotational equilibrium).
"""

from __future__ import annotations

import numpy as np


def love_weber_stress(contacts: dict, positions: np.ndarray, volume: float, particles=None,
                      separation=None) -> np.ndarray:
    """Mean stress tensor (3, 3) [Pa], compression positive, over ``volume`` [m^3].

    contacts: a ``Simulation.contacts()`` dict; positions: (N, 3) particle centres (scene order);
    particles: boolean mask (N,) of the particles whose contacts count (default all: the whole
    specimen or periodic cell); separation(xi, xj) -> x_j - x_i (the periodic minimum image; default
    plain difference).
    """
    c = contacts
    x = np.asarray(positions, np.float64)
    f_i = -c["normal_force"][:, None] * c["normal"] + c["tangential_force"]  # force on i
    lever_i = c["point"] - x[c["i"]]
    pair = c["j"] >= 0
    j = np.where(pair, c["j"], 0)
    d = (separation or (lambda a, b: b - a))(x[c["i"]], x[j])
    lever_j = lever_i - d  # from j's centre to the same point, in i's image frame
    take_i = np.ones(len(f_i), bool) if particles is None else np.asarray(particles)[c["i"]]
    take_j = pair & (True if particles is None else np.asarray(particles)[j])
    s = np.einsum("ka,kb->ab", lever_i[take_i], f_i[take_i]) - np.einsum("ka,kb->ab", lever_j[take_j], f_i[take_j])
    sigma = -s / float(volume)
    return 0.5 * (sigma + sigma.T)


def particles_in_box(positions: np.ndarray, lo, hi) -> np.ndarray:
    """Mask (N,) of the particles whose centre lies in the measuring box [lo, hi] (for the
    ``particles`` argument of :func:`love_weber_stress`, with volume prod(hi - lo))."""
    x = np.asarray(positions, np.float64)
    return np.all((x >= np.asarray(lo, float)) & (x < np.asarray(hi, float)), axis=1)


def particles_in_sphere(positions: np.ndarray, center, radius: float) -> np.ndarray:
    """Mask (N,) of the particles whose centre lies in the measuring sphere (volume 4/3 pi R^3)."""
    d = np.asarray(positions, np.float64) - np.asarray(center, float)
    return (d * d).sum(axis=1) < float(radius) ** 2


def stress_invariants(sigma: np.ndarray) -> dict:
    """p, q, stress ratio q/p and principal stresses/directions of a stress tensor (3, 3).

    p = tr(sigma)/3, q = sqrt(3/2 s:s) with s the deviator (q = sigma_1 - sigma_3 under axisymmetric
    triaxial conditions); ``principal`` descending (sigma_1 >= sigma_2 >= sigma_3, compression
    positive), ``directions[:, k]`` the unit vector of principal value k.
    """
    sigma = np.asarray(sigma, np.float64)
    p = float(np.trace(sigma)) / 3.0
    dev = sigma - p * np.eye(3)
    q = float(np.sqrt(1.5 * np.sum(dev * dev)))
    values, vectors = np.linalg.eigh(0.5 * (sigma + sigma.T))
    order = np.argsort(values)[::-1]
    return {"p": p, "q": q, "stress_ratio": q / p if p != 0 else float("nan"),
            "principal": values[order], "directions": vectors[:, order]}
