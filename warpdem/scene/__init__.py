"""The host description of a simulation: the Scene (materials, particles, walls, meshes, domain,
fluid), its TOML form, the stage schema, host body physics and specimen generation. NumPy only."""

from warpdem.scene.scene import (CONTACT_LAWS, PRECISIONS, ROLLING_MODELS, Domain, Material, MeshWall,  # noqa: F401
                                 PairOverride, Particles, Plane, Scene, SuperquadricShape)
from warpdem.scene.toml import scene_from_toml, scene_to_dict

Scene.from_toml = staticmethod(scene_from_toml)
Scene.to_dict = scene_to_dict  # the scene as plain data (the TOML schema; arrays as nested lists)
