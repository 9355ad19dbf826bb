"""The clump part of a Scene: templates and placed clumps (a mixin of :class:`warpdem.Scene`).

The description only, validated as it is built; the engine does not move clumps yet (issue 26),
so :class:`warpdem.Simulation` refuses a scene that holds any (with that reason).
"""

from __future__ import annotations

import numpy as np

from warpdem.errors import check_vectors
from warpdem.scene.clumps import ClumpTemplate, from_mesh
from warpdem.scene.entities import ClumpSet
from warpdem.scene.particle_checks import initial_motion, unit_quaternions


class ClumpDescription:
    """Scene methods for clumps (``self.clump_templates``: name -> ClumpTemplate;
    ``self.clumps``: list of ClumpSet)."""

    def add_clump_template(self, name: str, centers, radii, density: float | None = None) -> ClumpTemplate:
        """A rigid body of overlapping member spheres ``centers`` (M, 3) [m], ``radii`` (M,) or one
        radius [m], in any frame (put in the principal frame of their union); ``density``
        [kg/m^3] overrides the material's for clumps of this template (e.g. to restore a scanned
        grain's mass). Returns the template."""
        self._check_new_template(name)
        template = ClumpTemplate.from_members(name, centers, radii, density=density)
        self.clump_templates[name] = template
        return template

    def add_clump_template_from_mesh(self, name: str, mesh, spheres: int | None = None, tolerance: float | None = None,
                                     voxels: int = 48, density: float | None = None):
        """A template of members filling a closed surface ``mesh`` (``warpdem.clumps.from_mesh``:
        a file meshio reads, or (vertices, triangles)); returns (template, FillReport)."""
        self._check_new_template(name)
        template, report = from_mesh(mesh, spheres=spheres, tolerance=tolerance, voxels=voxels, name=name,
                                     density=density)
        self.clump_templates[name] = template
        return template, report

    def add_clumps(self, positions, template: str, orientations=None, material: str = None, velocities=None,
                   angular_velocities=None) -> np.ndarray:
        """Place clumps of ``template`` with centres of mass ``positions`` (N, 3) [m] and
        ``orientations`` (N, 4) unit quaternions (w, x, y, z) body to space (default identity;
        ``warpdem.packing.random_orientations`` gives random ones); ``material`` the members'
        (its density unless the template has one); velocities [m/s], angular velocities [rad/s]
        (N, 3), default zero. Returns the clumps' indices (in the order added)."""
        if not isinstance(template, str) or template not in self.clump_templates:
            known = ", ".join(repr(t) for t in self.clump_templates) or "none defined yet"
            raise ValueError(f"add_clumps template = {template!r}: unknown clump template (known: {known})")
        if self.clump_templates[template].density is None:
            self._particle_material(material, "add_clumps material")
        else:
            self._material_index(material, "add_clumps material")
        pos = check_vectors("add_clumps positions", positions, None, "m")
        n = len(pos)
        quat = unit_quaternions("add_clumps orientations", orientations, n, keep_within=1e-12)
        vel, ang = initial_motion("add_clumps", velocities, angular_velocities, n)
        first = self.clump_count
        self.clumps.append(ClumpSet(template, material, pos, quat, vel, ang))
        return np.arange(first, first + n)

    @property
    def clump_count(self) -> int:
        return sum(c.count for c in self.clumps)

    def _check_new_template(self, name) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"clump template name = {name!r}: must be a non-empty string")
        if name in self.clump_templates:
            raise ValueError(f"clump template name = {name!r}: already defined")


__all__ = ["ClumpDescription"]
