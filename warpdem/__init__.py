"""warpdem: discrete element method for granular soils on NVIDIA Warp (CPU and CUDA).

    import warpdem as wd
    scene = wd.Scene(contact="hertz_mindlin")
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25)
    scene.add_spheres(positions, radii=1e-3, material="glass")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.1, progress=True)
"""

import importlib as _importlib
import importlib.util as _importlib_util
import sys as _sys

from warpdem import analysis
from warpdem._version import __version__
from warpdem.contact import timestep
from warpdem.errors import NumericalSafetyWarning, SimulationError
from warpdem.io.hdf5 import HDF5Writer, read_results
from warpdem.scene import clumps, packing
from warpdem.scene.scene import Scene
from warpdem.simulation import Monitor, RunSummary, Simulation

# the module paths of earlier versions that scripts import (docs/architecture.md, "Old module
# paths"): the same modules under their old names
_OLD_PATHS = {"element_tests": "warpdem.specimen.procedures", "generate": "warpdem.scene.generate",
              "packing": "warpdem.scene.packing", "timestep": "warpdem.contact.timestep",
              "output": "warpdem.io.hdf5", "vtu": "warpdem.io.vtu", "scene_toml": "warpdem.scene.toml",
              "stages": "warpdem.specimen.stages", "mesh_shapes": "warpdem.walls.mesh.shapes"}


def __getattr__(name):
    if name in _OLD_PATHS:
        return _importlib.import_module(_OLD_PATHS[name])
    raise AttributeError(f"module 'warpdem' has no attribute {name!r}")


class _OldPathFinder:
    """Imports ``warpdem.<old name>`` as the module it moved to."""

    @staticmethod
    def find_spec(fullname, path=None, target=None):
        prefix, _, leaf = fullname.rpartition(".")
        if prefix == "warpdem" and leaf in _OLD_PATHS:
            module = _importlib.import_module(_OLD_PATHS[leaf])
            _sys.modules[fullname] = module
            return _importlib_util.spec_from_loader(fullname, _AliasLoader(module))
        return None


class _AliasLoader:
    def __init__(self, module):
        self.module = module

    def create_module(self, spec):
        return self.module

    def exec_module(self, module):
        pass


_sys.meta_path.append(_OldPathFinder)

__all__ = [
    "clumps",
    "Scene",
    "Simulation",
    "HDF5Writer",
    "read_results",
    "Monitor",
    "RunSummary",
    "SimulationError",
    "NumericalSafetyWarning",
    "analysis",
    "packing",
    "__version__",
]
