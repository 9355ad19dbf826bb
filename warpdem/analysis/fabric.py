"""Coordination, fabric and force network of a packing (float64, host), from a
``Simulation.contacts()`` dict. Coordination and fabric count particle-particle contacts only
(wall contacts are boundary forces, not fabric), with contacts of zero normal force included
(a touching pair is a contact whether or not it carries load).
"""

from __future__ import annotations

import numpy as np


def _pairs(contacts: dict) -> dict:
    keep = contacts["j"] >= 0
    return {k: v[keep] for k, v in contacts.items()}


def contacts_per_particle(contacts: dict, particle_count: int) -> np.ndarray:
    """Number of particle-particle contacts of each particle, shape (N,)."""
    c = _pairs(contacts)
    return np.bincount(c["i"], minlength=particle_count) + np.bincount(c["j"], minlength=particle_count)


def coordination_number(contacts: dict, particle_count: int) -> float:
    """Z = 2 Nc / Np (particle-particle contacts)."""
    return 2.0 * int((contacts["j"] >= 0).sum()) / particle_count


def mechanical_coordination_number(contacts: dict, particle_count: int) -> float:
    """Thornton (2000): Zm = (2 Nc - N1) / (Np - N0 - N1), leaving out the particles with no (N0)
    or one (N1) contact, which carry no stable load (rattlers)."""
    per = contacts_per_particle(contacts, particle_count)
    n0, n1 = int((per == 0).sum()), int((per == 1).sum())
    active = particle_count - n0 - n1
    return (int(per.sum()) - n1) / active if active > 0 else 0.0


def fabric_tensor(contacts: dict, strong_only: bool = False) -> np.ndarray:
    """Phi = <n (x) n> over the particle-particle contacts (3, 3), trace 1; ``strong_only``:
    only the contacts whose normal force exceeds the mean (the strong network)."""
    c = _pairs(contacts)
    if strong_only:
        c = {k: v[c["normal_force"] > c["normal_force"].mean()] for k, v in c.items()} if len(c["i"]) else c
    n = c["normal"]
    if len(n) == 0:
        return np.zeros((3, 3))
    return np.einsum("ka,kb->ab", n, n) / len(n)


def fabric_anisotropy(phi: np.ndarray) -> float:
    """Deviatoric invariant of a fabric tensor, sqrt(3/2 phi':phi') with phi' = phi - I/3
    (0 for an isotropic fabric)."""
    dev = phi - np.trace(phi) / 3.0 * np.eye(3)
    return float(np.sqrt(1.5 * np.sum(dev * dev)))


def force_network(contacts: dict) -> dict:
    """Strong/weak split of the particle-particle contacts (Radjai et al. 1998: strong = normal
    force above the mean): counts, the strong fraction and each network's share of sum f_n."""
    f = _pairs(contacts)["normal_force"]
    if len(f) == 0:
        return {"mean_normal_force": 0.0, "strong_count": 0, "weak_count": 0, "strong_fraction": 0.0,
                "strong_force_share": 0.0}
    strong = f > f.mean()
    return {"mean_normal_force": float(f.mean()), "strong_count": int(strong.sum()),
            "weak_count": int((~strong).sum()), "strong_fraction": float(strong.mean()),
            "strong_force_share": float(f[strong].sum() / f.sum()) if f.sum() > 0 else 0.0}


def unbalanced_force_ratio(net_force: np.ndarray, contacts: dict) -> float:
    """Mean |net force| over the particles / mean |contact force| over the contacts (walls
    included): 0 at static equilibrium; below ~1e-2 is the usual 'quasi-static' criterion.

    net_force: (N, 3) the total force on each particle (contacts + gravity + drag) [N]."""
    f = np.hypot(contacts["normal_force"], np.linalg.norm(contacts["tangential_force"], axis=1))
    mean_contact = float(f.mean()) if len(f) else 0.0
    if mean_contact == 0.0:
        return float("inf") if np.any(net_force) else 0.0
    return float(np.linalg.norm(net_force, axis=1).mean() / mean_contact)
