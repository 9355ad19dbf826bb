"""Device data built from a Scene: the static Model and the dynamic State.

``Model`` holds what does not change during a run (pair parameters, material densities, walls,
gravity, domain). ``State`` holds what the integrator advances (positions, velocities, angular
velocities) together with the per-particle attributes that move with a particle when particles
are reordered by cell (radius, material, original id). Arrays are in sorted (cell) order on the
device; ``particle_id`` maps a sorted slot to the particle's index in the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .contact_params import PAIR_FRICTION, PAIR_PARAM_COUNT, pair_table
from .laws import KernelConfig
from .scene import Scene

FLOAT_TYPES = {"float32": (wp.float32, np.float32), "float64": (wp.float64, np.float64)}


@dataclass
class Model:
    """Static device arrays and scene constants for one device."""

    device: wp.context.Device
    config: KernelConfig
    particle_count: int
    material_count: int
    pair_params: wp.array  # (M, M) vector of PAIR_PARAM_COUNT
    material_density: wp.array  # (M,) [kg/m^3]
    wall_origin: wp.array  # (W,) plane point at t = 0 [m]
    wall_normal: wp.array  # (W,) unit, into the particle side
    wall_velocity: wp.array  # (W,) [m/s]
    wall_material: wp.array  # (W,) int32
    gravity: tuple  # [m/s^2]
    local_damping: float
    domain_lo: np.ndarray  # (3,) [m]; the grid origin
    domain_hi: np.ndarray  # (3,) [m]
    periodic: tuple  # (3,) bool
    radius_max: float  # [m]
    radius_min: float  # [m]

    @property
    def wall_count(self) -> int:
        return int(self.wall_normal.shape[0])

    @property
    def vec3(self):
        return wp.types.vector(3, self.config.float_type)

    @property
    def box_length(self) -> np.ndarray:
        """Periodic lengths (1 on non-periodic axes, where it is unused) [m]."""
        return np.where(self.periodic, self.domain_hi - self.domain_lo, 1.0)


@dataclass
class State:
    """Per-particle device arrays in sorted order, shape (N,) (vectors of 3)."""

    position: wp.array
    velocity: wp.array
    angular_velocity: wp.array
    radius: wp.array
    material: wp.array
    particle_id: wp.array

    @classmethod
    def allocate(cls, model: Model) -> "State":
        n, dev, ft = model.particle_count, model.device, model.config.float_type
        v3 = model.vec3
        return cls(
            position=wp.zeros(n, dtype=v3, device=dev),
            velocity=wp.zeros(n, dtype=v3, device=dev),
            angular_velocity=wp.zeros(n, dtype=v3, device=dev),
            radius=wp.zeros(n, dtype=ft, device=dev),
            material=wp.zeros(n, dtype=wp.int32, device=dev),
            particle_id=wp.zeros(n, dtype=wp.int32, device=dev),
        )


def build_model(scene: Scene, device) -> tuple[Model, State]:
    """Validate the scene and upload it; returns the Model and the initial State (scene order)."""
    scene.validate()
    dev = wp.get_device(device)
    ft, np_ft = FLOAT_TYPES[scene.precision]
    table = pair_table(scene)
    mats = list(scene.materials.values())
    names = list(scene.materials)
    p = scene.particles
    friction = bool((table[..., PAIR_FRICTION] > 0).any())
    config = KernelConfig(
        float_type=ft,
        law=scene.contact,
        rolling=scene.rolling,
        clip_normal_force=scene.clip_normal_force,
        friction=friction,
        periodic=scene.domain.periodic if scene.domain else (False, False, False),
        local_damping=scene.local_damping > 0.0,
    )
    v3 = wp.types.vector(3, ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    lo, hi = _grid_bounds(scene)
    walls = scene.planes
    model = Model(
        device=dev,
        config=config,
        particle_count=p.count,
        material_count=len(mats),
        pair_params=wp.array(table.astype(np_ft), dtype=params_t, device=dev),
        material_density=wp.array(np.array([m.density or 0.0 for m in mats], dtype=np_ft), dtype=ft, device=dev),
        wall_origin=wp.array(np.array([w.point for w in walls], dtype=np_ft).reshape(-1, 3), dtype=v3, device=dev),
        wall_normal=wp.array(np.array([w.normal for w in walls], dtype=np_ft).reshape(-1, 3), dtype=v3, device=dev),
        wall_velocity=wp.array(np.array([w.velocity for w in walls], dtype=np_ft).reshape(-1, 3), dtype=v3, device=dev),
        wall_material=wp.array(np.array([names.index(w.material) for w in walls], dtype=np.int32), dtype=wp.int32, device=dev),
        gravity=scene.gravity,
        local_damping=scene.local_damping,
        domain_lo=lo,
        domain_hi=hi,
        periodic=config.periodic,
        radius_max=float(p.radius.max()),
        radius_min=float(p.radius.min()),
    )
    state = State(
        position=wp.array(p.position.astype(np_ft), dtype=v3, device=dev),
        velocity=wp.array(p.velocity.astype(np_ft), dtype=v3, device=dev),
        angular_velocity=wp.array(p.angular_velocity.astype(np_ft), dtype=v3, device=dev),
        radius=wp.array(p.radius.astype(np_ft), dtype=ft, device=dev),
        material=wp.array(p.material.astype(np.int32), dtype=wp.int32, device=dev),
        particle_id=wp.array(np.arange(p.count, dtype=np.int32), dtype=wp.int32, device=dev),
    )
    return model, state


def _grid_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Box covered by the cell grid [m]: the domain if set, else the particles' bounding box grown
    to the axis-aligned planes around it. Particles outside still work (they share edge cells)."""
    if scene.domain is not None:
        return np.array(scene.domain.lo, dtype=np.float64), np.array(scene.domain.hi, dtype=np.float64)
    x = scene.particles.position
    r = float(scene.particles.radius.max())
    lo, hi = x.min(axis=0) - 2 * r, x.max(axis=0) + 2 * r
    for w in scene.planes:
        n = np.asarray(w.normal)
        axis = int(np.argmax(np.abs(n)))
        if abs(n[axis]) > 1 - 1e-12:
            if n[axis] > 0:
                lo[axis] = min(lo[axis], w.point[axis])
            else:
                hi[axis] = max(hi[axis], w.point[axis])
    return lo, hi
