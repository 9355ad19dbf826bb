"""warpdem: discrete element method for granular soils on NVIDIA Warp (CPU and CUDA).

    import warpdem as wd
    scene = wd.Scene(contact="hertz_mindlin")
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25)
    scene.add_spheres(positions, radii=1e-3, material="glass")
    sim = wd.Simulation(scene, device="cpu")
    sim.run(duration=0.1, progress=True)
"""

from . import analysis, packing, timestep
from .errors import NumericalSafetyWarning, SimulationError
from .output import HDF5Writer, read_results
from .scene import Scene
from .simulation import Monitor, RunSummary, Simulation

__version__ = "0.1.0"

__all__ = [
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
