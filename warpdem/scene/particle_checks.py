"""Checks of per-particle inputs shared by the Scene's particle and clump methods: one row for all
or one per particle, unit quaternions, initial motion. Each error names the field and the unit."""

from __future__ import annotations

import numpy as np

from warpdem.errors import check_vectors


def initial_motion(where: str, velocities, angular_velocities, n: int):
    """Checked (velocities [m/s], angular velocities [rad/s]), each (n, 3); None gives zeros."""
    vel = np.zeros((n, 3)) if velocities is None else check_vectors(f"{where} velocities", velocities, n, "m/s")
    ang = (np.zeros((n, 3)) if angular_velocities is None
           else check_vectors(f"{where} angular_velocities", angular_velocities, n, "rad/s"))
    return vel, ang


def per_particle(field_name: str, values, n: int, width: int, unit: str) -> np.ndarray:
    """One row of ``width`` numbers for all particles, or one per particle: shape (n, width)."""
    try:
        a = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{field_name}: expected numbers of shape ({width},) or ({n}, {width}) [{unit}]") from exc
    if a.shape == (width,):
        a = np.tile(a, (n, 1))
    if a.shape != (n, width) or not np.isfinite(a).all():
        raise ValueError(f"{field_name}: expected finite numbers of shape ({width},) or ({n}, {width}) [{unit}], "
                         f"got shape {a.shape}")
    return a


def unit_quaternions(field_name: str, values, n: int, keep_within: float = 0.0) -> np.ndarray:
    """Quaternions (w, x, y, z) of shape (n, 4), normalised; their norms must be 1 within 1e-3.
    ``keep_within`` > 0: a quaternion already unit within it is kept as given (so that reading a
    written scene gives the same bits again)."""
    if values is None:
        return np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    q = per_particle(field_name, values, n, 4, "-")
    norm = np.linalg.norm(q, axis=1)
    bad = np.abs(norm - 1.0) > 1e-3
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{field_name}[{k}] = {q[k].tolist()}: a unit quaternion (w, x, y, z) has norm 1, "
                         f"this one {norm[k]:.6g}")
    keep = np.abs(norm - 1.0) <= keep_within
    return np.where(keep[:, None], q, q / norm[:, None])


__all__ = ["initial_motion", "per_particle", "unit_quaternions"]
