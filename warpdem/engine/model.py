"""Device data built from a Scene: the static Model and the dynamic State.

``Model`` holds what does not change during a run (pair parameters, material densities, walls,
gravity, domain, the superquadric shape table). ``State`` holds what the integrator advances
(positions, velocities, angular velocities; for superquadrics also orientations and angular
momenta) together with the per-particle attributes that move with a particle when particles are
reordered by cell (radius, material, original id, shape). Arrays are in sorted (cell) order on
the device; ``particle_id`` maps a sorted slot to the particle's index in the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from warpdem.constants import PAIR_FRICTION, PAIR_PARAM_COUNT
from warpdem.contact.laws import KernelConfig
from warpdem.contact.params import pair_table
from warpdem.scene.bodies import angular_momentum
from warpdem.scene.scene import Scene
from warpdem.shapes.superquadric import shape as sq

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
    material_fixed: wp.array  # (M,) int32: 1 for a fixed material (its particles never move)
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
    radius_min: float  # [m]; bounding radius for superquadrics
    shape_half_axes: wp.array  # (S,) (a, b, c) [m]; S = 0 without superquadrics
    shape_exponents: wp.array  # (S,) (eps1, eps2, 0) [-]
    shape_volume: wp.array  # (S,) [m^3]
    shape_inertia: wp.array  # (S,) principal moments per unit density [m^5]
    specimen_walls: tuple  # the specimen box's six wall indices (-x, +x, -y, +y, -z, +z), or ()
    wall_slot: wp.array  # (W,) int32: 0..5 for the specimen box walls (-x, +x, -y, +y, -z, +z), else -1
    load_units: tuple  # (force [N], stiffness [N/m], damping [N s/m]) of one count of the wall-load sums
    cell: wp.array  # (3,) vec3: periodic lengths L [m], strain rates dL/dt / L [1/s] (tension +), L at the last rebuild
    # triangle-mesh walls (T triangles of M meshes; T = M = 0 without): corners at t = 0 (each
    # mesh's body frame), their mesh, and per mesh its rigid motion, material, the largest corner
    # distance from the pivot [m] (bounds how far it moves) and a Warp BVH of its triangles
    mesh_triangles: wp.array = None  # (T, 3) vec3 [m]
    triangle_mesh: wp.array = None  # (T,) int32
    mesh_first_triangle: wp.array = None  # (M,) int32: the mesh's first row in mesh_triangles
    mesh_center: wp.array = None  # (M,) vec3 pivot at t = 0 [m]
    mesh_velocity: wp.array = None  # (M,) vec3 [m/s]
    mesh_angular_velocity: wp.array = None  # (M,) vec3 [rad/s]
    mesh_material: wp.array = None  # (M,) int32
    mesh_reach: wp.array = None  # (M,) [m]
    mesh_bvh: tuple = ()  # (M,) wp.Mesh, kept alive for mesh_ids
    mesh_ids: wp.array = None  # (M,) uint64
    ghost_start: int = 0  # scene-order index of the first ghost (warpdem.parallel); particle_count: none

    @property
    def wall_count(self) -> int:
        return int(self.wall_normal.shape[0])

    @property
    def mesh_count(self) -> int:
        return len(self.mesh_bvh)

    @property
    def vec3(self):
        return wp.types.vector(3, self.config.float_type)

    @property
    def box_length(self) -> np.ndarray:
        """Periodic lengths (1 on non-periodic axes, where it is unused) [m]."""
        return np.where(self.periodic, self.domain_hi - self.domain_lo, 1.0)


DYNAMIC_FIELDS = ("position", "velocity", "angular_velocity", "orientation", "angular_momentum")
ATTRIBUTE_FIELDS = ("radius", "material", "particle_id", "shape")


@dataclass
class State:
    """Per-particle device arrays in sorted order, shape (N,).

    ``orientation`` (quaternion, body to space), ``angular_momentum`` (space frame [kg m^2/s],
    the integrator's rotational variable) and ``shape`` (-1: sphere) have length N only when the
    scene has superquadrics, else 0. ``angular_velocity`` is kept for every particle.
    """

    position: wp.array
    velocity: wp.array
    angular_velocity: wp.array
    orientation: wp.array
    angular_momentum: wp.array
    radius: wp.array
    material: wp.array
    particle_id: wp.array
    shape: wp.array

    @classmethod
    def allocate(cls, model: Model) -> "State":
        n, dev, ft = model.particle_count, model.device, model.config.float_type
        v3 = model.vec3
        nq = n if model.config.superquadrics else 0
        return cls(
            position=wp.zeros(n, dtype=v3, device=dev),
            velocity=wp.zeros(n, dtype=v3, device=dev),
            angular_velocity=wp.zeros(n, dtype=v3, device=dev),
            orientation=wp.zeros(nq, dtype=wp.types.quaternion(ft), device=dev),
            angular_momentum=wp.zeros(nq, dtype=v3, device=dev),
            radius=wp.zeros(n, dtype=ft, device=dev),
            material=wp.zeros(n, dtype=wp.int32, device=dev),
            particle_id=wp.zeros(n, dtype=wp.int32, device=dev),
            shape=wp.zeros(nq, dtype=wp.int32, device=dev),
        )

    @classmethod
    def combine(cls, dynamic: "State", attributes: "State") -> "State":
        """A view with the dynamic arrays of one state and the attribute arrays of another."""
        return cls(**{f: getattr(dynamic, f) for f in DYNAMIC_FIELDS},
                   **{f: getattr(attributes, f) for f in ATTRIBUTE_FIELDS})


def build_model(scene: Scene, device, ghosts: int = 0, load_units=None) -> tuple[Model, State]:
    """Validate the scene and upload it; returns the Model and the initial State (scene order).
    ``ghosts``: the scene's last ``ghosts`` particles are ghosts (see Simulation); ``load_units``:
    those of the wall-load sums (default: from the scene's particles)."""
    scene.validate()
    if not 0 <= ghosts <= scene.particles.count:
        raise ValueError(f"ghosts = {ghosts}: must be in [0, {scene.particles.count}] (the scene's particle count)")
    dev = wp.get_device(device)
    ft, np_ft = FLOAT_TYPES[scene.precision]
    table = pair_table(scene)
    mats = list(scene.materials.values())
    names = list(scene.materials)
    p = scene.particles
    friction = bool((table[..., PAIR_FRICTION] > 0).any())
    superquadrics = bool(p.is_superquadric.any())
    config = KernelConfig(
        float_type=ft,
        law=scene.contact,
        rolling=scene.rolling,
        clip_normal_force=scene.clip_normal_force,
        friction=friction,
        periodic=scene.domain.periodic if scene.domain else (False, False, False),
        local_damping=scene.local_damping > 0.0,
        superquadrics=superquadrics,
        ellipsoids_only=superquadrics and all(tuple(s.exponents) == (1.0, 1.0) for s in scene.shapes),
        wall_loads=scene.specimen_walls is not None,
        deforming_cell=bool(scene.domain is not None and scene.domain.deformable),
        external_force=scene.fluid is not None,
        meshes=bool(scene.meshes),
        moving_meshes=any(m.moving for m in scene.meshes),
        one_particle_material=len(np.unique(p.material)) == 1,
        fixed_particles=bool(scene.fixed_particles().any()),
        ghosts=ghosts > 0,
    )
    if config.fixed_particles and config.deforming_cell:
        raise ValueError("fixed materials in a deformable periodic cell: a fixed particle cannot follow the "
                         "cell's deformation; fix none, or use a rigid periodic domain or walls")
    v3 = wp.types.vector(3, ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)
    lo, hi = _grid_bounds(scene)
    walls = scene.planes
    model = Model(
        device=dev,
        config=config,
        particle_count=p.count,
        ghost_start=p.count - ghosts,
        material_count=len(mats),
        pair_params=wp.array(table.astype(np_ft), dtype=params_t, device=dev),
        material_density=wp.array(np.array([m.density or 0.0 for m in mats], dtype=np_ft), dtype=ft, device=dev),
        material_fixed=wp.array(np.array([int(m.fixed) for m in mats], dtype=np.int32), dtype=wp.int32, device=dev),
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
        **_shape_table(scene, dev, ft, np_ft),
        specimen_walls=tuple(scene.specimen_walls or ()),
        wall_slot=wp.array(_wall_slots(scene), dtype=wp.int32, device=dev),
        load_units=tuple(load_units) if load_units is not None else load_units_of(scene),
        cell=wp.array(np.array([hi - lo, np.zeros(3), hi - lo], dtype=np_ft), dtype=v3, device=dev),
        **_mesh_arrays(scene, dev, ft, np_ft),
    )
    nq = p.count if superquadrics else 0
    state = State(
        position=wp.array(p.position.astype(np_ft), dtype=v3, device=dev),
        velocity=wp.array(p.velocity.astype(np_ft), dtype=v3, device=dev),
        angular_velocity=wp.array(p.angular_velocity.astype(np_ft), dtype=v3, device=dev),
        # Warp stores quaternions as (x, y, z, w); the scene as (w, x, y, z)
        orientation=wp.array(p.orientation[:nq][:, [1, 2, 3, 0]].astype(np_ft), dtype=wp.types.quaternion(ft),
                             device=dev),
        angular_momentum=wp.array(angular_momentum(scene)[:nq].astype(np_ft), dtype=v3, device=dev),
        radius=wp.array(p.radius.astype(np_ft), dtype=ft, device=dev),
        material=wp.array(p.material.astype(np.int32), dtype=wp.int32, device=dev),
        particle_id=wp.array(np.arange(p.count, dtype=np.int32), dtype=wp.int32, device=dev),
        shape=wp.array(p.shape[:nq].astype(np.int32), dtype=wp.int32, device=dev),
    )
    return model, state


def _mesh_arrays(scene: Scene, dev, ft, np_ft) -> dict:
    meshes, names = scene.meshes, scene.material_names()
    v3 = wp.types.vector(3, ft)
    corners = [m.vertices[m.triangles] for m in meshes]  # (T_m, 3, 3) each
    counts = [len(c) for c in corners]
    bvh = tuple(wp.Mesh(points=wp.array(m.vertices.astype(np.float32), dtype=wp.vec3, device=dev),
                        indices=wp.array(m.triangles.astype(np.int32).ravel(), dtype=wp.int32, device=dev))
                for m in meshes)

    def per_mesh(values, width=3):
        return wp.array(np.array(values, dtype=np_ft).reshape(-1, width), dtype=v3, device=dev)

    return dict(
        mesh_triangles=wp.array(np.concatenate(corners).astype(np_ft) if meshes else np.zeros((0, 3, 3), np_ft),
                                dtype=v3, device=dev),
        triangle_mesh=wp.array(np.repeat(np.arange(len(meshes)), counts).astype(np.int32), dtype=wp.int32, device=dev),
        mesh_first_triangle=wp.array(np.cumsum([0] + counts[:-1]).astype(np.int32)[:len(meshes)], dtype=wp.int32,
                                     device=dev),
        mesh_center=per_mesh([m.center for m in meshes]),
        mesh_velocity=per_mesh([m.velocity for m in meshes]),
        mesh_angular_velocity=per_mesh([m.angular_velocity for m in meshes]),
        mesh_material=wp.array(np.array([names.index(m.material) for m in meshes], dtype=np.int32), dtype=wp.int32,
                               device=dev),
        mesh_reach=wp.array(np.array([m.reach for m in meshes], dtype=np_ft), dtype=ft, device=dev),
        mesh_bvh=bvh,
        mesh_ids=wp.array(np.array([b.id for b in bvh], dtype=np.uint64), dtype=wp.uint64, device=dev),
    )


def _wall_slots(scene: Scene) -> np.ndarray:
    slots = np.full(max(len(scene.planes), 1), -1, dtype=np.int32)
    for slot, w in enumerate(scene.specimen_walls or ()):
        slots[w] = slot
    return slots


# Wall loads are summed in int64 fixed point: integer addition is associative, so the sum (and the
# servo that reads it) is the same bits whatever order GPU threads add in. One count is 2^-40 of
# a force scale E r_max^2 (the force of an overlap ~ r): contact forces resolved to ~1e-12 of it,
# sums to 2^23 of it, far above any wall load of a granular specimen.
LOAD_FRACTION_BITS = 40


def load_units_of(scene: Scene) -> tuple[float, float, float]:
    """(force [N], stiffness [N/m], damping [N s/m]) of one count of the wall-load sums for the
    scene's particles (the largest radius and stiffest material set them)."""
    p = scene.particles
    r = float(p.radius.max())
    mats = [scene.materials[n] for n in np.array(scene.material_names())[np.unique(p.material)]]
    modulus = max(max(m.young or 0.0, (m.normal_stiffness or 0.0) / r) for m in mats)
    force = modulus * r * r * 2.0**-LOAD_FRACTION_BITS
    density = max(m.density or 0.0 for m in mats)
    time = r * np.sqrt(density / modulus)  # the contact time scale: damping ~ force / speed
    return force, force / r, force * time / r


def _shape_table(scene: Scene, dev, ft, np_ft) -> dict:
    shapes = scene.shapes
    v3 = wp.types.vector(3, ft)

    def table(rows, width):
        return np.array(rows, dtype=np_ft).reshape(-1, width)

    return dict(
        shape_half_axes=wp.array(table([s.half_axes for s in shapes], 3), dtype=v3, device=dev),
        shape_exponents=wp.array(table([(*s.exponents, 0.0) for s in shapes], 3), dtype=v3, device=dev),
        shape_volume=wp.array(table([sq.volume(*s.half_axes, *s.exponents) for s in shapes], 1)[:, 0], dtype=ft,
                              device=dev),
        shape_inertia=wp.array(table([sq.principal_inertia(*s.half_axes, *s.exponents, density=1.0)
                                      for s in shapes], 3), dtype=v3, device=dev),
    )


def _grid_bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Box covered by the cell grid [m]: the domain if set, else the particles' bounding box grown
    to the axis-aligned planes around it. Particles outside still work (they share edge cells)."""
    if scene.domain is not None:
        return np.array(scene.domain.lo, dtype=np.float64), np.array(scene.domain.hi, dtype=np.float64)
    x = scene.particles.position
    r = float(scene.particles.radius.max())
    lo, hi = x.min(axis=0) - 2 * r, x.max(axis=0) + 2 * r
    for m in scene.meshes:  # a mesh's box at t = 0 (particles leaving it share the edge cells)
        lo, hi = np.minimum(lo, m.vertices.min(axis=0)), np.maximum(hi, m.vertices.max(axis=0))
    for w in scene.planes:
        n = np.asarray(w.normal)
        axis = int(np.argmax(np.abs(n)))
        if abs(n[axis]) > 1 - 1e-12:
            if n[axis] > 0:
                lo[axis] = min(lo[axis], w.point[axis])
            else:
                hi[axis] = max(hi[axis], w.point[axis])
    return lo, hi
