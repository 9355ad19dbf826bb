"""The scene: everything a run needs, described on the host in SI units.

A :class:`Scene` holds materials, particles, walls, the domain and the physics options. It is plain
Python and NumPy (nothing touches a device) and is validated as it is built: each error names the
field, the value, the allowed range and the unit. :class:`warpdem.Simulation` turns it into device
arrays. The same schema is read from TOML by :meth:`Scene.from_toml` (see ``docs/scene.md``).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from warpdem.contact.law import LAWS, law_of
from warpdem.errors import check_choice, check_flag, check_positive, check_range, check_vector3, check_vectors
from warpdem.scene.entities import (Domain, Material, MeshWall, PairOverride, Particles, Plane,  # noqa: F401
                                    SuperquadricShape)
from warpdem.scene.clump_scene import ClumpDescription
from warpdem.scene.fluid_spec import make_fluid_spec
from warpdem.scene.particle_checks import initial_motion, per_particle, unit_quaternions
from warpdem.shapes.superquadric import shape as sq
from warpdem.walls.mesh.io import load_mesh, mesh_from_arrays, placement_matrix

CONTACT_LAWS = tuple(LAWS)  # the registered laws (warpdem.contact.law)
ROLLING_MODELS = ("none", "constant_torque")
PRECISIONS = ("float32", "float64")


class Scene(ClumpDescription):
    """A DEM scene: materials, spheres, planes, domain and physics options.

    Args:
        gravity: acceleration of gravity [m/s^2], 3-vector.
        contact: ``"hertz_mindlin"`` (Hertz normal, Mindlin no-slip tangential, Tsuji-type damping)
            or ``"linear"`` (spring-dashpot with stiffnesses from the materials).
        precision: ``"float32"`` (default) or ``"float64"`` for every device quantity.
        rolling: ``"none"`` or ``"constant_torque"`` (torque mu_r R* Fn opposing relative rolling).
        local_damping: Cundall local (non-viscous) damping coefficient in [0, 1); 0 is physical.
        clip_normal_force: clip the total normal force at zero (no attraction at the end of a
            damped contact). The physical default; it makes the effective restitution somewhat
            higher than the requested one for strong damping (see ``docs/physics.md``).
    """

    def __init__(
        self,
        gravity=(0.0, 0.0, -9.81),
        contact: str = "hertz_mindlin",
        precision: str = "float32",
        rolling: str = "none",
        local_damping: float = 0.0,
        clip_normal_force: bool = True,
    ):
        self.gravity = check_vector3("gravity", gravity, "m/s^2")
        self.contact = check_choice("contact", contact, CONTACT_LAWS)
        self.precision = check_choice("precision", precision, PRECISIONS)
        self.rolling = check_choice("rolling", rolling, ROLLING_MODELS)
        self.local_damping = check_range("local_damping", local_damping, 0.0, 1.0, "-", hi_open=True)
        self.clip_normal_force = check_flag("clip_normal_force", clip_normal_force)
        self.materials: dict[str, Material] = {}
        self.pairs: dict[tuple[str, str], PairOverride] = {}
        self.particles = Particles()
        self.shapes: list[SuperquadricShape] = []  # indexed by Particles.shape
        self.planes: list[Plane] = []
        self.meshes: list[MeshWall] = []  # triangle-mesh walls (add_mesh)
        self.specimen_walls: list[int] | None = None  # the six walls of the specimen box, if any
        self.domain: Domain | None = None
        self.source_text: str | None = None  # the TOML text, when read from a file
        self.source_dir: Path | None = None  # the directory its relative file paths resolve against
        self.run_settings: dict = {}  # [run] table of a scene file (used by the CLI)
        self.output_settings: dict = {}  # [output] table of a scene file
        self.stages: list[dict] = []  # [[stages]] of a scene file: an element-test workflow (stages.py)
        self.fluid = None  # a FluidSpec (add_fluid): the pore fluid of a coupled CFD-DEM run
        self.clump_templates: dict = {}  # name -> ClumpTemplate (add_clump_template; scene/clump_scene.py)
        self.clumps: list = []  # ClumpSet per add_clumps call

    # ------------------------------------------------------------------ materials
    def add_material(
        self,
        name: str,
        density: float | None = None,
        young: float | None = None,
        poisson: float | None = None,
        friction: float = 0.5,
        restitution: float = 0.5,
        rolling_friction: float = 0.0,
        normal_stiffness: float | None = None,
        stiffness_ratio: float = 2.0 / 3.0,
        fixed: bool = False,
    ) -> Material:
        """Add a material; see :class:`Material` for the meaning and unit of each field."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"material name = {name!r}: must be a non-empty string")
        if name in self.materials:
            raise ValueError(f"material name = {name!r}: already defined")
        f = f"material {name!r}"
        mat = Material(
            name=name,
            density=None if density is None else check_positive(f"{f} density", density, "kg/m^3"),
            young=None if young is None else check_positive(f"{f} young", young, "Pa"),
            poisson=None if poisson is None else check_range(f"{f} poisson", poisson, -1.0, 0.5, "-", True, True),
            friction=_check_friction(f"{f} friction", friction),
            restitution=check_range(f"{f} restitution", restitution, 0.0, 1.0, "-", lo_open=True),
            rolling_friction=_check_friction(f"{f} rolling_friction", rolling_friction),
            normal_stiffness=None
            if normal_stiffness is None
            else check_positive(f"{f} normal_stiffness", normal_stiffness, "N/m"),
            stiffness_ratio=check_positive(f"{f} stiffness_ratio", stiffness_ratio, "-"),
            fixed=check_flag(f"{f} fixed", fixed),
        )
        if not 0.66 <= mat.stiffness_ratio <= 1.0:
            warnings.warn(
                f"{f} stiffness_ratio = {mat.stiffness_ratio}: outside 0.66-1.0, the kt/kn range "
                "recommended for soils",
                stacklevel=2,
            )
        self.materials[name] = mat
        return mat

    def set_pair(
        self,
        material_a: str,
        material_b: str,
        friction: float | None = None,
        restitution: float | None = None,
        rolling_friction: float | None = None,
        normal_stiffness: float | None = None,
    ) -> None:
        """Override the mixed contact parameters between two materials (order does not matter)."""
        for m in (material_a, material_b):
            self._material_index(m, "set_pair material")
        f = f"pair ({material_a!r}, {material_b!r})"
        self.pairs[_pair_key(material_a, material_b)] = PairOverride(
            friction=None if friction is None else _check_friction(f"{f} friction", friction),
            restitution=None
            if restitution is None
            else check_range(f"{f} restitution", restitution, 0.0, 1.0, "-", lo_open=True),
            rolling_friction=None
            if rolling_friction is None
            else _check_friction(f"{f} rolling_friction", rolling_friction),
            normal_stiffness=None
            if normal_stiffness is None
            else check_positive(f"{f} normal_stiffness", normal_stiffness, "N/m"),
        )

    # ------------------------------------------------------------------ particles
    def add_spheres(self, positions, radii, material: str, velocities=None, angular_velocities=None) -> np.ndarray:
        """Add spheres; returns their particle ids.

        Args:
            positions: centres, shape (N, 3) [m].
            radii: one radius or shape (N,) [m].
            material: name of a material added before, with a density.
            velocities, angular_velocities: shape (N, 3) [m/s], [rad/s]; default zero.
        """
        mat_index = self._particle_material(material, "add_spheres material")
        pos = check_vectors("add_spheres positions", positions, None, "m")
        n = pos.shape[0]
        r = np.asarray(radii, dtype=np.float64)
        if r.ndim == 0:
            r = np.full(n, float(r))
        if r.shape != (n,):
            raise ValueError(f"add_spheres radii: expected a number or shape ({n},) [m], got shape {r.shape}")
        bad = ~(np.isfinite(r) & (r > 0))
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(f"add_spheres radii[{k}] = {r[k]}: must be a finite number > 0 [m]")
        vel, ang = initial_motion("add_spheres", velocities, angular_velocities, n)
        return self.particles.append(pos, vel, ang, r, np.full(n, mat_index), np.full(n, -1),
                                     np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))

    def add_superquadrics(self, positions, half_axes, exponents=None, material: str = None, orientations=None,
                          velocities=None, angular_velocities=None, blockiness=None) -> np.ndarray:
        """Add superquadric particles; returns their particle ids.

        Args:
            positions: centres, shape (N, 3) [m].
            half_axes: (a, b, c) for all, or shape (N, 3) [m], along the body x, y, z axes.
            exponents: (eps1, eps2) for all, or shape (N, 2) [-], in
                (|x/a|^(2/eps2) + |y/b|^(2/eps2))^(eps2/eps1) + |z/c|^(2/eps1) = 1; each in [0.1, 1]
                (1: ellipsoid, towards 0.1: a box with rounded edges).
            blockiness: instead of ``exponents``, (n1, n2) = (2/eps1, 2/eps2) (LIGGGHTS' convention),
                each in [2, 20].
            material: name of a material with a density.
            orientations: unit quaternions (w, x, y, z), body to space, shape (N, 4); default identity.
            velocities, angular_velocities: shape (N, 3) [m/s], [rad/s]; default zero.
        """

        mat_index = self._particle_material(material, "add_superquadrics material")
        pos = check_vectors("add_superquadrics positions", positions, None, "m")
        n = pos.shape[0]
        axes = per_particle("add_superquadrics half_axes", half_axes, n, 3, "m")
        bad = ~(axes > 0).all(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(f"add_superquadrics half_axes[{k}] = {axes[k].tolist()}: must be > 0 [m]")
        if (exponents is None) == (blockiness is None):
            raise ValueError("add_superquadrics: give exactly one of exponents (eps1, eps2) or blockiness (n1, n2)")
        if exponents is None:
            block = per_particle("add_superquadrics blockiness", blockiness, n, 2, "-")
            if (block <= 0).any():
                raise ValueError(f"add_superquadrics blockiness = {block[np.argmax((block <= 0).any(1))].tolist()}: "
                                 "must be > 0")
            eps = 2.0 / block
        else:
            eps = per_particle("add_superquadrics exponents", exponents, n, 2, "-")
        rows, inverse = np.unique(np.concatenate([axes, eps], axis=1), axis=0, return_inverse=True)
        for row in rows:
            sq.check_exponents("add_superquadrics exponents", *row[3:])
        quat = unit_quaternions("add_superquadrics orientations", orientations, n)
        vel, ang = initial_motion("add_superquadrics", velocities, angular_velocities, n)
        known = {shape: k for k, shape in enumerate(self.shapes)}
        row_shape, row_bound = np.empty(len(rows), dtype=np.int32), np.empty(len(rows))
        for k, row in enumerate(rows):
            shape = SuperquadricShape(tuple(float(v) for v in row[:3]), (float(row[3]), float(row[4])))
            if shape not in known:
                known[shape] = len(self.shapes)
                self.shapes.append(shape)
            row_shape[k] = known[shape]
            row_bound[k] = sq.bounding_radius(*shape.half_axes, *shape.exponents)
        inverse = inverse.reshape(-1)
        shape_index, bound = row_shape[inverse], row_bound[inverse]
        return self.particles.append(pos, vel, ang, bound, np.full(n, mat_index), shape_index, quat)

    # ------------------------------------------------------------------ walls and domain
    def add_plane(self, point, normal, material: str, velocity=(0.0, 0.0, 0.0)) -> int:
        """Add a rigid plane through ``point`` [m]; particles stay on the side ``normal`` points to.

        ``velocity`` [m/s] moves the plane at a constant rate. Returns the wall index.
        """
        self._material_index(material, "add_plane material")
        n = np.asarray(check_vector3("add_plane normal", normal, "-"))
        length = float(np.linalg.norm(n))
        if length < 1e-12:
            raise ValueError(f"add_plane normal = {tuple(n)}: must be a non-zero vector")
        self.planes.append(
            Plane(
                point=check_vector3("add_plane point", point, "m"),
                normal=tuple(float(c) for c in n / length),
                material=material,
                velocity=check_vector3("add_plane velocity", velocity, "m/s"),
            )
        )
        return len(self.planes) - 1

    def add_mesh(self, source, material: str, transform=None, velocity=(0.0, 0.0, 0.0),
                 angular_velocity=(0.0, 0.0, 0.0), center=None, triangles=None, name: str | None = None) -> int:
        """Add a rigid triangle-mesh wall; returns its mesh index.

        Args:
            source: a mesh file meshio reads (STL, OBJ, PLY, VTU, ...; quads are split), or a
                vertex array (V, 3) [m] with ``triangles`` (T, 3) vertex indices.
            material: the wall's material name.
            transform: a 4x4 placement matrix, or a dict ``{scale, rotation, translation}``
                (rotation: a quaternion (w, x, y, z) or a 3x3 matrix; see
                :func:`warpdem.mesh.placement_matrix`), applied to the file's coordinates.
            velocity: [m/s], angular_velocity: [rad/s], constant; the mesh turns about ``center``
                [m] (default: the centre of its bounding box), which moves at ``velocity``.

        Both sides of every triangle push particles out (a surface, not a closed solid: a
        particle that crossed a triangle stays on its far side). Contacts resolve face, edge and
        corner touches, one contact per touch, for spheres and superquadrics (``docs/physics.md``).
        """

        self._material_index(material, "add_mesh material")
        if isinstance(transform, dict):
            unknown = sorted(set(transform) - {"scale", "rotation", "translation"})
            if unknown:
                raise ValueError(f"add_mesh transform: unknown key(s) {', '.join(unknown)}; "
                                 "valid keys are scale, rotation, translation")
            transform = placement_matrix(**transform)
        if triangles is None:
            mesh = load_mesh(source, transform=transform)
        else:
            mesh = mesh_from_arrays(source, triangles, name=name or f"mesh {len(self.meshes)}", transform=transform)
        if center is None:
            center = 0.5 * (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0))
        self.meshes.append(MeshWall(
            name=name or mesh.name, vertices=mesh.vertices, triangles=mesh.triangles.astype(np.int64),
            material=material, velocity=check_vector3("add_mesh velocity", velocity, "m/s"),
            angular_velocity=check_vector3("add_mesh angular_velocity", angular_velocity, "rad/s"),
            center=check_vector3("add_mesh center", center, "m"),
        ))
        return len(self.meshes) - 1

    def add_box(self, lo, hi, material: str, specimen: bool = False) -> list[int]:
        """Add the six inward-facing planes of the box [lo, hi] [m]; returns their wall indices
        in the order -x, +x, -y, +y, -z, +z.

        ``specimen=True`` makes it the specimen box of an element test: its walls can then be
        stress- or strain-controlled during the run (``Simulation.specimen``), and the step
        reports their loads (one box per scene)."""
        lo_v, hi_v = _check_box("add_box", lo, hi)
        if specimen and self.specimen_walls is not None:
            raise ValueError("add_box specimen=True: the scene already has a specimen box (one per scene)")
        walls = []
        for axis in range(3):
            n = [0.0, 0.0, 0.0]
            n[axis] = 1.0
            walls.append(self.add_plane(lo_v, n, material))
            n[axis] = -1.0
            walls.append(self.add_plane(hi_v, n, material))
        if specimen:
            self.specimen_walls = walls
        return walls

    def scale_radii(self, factor: float) -> float:
        """Multiply every sphere's radius by ``factor`` [-] (a specimen grown in place; spheres
        only: a superquadric's shape is tabled). Returns the checked factor; a running
        Simulation's ``scale_radii`` does this and then follows on the device."""
        factor = check_positive("scale_radii factor", factor, "-")
        if self.particles.is_superquadric.any():
            raise ValueError("scale_radii: superquadric scenes cannot grow in place (their shapes are tabled); "
                             "compress them with a specimen box instead")
        self.particles.radius = self.particles.radius * factor
        return factor

    def set_domain(self, lo, hi, periodic=(False, False, False), deformable: bool = False) -> None:
        """Set the simulation box [lo, hi] [m]; ``periodic`` axes wrap around.

        ``deformable=True`` (all three axes periodic, spheres, no walls) makes it a periodic cell
        whose lengths can be stress- or strain-controlled during the run (``Simulation.specimen``):
        the element test without wall effects."""
        lo_v, hi_v = _check_box("set_domain", lo, hi)
        if isinstance(periodic, (str, bool, np.bool_)) or len(periodic) != 3:
            raise ValueError(f"set_domain periodic = {periodic!r}: must be three true/false values (x, y, z)")
        per = tuple(check_flag(f"set_domain periodic[{a}]", p) for a, p in enumerate(periodic))
        if len(per) != 3:
            raise ValueError(f"set_domain periodic = {periodic!r}: expected three booleans")
        if deformable and not all(per):
            raise ValueError("set_domain deformable=True: the cell must be periodic along all three axes")
        self.domain = Domain(lo=lo_v, hi=hi_v, periodic=per, deformable=check_flag("set_domain deformable", deformable))

    def add_fluid(self, density: float = 1000.0, viscosity: float = 1.0e-3, lo=None, hi=None, cells=None,
                  boundaries=None, drag_law: str = "di_felice", coupling_interval: int = 50, precision=None,
                  two_way: bool = True, advection: bool = True, tolerance=None, devices: int = 1,
                  smoothing_length=None) -> None:
        """Saturate the scene with a pore fluid on a uniform grid (unresolved CFD-DEM, ``coupling``).

        Args:
            density [kg/m^3], viscosity [Pa s]: the fluid's (defaults: water at 20 C).
            lo, hi: the fluid box [m] (default: the domain's); cells: cells per axis (3 ints).
                Cells should span about 3-5 particle diameters (a warning below 2).
            boundaries: side (``"x-"`` ... ``"z+"``) -> kind, or a dict with ``kind``
                (``"pressure"`` [Pa] excess pore pressure, ``"velocity"`` [m/s] superficial,
                along +axis, ``"wall"``, ``"periodic"``), ``value`` and ``rate`` (per second, a
                ramp). Unnamed sides are walls. A fluid-periodic axis must be periodic in the domain.
            drag_law: ``"di_felice"``, ``"ergun_wen_yu"`` or ``"beetstra"`` (:mod:`coupling.drag`).
            coupling_interval: DEM steps per fluid step (the fluid is frozen in between).
            precision: the fluid's float type (default: the scene's); float64 needs JAX's x64 mode.
            two_way: the fluid feels the particles (False: a one-way test of the particle side).
            advection: include the fluid's inertia term rho u.grad u.
            tolerance: relative residual of the pressure solve (default 1e-10 in float64, 1e-5 in float32).
            devices: split the grid over this many JAX devices of the process (GPUs, or CPU devices
                with XLA_FLAGS=--xla_force_host_platform_device_count=K), in slabs along the axis
                with the most cells that the count divides (:mod:`coupling.sharding`).
            smoothing_length: bandwidth b [m] of the porosity's diffusion smoothing
                (:mod:`coupling.smoothing`: a Gaussian kernel exp(-r^2/b^2), the same on any grid;
                a few particle diameters); None: the cells' own porosity.
        """

        if lo is None or hi is None:
            if self.domain is None:
                raise ValueError("add_fluid lo/hi = None: give the fluid box, or call set_domain first")
            lo = self.domain.lo if lo is None else lo
            hi = self.domain.hi if hi is None else hi
        if cells is None:
            raise ValueError("add_fluid cells = None: give the cells per axis (3 integers; cells of 3-5 diameters)")
        self.fluid = make_fluid_spec(density, viscosity, lo, hi, cells, boundaries, drag_law, coupling_interval,
                                     precision, two_way, advection, tolerance, devices, smoothing_length)

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Checks that need the whole scene: materials complete for the law, particles inside."""
        if self.particles.count == 0:
            raise ValueError("scene has no particles: add some with add_spheres")
        if self.domain is not None and self.domain.deformable:
            if self.planes:
                raise ValueError("a deformable periodic cell has no walls: remove the planes (or use a specimen box)")
            if self.particles.is_superquadric.any():
                raise ValueError("a deformable periodic cell holds spheres only (superquadrics: use a specimen box)")
        if self.meshes:
            if self.domain is not None and any(self.domain.periodic):
                raise ValueError("mesh walls in a periodic domain are not supported (a mesh would not meet the "
                                 "particles' images across the seam); use a non-periodic domain")
        used = set(self.particles.material.tolist()) | {self._material_index(w.material, "")
                                                        for w in [*self.planes, *self.meshes]}
        names = list(self.materials)
        for k in sorted(used):
            m = self.materials[names[k]]
            law = law_of(self.contact)
            for fld, unit in law.material_fields:
                if getattr(m, fld) is None:
                    raise ValueError(f"material {m.name!r} {fld} = None: contact={law.name!r} needs it [{unit}]")
        x = self.particles.position
        for w, plane in enumerate(self.planes):
            dist = (x - np.asarray(plane.point)) @ np.asarray(plane.normal)
            if (dist <= 0).any():
                k = int(np.argmin(dist))
                raise ValueError(
                    f"particle {k} at {x[k].tolist()} [m] lies outside wall {w} "
                    f"(point {plane.point}, normal {plane.normal}): {int((dist <= 0).sum())} particles "
                    "are on the wrong side; walls keep particles on the side their normal points to"
                )
        if self.fluid is not None:
            self._validate_fluid()
        if self.domain is not None:
            lo, hi = np.asarray(self.domain.lo), np.asarray(self.domain.hi)
            out = ((x < lo) | (x > hi)).any(axis=1)
            if out.any():
                k = int(np.argmax(out))
                raise ValueError(
                    f"particle {k} at {x[k].tolist()} [m] lies outside the domain [{self.domain.lo}, "
                    f"{self.domain.hi}] [m] ({int(out.sum())} particles outside)"
                )

    def _validate_fluid(self) -> None:
        f = self.fluid
        periodic = self.domain.periodic if self.domain is not None else (False, False, False)
        for axis, name in enumerate("xyz"):
            fluid_periodic = f.boundaries[f"{name}-"].kind == "periodic"
            if fluid_periodic != periodic[axis]:
                raise ValueError(f"add_fluid boundaries {name}-/{name}+: the fluid is "
                                 f"{'' if fluid_periodic else 'not '}periodic along {name} but the domain is "
                                 f"{'' if periodic[axis] else 'not'}; make both periodic or neither")
            if fluid_periodic and (abs(f.lo[axis] - self.domain.lo[axis]) > 1e-12 * abs(f.hi[axis] - f.lo[axis])
                                   or abs(f.hi[axis] - self.domain.hi[axis]) > 1e-12 * abs(f.hi[axis] - f.lo[axis])):
                raise ValueError(f"add_fluid lo/hi along {name}: a periodic fluid axis must span the domain "
                                 f"[{self.domain.lo[axis]}, {self.domain.hi[axis]}] m")
        if self.domain is not None and self.domain.deformable:
            raise ValueError("add_fluid: a deformable periodic cell cannot hold a fluid (its grid would deform)")
        diameter = 2.0 * float(self.particles.radius.max())
        smallest = float(f.spacing.min())
        if smallest < 2.0 * diameter:
            warnings.warn(f"add_fluid cells: the smallest fluid cell ({smallest:.4g} m) spans "
                          f"{smallest / diameter:.2f} particle diameters (largest d = {diameter:.4g} m); "
                          "unresolved CFD-DEM needs cells of about 3-5 diameters (porosity and drag are cell "
                          "averages); use fewer cells", stacklevel=3)

    def material_names(self) -> list[str]:
        return list(self.materials)

    def fixed_particles(self) -> np.ndarray:
        """(N,) bool: which particles are of a fixed material (they never move)."""
        fixed = np.array([m.fixed for m in self.materials.values()], dtype=bool)
        return fixed[self.particles.material] if len(fixed) else np.zeros(self.particles.count, bool)

    def _particle_material(self, name: str, field_name: str) -> int:
        """Index of a material that particles can be made of (it has a density)."""
        index = self._material_index(name, field_name)
        if self.materials[name].density is None:
            raise ValueError(f"material {name!r} density = None: particles need a density > 0 [kg/m^3]")
        return index

    def _material_index(self, name: str, field_name: str) -> int:
        if not isinstance(name, str) or name not in self.materials:
            known = ", ".join(repr(m) for m in self.materials) or "none defined yet"
            raise ValueError(f"{field_name} = {name!r}: unknown material (known: {known})")
        return list(self.materials).index(name)

    # ------------------------------------------------------------------ TOML
    # from_toml(path) -> Scene and to_dict() -> dict (the TOML schema, arrays as nested lists) are
    # warpdem.scene.toml's reader and writer, bound to the class in warpdem/scene/__init__.py (the
    # TOML module builds Scenes, so it sits above this one)

    def summary(self) -> str:
        p = self.particles
        nsq = int(p.is_superquadric.sum())
        kinds = f"{p.count - nsq} spheres, {nsq} superquadrics ({len(self.shapes)} shapes)" if nsq else f"{p.count} spheres"
        return (
            f"{kinds}{f' (bounding radius {p.radius.min():.4g}-{p.radius.max():.4g} m)' if p.count else ''}, "
            f"{f'{self.clump_count} clumps ({len(self.clump_templates)} templates), ' if self.clumps else ''}"
            f"{len(self.planes)} planes, {len(self.meshes)} meshes, {len(self.materials)} materials, contact={self.contact}, "
            f"rolling={self.rolling}, precision={self.precision}"
        )


def _pair_key(a: str, b: str) -> tuple[str, str]:
    return (a, b) if a <= b else (b, a)


def _check_friction(field_name: str, value) -> float:
    return check_range(field_name, value, 0.0, math.inf, "-", hi_open=True)


def _check_box(where: str, lo, hi):
    lo_v = check_vector3(f"{where} lo", lo, "m")
    hi_v = check_vector3(f"{where} hi", hi, "m")
    if any(h <= l for l, h in zip(lo_v, hi_v)):
        raise ValueError(f"{where} lo = {lo_v}, hi = {hi_v}: need hi > lo on every axis [m]")
    return lo_v, hi_v


__all__ = ["Scene", "Material", "Plane", "Domain", "Particles", "SuperquadricShape"]
