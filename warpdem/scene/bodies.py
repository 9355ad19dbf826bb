"""Host body physics of a scene's particles (NumPy, float64): masses, sizes, principal inertias,
rotation matrices of orientations, kinetic energy and angular momentum."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from warpdem.constants import SPHERE_INERTIA_FACTOR, sphere_mass
from warpdem.shapes.superquadric import shape as sq

if TYPE_CHECKING:
    from warpdem.scene.scene import Scene


def rotation_matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3), body to space, of unit quaternions (N, 4) (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=np.float64).T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def principal_inertia(scene: Scene) -> np.ndarray:
    """Principal moments of inertia (N, 3) [kg m^2] of every particle (spheres: 2/5 m r^2)."""

    p = scene.particles
    density = np.array([m.density or 0.0 for m in scene.materials.values()])[p.material]
    sphere = np.repeat((SPHERE_INERTIA_FACTOR * sphere_mass(p.radius, density) * p.radius**2)[:, None], 3, axis=1)
    per_shape = np.array([sq.principal_inertia(*s.half_axes, *s.exponents, density=1.0) for s in scene.shapes])
    out = sphere
    if len(per_shape):
        is_sq = p.is_superquadric
        out[is_sq] = per_shape[p.shape[is_sq]] * density[is_sq, None]
    return out


def kinetic_energy(masses, inertia, velocities, angular_velocities=None, body_momenta=None) -> float:
    """Translational plus rotational kinetic energy [J] (float64, host): spheres 1/2 I w^2 from
    ``angular_velocities``, superquadrics 1/2 pi . I^-1 pi from ``body_momenta`` (body frame)."""
    if body_momenta is not None:
        rotational = 0.5 * (body_momenta * body_momenta / inertia).sum()
    else:
        rotational = 0.5 * (inertia * angular_velocities * angular_velocities).sum()
    return float(0.5 * (masses * (velocities * velocities).sum(axis=1)).sum() + rotational)


def particle_masses(scene: Scene) -> np.ndarray:
    """Mass of every particle (N,) [kg]."""

    p = scene.particles
    density = np.array([m.density or 0.0 for m in scene.materials.values()])[p.material]
    mass = sphere_mass(p.radius, density)
    if scene.shapes:
        volume = np.array([sq.volume(*s.half_axes, *s.exponents) for s in scene.shapes])
        is_sq = p.is_superquadric
        mass[is_sq] = volume[p.shape[is_sq]] * density[is_sq]
    return mass


def particle_sizes(scene: Scene) -> np.ndarray:
    """A length per particle (N,) [m] for overlap ratios and the Rayleigh step: a sphere's radius,
    a superquadric's smallest half-axis."""
    p = scene.particles
    size = p.radius.copy()
    if scene.shapes:
        smallest = np.array([min(shape.half_axes) for shape in scene.shapes])
        size[p.is_superquadric] = smallest[p.shape[p.is_superquadric]]
    return size


def angular_momentum(scene: Scene, orientation=None, angular_velocity=None) -> np.ndarray:
    """Space-frame angular momentum L = R I R^T w (N, 3) [kg m^2/s] (orientation (w, x, y, z))."""
    p = scene.particles
    q = p.orientation if orientation is None else orientation
    w = p.angular_velocity if angular_velocity is None else angular_velocity
    rot = rotation_matrices(q)
    body = np.einsum("nji,nj->ni", rot, w) * principal_inertia(scene)
    return np.einsum("nij,nj->ni", rot, body)
