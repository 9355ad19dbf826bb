"""Material-pair contact parameters (host, float64); the time step they allow is in
:mod:`warpdem.timestep`.

Mixing rules between materials a and b, unless ``Scene.set_pair`` overrides them:

- friction, rolling friction, restitution: the smaller of the two (the slipperier / more
  dissipative surface governs, as in YADE's default).
- Hertz-Mindlin: E* = 1/((1-nu_a^2)/E_a + (1-nu_b^2)/E_b),
  G* = 1/(2(2-nu_a)(1+nu_a)/E_a + 2(2-nu_b)(1+nu_b)/E_b) (Mindlin; Chung & Ooi 2011).
- linear: each material's ``normal_stiffness`` k is the stiffness of a contact between two bodies
  of that material, so a mixed contact takes the series value kn = 2 k_a k_b / (k_a + k_b) (equal
  materials give k); the same rule for kt = stiffness_ratio * kn.

Damping is mapped from restitution e so that an unclipped contact restitutes exactly e:
linear, F_d = 2 zeta sqrt(kn m*) v_n with zeta = -ln e / sqrt(pi^2 + ln^2 e); Hertz (Tsuji type),
F_d = 2 sqrt(5/6) |beta| sqrt(S_n m*) v_n, S_n = 2 E* sqrt(R* delta), beta = ln e / sqrt(ln^2 e + pi^2).
The tangential dashpot uses the same coefficient with kt (linear) or S_t = 8 G* sqrt(R* delta).
"""

from __future__ import annotations

import math

import numpy as np

# the pair table's columns (warpdem.constants), also read from here by its users
from warpdem.constants import (PAIR_DAMPING, PAIR_FRICTION, PAIR_PARAM_COUNT, PAIR_RESTITUTION,  # noqa: F401
                               PAIR_ROLLING_FRICTION, PAIR_STIFFNESS_NORMAL, PAIR_STIFFNESS_TANGENTIAL)
from warpdem.contact.law import law_of
from warpdem.scene.scene import Scene


def damping_ratio(restitution: float) -> float:
    """|ln e| / sqrt(ln^2 e + pi^2): zeta of the linear law, |beta| of the Hertz law [-]."""
    if restitution >= 1.0:
        return 0.0
    log_e = math.log(restitution)
    return -log_e / math.sqrt(log_e * log_e + math.pi * math.pi)


def pair_table(scene: Scene) -> np.ndarray:
    """Contact parameters for every ordered pair of materials, shape (M, M, PAIR_PARAM_COUNT)."""
    mats = list(scene.materials.values())
    law = law_of(scene.contact)
    table = np.zeros((len(mats), len(mats), PAIR_PARAM_COUNT))
    for ia, a in enumerate(mats):
        for ib, b in enumerate(mats):
            over = scene.pairs.get((a.name, b.name) if a.name <= b.name else (b.name, a.name))
            friction = min(a.friction, b.friction)
            rolling = min(a.rolling_friction, b.rolling_friction)
            restitution = min(a.restitution, b.restitution)
            kn_override = None
            if over is not None:
                friction = friction if over.friction is None else over.friction
                rolling = rolling if over.rolling_friction is None else over.rolling_friction
                restitution = restitution if over.restitution is None else over.restitution
                kn_override = over.normal_stiffness
            row = table[ia, ib]
            stiffness = law.pair_stiffness(a, b, kn_override)
            if stiffness is None:
                continue  # an unused pair with incomplete data; Scene.validate guards the used ones
            row[PAIR_STIFFNESS_NORMAL], row[PAIR_STIFFNESS_TANGENTIAL] = stiffness
            row[PAIR_DAMPING] = law.damping_factor * damping_ratio(restitution)
            row[PAIR_FRICTION] = friction
            row[PAIR_ROLLING_FRICTION] = rolling
            row[PAIR_RESTITUTION] = restitution
    return table
