"""Host read-outs computed from a ``contacts()`` dict and the particles' state (float64, NumPy).

One implementation for :class:`warpdem.Simulation` and for the whole scene of a run over MPI
ranks (:class:`warpdem.parallel.DistributedSimulation`), so that the two give the same numbers
bit for bit: the contacts come in one canonical order (:func:`sort_contacts`) and every sum
below runs over them, or over the particles in id order, in that order.
"""

from __future__ import annotations

import warnings

import numpy as np

from warpdem.analysis import love_weber_stress
from warpdem.contact.law import law_of
from warpdem.errors import NumericalSafetyWarning, SimulationError, check_positive
from warpdem.scene.bodies import kinetic_energy, rotation_matrices


def sort_contacts(c: dict) -> dict:
    """``c`` ordered by i, and within one i: its mesh contacts, then its walls, then its partners
    by j (the contact point for ties: several contacts of one particle with one mesh): an order
    that does not depend on the neighbour list's layout, the device or how the particles are
    spread over ranks."""
    i, j, wall, mesh = c["i"], c["j"], c["wall"], c["mesh"]
    if len(i) == 0:
        return c
    meshes, walls = int(mesh.max()) + 1, int(wall.max()) + 1
    partner = np.where(mesh >= 0, mesh, np.where(wall >= 0, meshes + wall, meshes + walls + j))
    key = i.astype(np.int64) * (meshes + walls + int(max(i.max(), j.max())) + 1) + partner
    order = np.argsort(key)  # one integer key (ties, if any, are resolved below)
    ordered = key[order]
    if (ordered[1:] == ordered[:-1]).any():  # several contacts of one particle with one mesh
        point = c["point"].reshape(-1, 3)
        order = np.lexsort((point[:, 2], point[:, 1], point[:, 0], key))
    return {name: value[order] for name, value in c.items()}


def force_on_i(c: dict) -> np.ndarray:
    """Contact force on the first body of each contact, (C, 3) [N]."""
    return -c["normal_force"][:, None] * c["normal"] + c["tangential_force"]


def contact_force_sums(c: dict, positions: np.ndarray, separation) -> tuple[np.ndarray, np.ndarray]:
    """Total contact force [N] and torque about the centre [N m] on each particle, (N, 3) each,
    from the contacts ``c`` (particle ids index ``positions`` (N, 3) [m]); ``separation(xi, xj)``
    gives x_j - x_i (the nearest periodic image)."""
    x = positions
    on_i = force_on_i(c)
    force, torque = np.zeros_like(x), np.zeros_like(x)
    pair = c["j"] >= 0
    lever_i = c["point"] - x[c["i"]]
    np.add.at(force, c["i"], on_i)
    np.add.at(torque, c["i"], np.cross(lever_i, on_i))
    j = c["j"][pair]
    lever_j = lever_i[pair] - separation(x[c["i"][pair]], x[j])
    np.add.at(force, j, -on_i[pair])
    np.add.at(torque, j, np.cross(lever_j, -on_i[pair]))
    return force, torque


def wall_force_sums(c: dict, wall_count: int) -> np.ndarray:
    """Total contact force on each wall plane, (W, 3) [N]."""
    on_wall = c["wall"] >= 0
    forces = np.zeros((wall_count, 3))
    np.add.at(forces, c["wall"][on_wall], -force_on_i(c)[on_wall])
    return forces


def overlap_ratios(c: dict, sizes: np.ndarray) -> np.ndarray:
    """Overlap of each contact over the smaller size (the particle's, for a wall): ``sizes`` (N,)
    [m], a sphere's radius, a superquadric's smallest half-axis."""
    partner = np.where(c["j"] >= 0, sizes[np.maximum(c["j"], 0)], np.inf)
    return c["overlap"] / np.minimum(sizes[c["i"]], partner)


def max_overlap_ratio(c: dict, sizes: np.ndarray) -> float:
    """The largest of :func:`overlap_ratios` (0 without contacts)."""
    ratios = overlap_ratios(c, sizes)
    return float(ratios.max()) if len(ratios) else 0.0


def periodic_separation(xi: np.ndarray, xj: np.ndarray, periodic, box_length) -> np.ndarray:
    """x_j - x_i [m], the shortest image along the ``periodic`` axes of a box ``box_length`` (3,)."""
    d = xj - xi
    box = np.asarray(box_length, dtype=np.float64)
    return np.where(np.asarray(periodic), d - box * np.round(d / box), d)


def stress_tensor(sim, volume: float | None = None, particles=None, contacts: dict | None = None) -> np.ndarray:
    """``Simulation.stress_tensor`` for a Simulation or the ranks' whole scene: the Love-Weber
    stress over ``volume`` (default: the specimen's, or a fully periodic domain's)."""

    if volume is None:
        if sim.specimen is not None:
            volume = sim.specimen.volume()
        elif all(sim.model.periodic):
            volume = float(np.prod(sim.model.box_length))
        else:
            raise ValueError("stress_tensor: give the volume [m^3] the particles fill (the scene has no specimen "
                             "box or cell and is not periodic along every axis)")
    c = sim.contacts() if contacts is None else contacts
    return love_weber_stress(c, sim.positions(), check_positive("volume", volume, "m^3"), particles=particles,
                             separation=sim.separation)


def solid_volume(scene, masses: np.ndarray) -> float:
    """Total volume of the particles [m^3] from their ``masses`` (N,) [kg] and the materials'
    densities (overlaps not removed)."""
    names = scene.material_names()
    density = np.array([scene.materials[names[m]].density for m in scene.particles.material])
    return float((masses / density).sum())


def state_kinetic_energy(masses, inertia, velocities, angular_velocities=None, orientations=None,
                         angular_momenta=None) -> float:
    """Translational plus rotational kinetic energy [J]: spheres 1/2 I w^2; superquadrics (give
    ``orientations`` (N, 4) w-first and space-frame ``angular_momenta`` (N, 3)) 1/2 pi . I^-1 pi
    with the body-frame momentum pi = R^T L."""
    if orientations is not None:
        body = np.einsum("nji,nj->ni", rotation_matrices(orientations), angular_momenta)
        return kinetic_energy(masses, inertia, velocities, body_momenta=body)
    return kinetic_energy(masses, inertia, velocities, angular_velocities)


def particle_kinetic_energies(masses, inertia, velocities, angular_velocities=None, orientations=None,
                              angular_momenta=None) -> tuple[np.ndarray, np.ndarray]:
    """Each particle's translational and rotational kinetic energy, (N,) each [J]: the terms of
    :func:`state_kinetic_energy` (the same arguments) before the sum."""
    translational = 0.5 * masses * (velocities * velocities).sum(axis=1)
    if orientations is not None:
        body = np.einsum("nji,nj->ni", rotation_matrices(orientations), angular_momenta)
        return translational, 0.5 * (body * body / inertia).sum(axis=1)
    return translational, 0.5 * (inertia * angular_velocities * angular_velocities).sum(axis=1)


def elastic_energy(c: dict, law: str) -> float:
    """The elastic energy of the contacts' normal springs [J]: Hertz 2/5 F delta, linear
    1/2 F delta (F the normal force, whose dashpot part vanishes at rest; the tangential springs'
    share, at most of the order of mu^2 of it, is left out)."""
    share = law_of(law).elastic_energy_share
    return float(share * (np.maximum(c["normal_force"], 0.0) * c["overlap"]).sum())


def rotational_slip_energy(c: dict, positions: np.ndarray, angular_velocities: np.ndarray, masses: np.ndarray,
                           separation) -> float:
    """sum_c 1/2 m*_c |s_c|^2 [J] over the frictional contacts (those with a tangential force):
    s_c the tangential part of w_i x l_i - w_j x l_j, the slip rate the two bodies' rotations give
    at the contact point (l: centre to point; a wall does not turn), m*_c the pair's reduced mass
    (a wall's: infinite). What the contacts resist of the particles' rotation: zero for a grain
    spinning about its contact normals."""
    frictional = np.linalg.norm(c["tangential_force"], axis=1) > 0.0
    i, j, n, point = c["i"][frictional], c["j"][frictional], c["normal"][frictional], c["point"][frictional]
    x, w, m = positions, angular_velocities, masses
    lever_i = point - x[i]
    rate = np.cross(w[i], lever_i)
    m_eff = m[i].copy()
    pair = j >= 0
    lever_j = lever_i[pair] - separation(x[i[pair]], x[j[pair]])
    rate[pair] -= np.cross(w[j[pair]], lever_j)
    m_eff[pair] = m[i[pair]] * m[j[pair]] / (m[i[pair]] + m[j[pair]])
    tangential = rate - (rate * n).sum(axis=1)[:, None] * n
    return float(0.5 * (m_eff * (tangential * tangential).sum(axis=1)).sum())


def check_overlap_ratio(max_overlap_ratio: float, limit: float, action: str, step: int, time: float,
                        stacklevel: int = 2) -> bool:
    """Warn (or raise a SimulationError, ``action="error"``) when the largest overlap / radius
    exceeds ``limit``; returns whether it did."""
    if max_overlap_ratio <= limit:
        return False
    message = (
        f"step {step} (t = {time:.6g} s): max overlap {max_overlap_ratio:.3f} of the radius exceeds "
        f"{limit}; stiffen the material, lower the impact speed or the applied stress, or reduce dt_factor"
    )
    if action == "error":
        raise SimulationError(message)
    warnings.warn(message, NumericalSafetyWarning, stacklevel=stacklevel + 1)
    return True
