"""Host-side measures of a packing in float64: volumes and porosity, stress, coordination and
fabric, for element tests and their analysis (see docs/analysis.md)."""

from warpdem.analysis.fabric import (contacts_per_particle, coordination_number, fabric_anisotropy, fabric_tensor,
                                     force_network, mechanical_coordination_number, unbalanced_force_ratio)
from warpdem.analysis.stress import love_weber_stress, particles_in_box, particles_in_sphere, stress_invariants
from warpdem.analysis.volume import (disc_rectangle_area, packing_fraction_in_box, porosity, solid_fraction,
                                     sphere_box_volume, sphere_cap_volume, void_ratio)

__all__ = [
    "contacts_per_particle", "coordination_number", "disc_rectangle_area", "fabric_anisotropy", "fabric_tensor", "force_network", "love_weber_stress",
    "mechanical_coordination_number", "packing_fraction_in_box", "particles_in_box", "particles_in_sphere", "porosity", "solid_fraction",
    "sphere_box_volume", "sphere_cap_volume", "stress_invariants", "unbalanced_force_ratio", "void_ratio",
]
