"""Kernel arguments in named groups: one ``wp.struct`` per concern and precision, so that a
kernel takes a handful of groups and a launch names them (no positional list to keep in order).

Each group says whether a kernel reads it, writes it, or both (``in``, ``out``, ``in/out``):

=================== ======= ===========================================================
group               kind    holds
=================== ======= ===========================================================
ParticleState       in|out  one parity's motion: position, velocity, angular velocity,
                            orientation, angular momentum, and the packed copies the
                            tuning reads (``in``: this step's; ``out``: the next step's)
ParticleAttributes  in      radius, material, scene id, shape (-1: sphere)
Neighbors           in/out  the neighbour list's rows, their springs and warm starts
                            (updated in place), the superquadric pass's forces, the
                            contact masks, the reference positions of the skin test
Walls               in/out  planes (origin, normal, velocity, material, specimen slot) and
                            their per-particle springs and masks (updated in place); the
                            rows past the planes' hold the mesh contacts' history slots
Meshes              in      triangle-mesh walls: candidates, triangles, rigid motion
Materials           in      pair parameters, densities, fixed flags
Shapes              in      superquadric shape table (empty without superquadrics)
Domain              in      the grid origin, periodic lengths, the cell's lengths and rates
Settings            in      gravity, time step, step clock, damping, pore-fluid force, the
                            rebuild triggers, the first ghost
StepOutputs         out     specimen wall loads and cell loads (fixed point / per particle),
                            the status word and the rebuild flag
Reports             out     per entry, wall and mesh candidate: the contact the next step
                            applies (evaluate_contacts only)
=================== ======= ===========================================================

Builders (``*_group``) fill a group from the engine's objects; the host keeps the groups of a
recorded launch, so they are rebuilt only when an array is reallocated.

The superquadric pair pass (shapes/superquadric/pair_pass.py) keeps its array arguments: the same
functions behind group arguments compile on CUDA (sm_90) to a solve whose forces differ in
round-off from the array version's (after one step from a settled bed of 1e5 ellipsoids, 1.1e6
of 1e7 force components, by up to 5e-5 of the largest: the iterative solve amplifies a changed
multiply-add contraction), while the step kernel with groups is bitwise the array version's
(docs/performance.md). Bitwise continuity won over the shorter signature there.
"""


import functools
from collections import namedtuple

import warp as wp

from warpdem.constants import PAIR_PARAM_COUNT

KernelGroups = namedtuple("KernelGroups", "ParticleState ParticleAttributes Neighbors Walls Meshes Materials Shapes "
                                          "Domain Settings StepOutputs Reports")


@functools.cache
def kernel_groups(ft) -> KernelGroups:
    """The groups' struct types for one float type (wp.float32 or wp.float64)."""
    return KernelGroups(*_particle_groups(ft), *_scene_groups(ft), *_output_groups(ft))


def _particle_groups(ft):
    vec3 = wp.types.vector(3, ft)
    vec4 = wp.types.vector(4, ft)
    quat = wp.types.quaternion(ft)

    @wp.struct
    class ParticleState:
        position: wp.array(dtype=vec3)  # [m]
        velocity: wp.array(dtype=vec3)  # half-step [m/s]
        angular_velocity: wp.array(dtype=vec3)  # [rad/s]
        orientation: wp.array(dtype=quat)  # body to space (superquadrics, else empty)
        angular_momentum: wp.array(dtype=vec3)  # space frame [kg m^2/s] (superquadrics, else empty)
        packed: wp.array(dtype=vec4)  # (x, y, z, r) where the tuning packs them (engine/tuning.py)
        motion: wp.array(dtype=vec4)  # (v, w) as two 4-vectors a particle, likewise

    @wp.struct
    class ParticleAttributes:
        radius: wp.array(dtype=ft)  # [m]; bounding radius of a superquadric
        material: wp.array(dtype=wp.int32)
        particle_id: wp.array(dtype=wp.int32)  # scene order
        shape: wp.array(dtype=wp.int32)  # row of the shape table, -1: sphere

    @wp.struct
    class Neighbors:
        count: wp.array(dtype=wp.int32)  # (N,) entries of each row
        neighbor: wp.array2d(dtype=wp.int32)  # (capacity, N) partner per entry
        row_key: wp.array(dtype=wp.int32)  # by scene id: the id in the whole scene (canonical pair order)
        spring: wp.array2d(dtype=vec3)  # (capacity, N) tangential history [m]
        warm_start: wp.array2d(dtype=vec3)  # superquadric contact points of the last step
        pair_force: wp.array2d(dtype=vec3)  # the superquadric pass's force on the row's particle [N]
        pair_torque: wp.array2d(dtype=vec3)  # and torque [N m]
        pair_gap: wp.array2d(dtype=ft)  # the pass's lower bound of a pair's distance [m] (0: solve)
        contact_mask: wp.array(dtype=wp.uint32)  # entries whose spring may be non-zero (contact/masks.py)
        reference_position: wp.array(dtype=vec3)  # positions at the last rebuild [m]

    return ParticleState, ParticleAttributes, Neighbors


def _scene_groups(ft):
    vec3 = wp.types.vector(3, ft)
    params_t = wp.types.vector(PAIR_PARAM_COUNT, ft)

    @wp.struct
    class Walls:
        origin: wp.array(dtype=vec3)  # plane point at t = 0 [m]
        normal: wp.array(dtype=vec3)  # unit, into the particle side
        velocity: wp.array(dtype=vec3)  # [m/s]
        material: wp.array(dtype=wp.int32)
        slot: wp.array(dtype=wp.int32)  # specimen box wall 0..5, -1: none
        spring: wp.array2d(dtype=vec3)  # (W + 2 MESH_SLOTS, N): plane springs, then mesh history slots
        contact_mask: wp.array(dtype=wp.uint32)  # planes whose spring may be non-zero

    @wp.struct
    class Meshes:
        candidate_count: wp.array(dtype=wp.int32)  # (N,)
        candidate: wp.array2d(dtype=wp.int32)  # (capacity, N) triangle rows
        triangles: wp.array2d(dtype=vec3)  # (T, 3) corners in the body frame at t = 0 [m]
        triangle_mesh: wp.array(dtype=wp.int32)  # (T,)
        center: wp.array(dtype=vec3)  # (M,) pivot at t = 0 [m]
        velocity: wp.array(dtype=vec3)  # [m/s]
        angular_velocity: wp.array(dtype=vec3)  # [rad/s]
        material: wp.array(dtype=wp.int32)
        reach: wp.array(dtype=ft)  # largest corner distance from the pivot [m]
        rebuild_time: wp.array(dtype=wp.float64)  # the candidates' time [s]

    @wp.struct
    class Materials:
        pair_params: wp.array2d(dtype=params_t)  # (M, M) (constants.PAIR_* columns)
        density: wp.array(dtype=ft)  # [kg/m^3]
        fixed: wp.array(dtype=wp.int32)  # 1: its particles never move

    @wp.struct
    class Shapes:
        half_axes: wp.array(dtype=vec3)  # (S,) [m]
        exponents: wp.array(dtype=vec3)  # (eps1, eps2, 0)
        volume: wp.array(dtype=ft)  # [m^3]
        inertia: wp.array(dtype=vec3)  # principal moments per unit density [m^5]

    @wp.struct
    class Domain:
        lo: vec3  # grid origin [m]
        box_length: vec3  # periodic lengths at the start (1 on other axes) [m]
        cell: wp.array(dtype=vec3)  # (3,) a deforming cell's lengths, rates, lengths at the last rebuild
        reach: ft  # interaction range 2 r_max + skin [m]

    @wp.struct
    class Settings:
        gravity: vec3  # [m/s^2]
        dt: ft  # [s]
        clock: wp.array(dtype=wp.float64)  # the block's first step: t = (clock + block_step) dt
        alpha_local: ft  # local (Cundall) damping
        external_force: wp.array(dtype=vec3)  # by scene id [N] (the pore fluid's)
        half_skin_squared: ft  # rebuild when a particle moved further (squared) [m^2]; < 0: every step
        mesh_trigger: ft  # rebuild when a mesh moved further [m]
        ghost_start: int  # first scene id of another rank's particles
        inverse_load_units: wp.vec3d  # counts per (N, N/m, N s/m) of the wall loads

    return Walls, Meshes, Materials, Shapes, Domain, Settings


def _output_groups(ft):
    vec3 = wp.types.vector(3, ft)

    @wp.struct
    class StepOutputs:
        wall_load: wp.array2d(dtype=wp.int64)  # (6, 4) fixed-point sums on the specimen walls
        cell_load: wp.array2d(dtype=vec3)  # (3, N) stress, stiffness, damping parts per particle
        status: wp.array(dtype=wp.int32)  # engine/status.py
        rebuild_flag: wp.array(dtype=wp.int32)  # 1: rebuild before the next step

    @wp.struct
    class Reports:
        contact_overlap: wp.array2d(dtype=ft)  # per entry [m]; 0: no contact
        contact_normal: wp.array2d(dtype=vec3)
        contact_normal_force: wp.array2d(dtype=ft)  # [N]
        contact_tangential_force: wp.array2d(dtype=vec3)  # [N]
        contact_lever: wp.array2d(dtype=vec3)  # contact point - centre [m]
        contact_evaluations: wp.array2d(dtype=wp.int32)  # superquadric solver work (< 0: not converged)
        wall_overlap: wp.array2d(dtype=ft)  # per plane
        wall_normal_force: wp.array2d(dtype=ft)
        wall_tangential_force: wp.array2d(dtype=vec3)
        wall_lever: wp.array2d(dtype=vec3)
        mesh_overlap: wp.array2d(dtype=ft)  # per mesh candidate
        mesh_normal: wp.array2d(dtype=vec3)
        mesh_normal_force: wp.array2d(dtype=ft)
        mesh_tangential_force: wp.array2d(dtype=vec3)
        mesh_lever: wp.array2d(dtype=vec3)
        mesh_torque: wp.array2d(dtype=vec3)  # torque on the particle (rolling resistance) [N m]

    return StepOutputs, Reports


def _filled(struct_type, **fields):
    group = struct_type()
    for name, value in fields.items():
        setattr(group, name, value)
    return group


def state_group(model, state, packed, motion):
    """ParticleState of one parity (``packed``, ``motion``: its packed copies)."""
    G = kernel_groups(model.config.float_type)
    return _filled(G.ParticleState, position=state.position, velocity=state.velocity,
                   angular_velocity=state.angular_velocity, orientation=state.orientation,
                   angular_momentum=state.angular_momentum, packed=packed, motion=motion)


def attribute_group(model, state):
    G = kernel_groups(model.config.float_type)
    return _filled(G.ParticleAttributes, radius=state.radius, material=state.material,
                   particle_id=state.particle_id, shape=state.shape)


def neighbor_group(model, nl):
    G = kernel_groups(model.config.float_type)
    return _filled(G.Neighbors, count=nl.count, neighbor=nl.neighbor, row_key=nl.row_key, spring=nl.spring,
                   warm_start=nl.warm_start, pair_force=nl.pair_force, pair_torque=nl.pair_torque,
                   pair_gap=nl.pair_gap, contact_mask=nl.contact_mask, reference_position=nl.reference_position)


def wall_group(model, nl):
    G = kernel_groups(model.config.float_type)
    return _filled(G.Walls, origin=model.wall_origin, normal=model.wall_normal, velocity=model.wall_velocity,
                   material=model.wall_material, slot=model.wall_slot, spring=nl.wall_spring,
                   contact_mask=nl.wall_contact_mask)


def mesh_group(model, nl):
    G = kernel_groups(model.config.float_type)
    return _filled(G.Meshes, candidate_count=nl.mesh_candidate_count, candidate=nl.mesh_candidate,
                   triangles=model.mesh_triangles, triangle_mesh=model.triangle_mesh, center=model.mesh_center,
                   velocity=model.mesh_velocity, angular_velocity=model.mesh_angular_velocity,
                   material=model.mesh_material, reach=model.mesh_reach, rebuild_time=nl.mesh_rebuild_time)


def material_group(model):
    G = kernel_groups(model.config.float_type)
    return _filled(G.Materials, pair_params=model.pair_params, density=model.material_density,
                   fixed=model.material_fixed)


def shape_group(model):
    G = kernel_groups(model.config.float_type)
    return _filled(G.Shapes, half_axes=model.shape_half_axes, exponents=model.shape_exponents,
                   volume=model.shape_volume, inertia=model.shape_inertia)


def domain_group(model, reach: float):
    G = kernel_groups(model.config.float_type)
    v3, ft = model.vec3, model.config.float_type
    return _filled(G.Domain, lo=v3(*model.domain_lo), box_length=v3(*model.box_length), cell=model.cell,
                   reach=ft(reach))


def settings_group(model, dt: float, clock, external_force, half_skin_squared: float = -1.0,
                   mesh_trigger: float = 0.0, inverse_load_units=(0.0, 0.0, 0.0)):
    G = kernel_groups(model.config.float_type)
    v3, ft = model.vec3, model.config.float_type
    return _filled(G.Settings, gravity=v3(*model.gravity), dt=ft(dt), clock=clock, alpha_local=ft(model.local_damping),
                   external_force=external_force, half_skin_squared=ft(half_skin_squared),
                   mesh_trigger=ft(mesh_trigger), ghost_start=int(model.ghost_start),
                   inverse_load_units=wp.vec3d(*inverse_load_units))


def step_output_group(model, wall_load, cell_load, status, rebuild_flag):
    G = kernel_groups(model.config.float_type)
    return _filled(G.StepOutputs, wall_load=wall_load, cell_load=cell_load, status=status, rebuild_flag=rebuild_flag)


def by_name(kernel, named: dict) -> list:
    """A launch's inputs in ``kernel``'s argument order, each taken from ``{argument name:
    value}`` by its name (a launch names its groups rather than keeping a positional list in
    order; names the kernel does not take are left out; a missing one raises)."""
    names = [arg.label for arg in kernel.adj.args]
    missing = [name for name in names if name not in named]
    if missing:
        raise TypeError(f"{kernel.key}: no value for argument(s) {missing}")
    return [named[name] for name in names]


def report_group(model, **arrays):
    """Reports with the arrays given (the others left empty)."""
    return _filled(kernel_groups(model.config.float_type).Reports, **arrays)


__all__ = ["KernelGroups", "kernel_groups", "state_group", "attribute_group", "neighbor_group", "wall_group",
           "mesh_group", "material_group", "shape_group", "domain_group", "settings_group", "step_output_group",
           "report_group", "by_name"]
