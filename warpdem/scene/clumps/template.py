"""Clump templates: rigid bodies of overlapping member spheres, checked and put in their
principal frame (NumPy only). The union's mass properties: :mod:`.union`."""

from dataclasses import dataclass

import numpy as np

from warpdem.scene.clumps.union import union_mass_properties


def _check_members(name: str, centers, radii) -> tuple[np.ndarray, np.ndarray]:
    where = f"clump template {name!r}"
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if centers.ndim != 2 or centers.shape[1] != 3 or len(centers) == 0:
        raise ValueError(f"{where}: centers must be a non-empty (M, 3) array of member centres [m], "
                         f"got shape {centers.shape}")
    radii = np.broadcast_to(radii, (len(centers),)).copy() if radii.ndim == 0 else radii
    if radii.shape != (len(centers),):
        raise ValueError(f"{where}: radii must be one per member ({len(centers)}), got shape {radii.shape}")
    if not np.isfinite(centers).all():
        raise ValueError(f"{where}: centers hold NaN or infinite values")
    bad = ~np.isfinite(radii) | (radii <= 0.0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{where}: radii[{k}] = {float(radii[k])!r} m: must be a finite radius > 0 m")
    return centers, radii


def _check_connected(name: str, centers: np.ndarray, radii: np.ndarray) -> None:
    """Members must form one body: each touches or overlaps another, and all are linked."""
    gap = np.linalg.norm(centers[:, None] - centers[None], axis=-1) - (radii[:, None] + radii[None])
    linked = gap <= 1e-12 * radii.max()
    reached = np.zeros(len(centers), bool)
    reached[0] = True
    while True:
        grown = reached | linked[reached].any(axis=0)
        if (grown == reached).all():
            break
        reached = grown
    if not reached.all():
        k = int(np.flatnonzero(~reached)[0])
        nearest = float(gap[k][reached].min())
        raise ValueError(f"clump template {name!r}: member {k} neither touches nor overlaps the members linked to "
                         f"member 0 (gap {nearest:.4g} m): a clump must be one connected body")


@dataclass(frozen=True)
class ClumpTemplate:
    """A rigid body of overlapping member spheres, in its principal frame.

    ``centers`` (M, 3) [m] and ``radii`` (M,) [m] of the members about the centre of mass, in the
    principal frame (the body frame of a clump's orientation); ``volume`` [m^3] and
    ``inertia`` (3,) the principal moments per unit density [m^5] of the union; ``rotation``
    (3, 3) takes the given frame to the body frame, ``offset`` (3,) [m] is the centre of mass in
    the given frame (member_body = rotation @ (member_given - offset)); ``density`` [kg/m^3] or
    None (the material's); ``error`` the mass quadrature's estimated relative error.
    """

    name: str
    centers: np.ndarray
    radii: np.ndarray
    volume: float
    inertia: np.ndarray
    rotation: np.ndarray
    offset: np.ndarray
    density: float | None = None
    error: float = 0.0
    source_centers: np.ndarray | None = None  # the members as given (M, 3) [m] (a scene file keeps these)
    source_radii: np.ndarray | None = None

    @classmethod
    def from_members(cls, name: str, centers, radii, density: float | None = None) -> "ClumpTemplate":
        """The template of members ``centers`` (M, 3) [m], ``radii`` (M,) or one radius [m], in any
        frame; refused with the reason when empty, non-finite, not positive or not one body."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"clump template name must be a non-empty string, got {name!r}")
        centers, radii = _check_members(name, centers, radii)
        if density is not None and not (np.isfinite(density) and density > 0.0):
            raise ValueError(f"clump template {name!r}: density = {density!r} kg/m^3: must be finite and > 0")
        _check_connected(name, centers, radii)
        props = union_mass_properties(centers, radii)
        moments, axes = np.linalg.eigh(props.inertia)
        if np.linalg.det(axes) < 0.0:
            axes[:, 0] = -axes[:, 0]  # a proper rotation
        rotation = axes.T
        body = (centers - props.center) @ rotation.T
        return cls(name, body, radii.copy(), props.volume, moments, rotation, props.center,
                   None if density is None else float(density), props.error, centers.copy(), radii.copy())

    @property
    def equivalent_diameter(self) -> float:
        """The diameter of the sphere of the clump's volume [m]."""
        return float((6.0 * self.volume / np.pi) ** (1.0 / 3.0))

    @property
    def bounding_radius(self) -> float:
        """The largest distance of a member's surface from the centre of mass [m]."""
        return float((np.linalg.norm(self.centers, axis=1) + self.radii).max())


__all__ = ["ClumpTemplate"]
