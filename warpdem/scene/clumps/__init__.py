"""Clumps: rigid bodies of overlapping spheres (host side). Templates from a list of members
(:class:`ClumpTemplate`) or filled into a closed surface mesh (:func:`from_mesh`); the union's
volume, centre and inertia (:func:`union_mass_properties`)."""

from warpdem.scene.clumps.fill import FillReport, from_mesh, mesh_mass_properties
from warpdem.scene.clumps.template import ClumpTemplate
from warpdem.scene.clumps.union import MassProperties, union_mass_properties

__all__ = ["ClumpTemplate", "FillReport", "MassProperties", "from_mesh", "mesh_mass_properties",
           "union_mass_properties"]
