"""Numbers every layer shares: the pair table's columns (host tables and Warp kernels read the
same rows), the sphere's volume and inertia factors. No imports from warpdem."""

import math

import numpy as np

# Column layout of one row of the pair table (shared with the kernels in laws.py).
PAIR_STIFFNESS_NORMAL = 0  # Hertz: E* [Pa]; linear: kn [N/m]
PAIR_STIFFNESS_TANGENTIAL = 1  # Hertz: G* [Pa]; linear: kt [N/m]
PAIR_DAMPING = 2  # dimensionless: 2 sqrt(5/6)|beta| (Hertz) or 2 zeta (linear)
PAIR_FRICTION = 3  # Coulomb mu [-]
PAIR_ROLLING_FRICTION = 4  # mu_r [-]
PAIR_RESTITUTION = 5  # e [-] (kept for reports)
PAIR_PARAM_COUNT = 6

SPHERE_VOLUME_FACTOR = 4.0 / 3.0 * math.pi  # V = 4/3 pi r^3
SPHERE_INERTIA_FACTOR = 0.4  # I = 2/5 m r^2


def sphere_mass(radius, density):
    """Mass of spheres [kg] from radius [m] and density [kg/m^3]."""
    return density * SPHERE_VOLUME_FACTOR * np.asarray(radius) ** 3
