"""The scene's description of a pore fluid (host data, validated; no JAX here).

``Scene.add_fluid`` stores a :class:`FluidSpec`; a :class:`warpdem.Simulation` of a scene with
one builds the coupling (:mod:`coupling.coupled`), which is the only place JAX is imported.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from warpdem.errors import check_choice, check_flag, check_positive, check_range

DRAG_LAWS = ("ergun_wen_yu", "di_felice", "beetstra")
BOUNDARY_KINDS = ("periodic", "pressure", "velocity", "wall")
SIDES = ("x-", "x+", "y-", "y+", "z-", "z+")
FLUID_PRECISIONS = ("float32", "float64")


@dataclass
class FluidBoundary:
    """One side of the fluid box: ``kind`` is ``"pressure"`` (``value`` the excess pore pressure on
    the face [Pa]; ``rate`` its change per second [Pa/s], for a ramped head), ``"velocity"``
    (``value`` the superficial velocity through the face along +axis [m/s], ``rate`` [m/s^2]),
    ``"wall"`` (impermeable, no slip) or ``"periodic"`` (both sides of the axis)."""

    kind: str
    value: float = 0.0
    rate: float = 0.0

    def value_at(self, time: float) -> float:
        return self.value + self.rate * time


@dataclass
class FluidSpec:
    """A saturated pore fluid on a uniform grid; see :meth:`warpdem.Scene.add_fluid`."""

    density: float
    viscosity: float
    lo: tuple
    hi: tuple
    cells: tuple
    boundaries: dict = field(default_factory=dict)  # side -> FluidBoundary
    drag_law: str = "di_felice"
    coupling_interval: int = 50
    precision: str | None = None  # None: the scene's precision
    two_way: bool = True
    advection: bool = True
    tolerance: float | None = None  # relative residual of the pressure solve (None: by precision)
    devices: int = 1  # JAX devices of this process the grid is split over (coupling.sharding)
    smoothing_length: float | None = None  # [m] bandwidth of the porosity's diffusion smoothing (None: off)

    @property
    def spacing(self) -> np.ndarray:
        return (np.asarray(self.hi) - np.asarray(self.lo)) / np.asarray(self.cells)

    def kinds(self) -> tuple:
        return tuple((self.boundaries[SIDES[2 * a]].kind, self.boundaries[SIDES[2 * a + 1]].kind) for a in range(3))

    def boundary_values(self, time: float) -> np.ndarray:
        """(3, 2) array of the sides' values at ``time`` [s] (Pa or m/s; 0 for walls and periodic)."""
        return np.array([[self.boundaries[SIDES[2 * a + s]].value_at(time) for s in (0, 1)] for a in range(3)])


def make_fluid_spec(density, viscosity, lo, hi, cells, boundaries=None, drag_law="di_felice",
                    coupling_interval=50, precision=None, two_way=True, advection=True,
                    tolerance=None, devices=1, smoothing_length=None) -> FluidSpec:
    """Validate the arguments of ``Scene.add_fluid`` (each error names the field, value and unit)."""
    density = check_positive("add_fluid density", density, "kg/m^3")
    viscosity = check_positive("add_fluid viscosity", viscosity, "Pa s")
    lo = np.asarray(lo, float).reshape(-1)
    hi = np.asarray(hi, float).reshape(-1)
    if lo.shape != (3,) or hi.shape != (3,) or not (hi > lo).all():
        raise ValueError(f"add_fluid box lo = {lo.tolist()}, hi = {hi.tolist()} [m]: need three values each, hi > lo")
    cells_arr = np.asarray(cells).reshape(-1)
    if cells_arr.shape != (3,) or (cells_arr < 1).any() or (cells_arr != np.round(cells_arr)).any():
        raise ValueError(f"add_fluid cells = {cells!r}: need three integers >= 1 (cells per axis)")
    sides = {}
    given = dict(boundaries or {})
    unknown = set(given) - set(SIDES)
    if unknown:
        raise ValueError(f"add_fluid boundaries: unknown side(s) {sorted(unknown)} (sides: {', '.join(SIDES)})")
    for side in SIDES:
        b = given.get(side, "wall")
        if isinstance(b, str):
            b = {"kind": b}
        if isinstance(b, FluidBoundary):
            b = {"kind": b.kind, "value": b.value, "rate": b.rate}
        kind = check_choice(f"add_fluid boundaries[{side!r}] kind", b.get("kind"), BOUNDARY_KINDS)
        extra = set(b) - {"kind", "value", "rate"}
        if extra:
            raise ValueError(f"add_fluid boundaries[{side!r}]: unknown key(s) {sorted(extra)} (kind, value, rate)")
        sides[side] = FluidBoundary(kind, float(b.get("value", 0.0)), float(b.get("rate", 0.0)))
    for axis, name in enumerate("xyz"):
        lo_kind, hi_kind = sides[f"{name}-"].kind, sides[f"{name}+"].kind
        if (lo_kind == "periodic") != (hi_kind == "periodic"):
            raise ValueError(f"add_fluid boundaries: {name}- is {lo_kind!r} and {name}+ is {hi_kind!r}; "
                             "a periodic axis is periodic on both sides")
    coupling_interval = int(check_range("add_fluid coupling_interval", coupling_interval, 1, 1e9, "DEM steps"))
    if precision is not None:
        precision = check_choice("add_fluid precision", precision, FLUID_PRECISIONS)
    if tolerance is not None:
        tolerance = check_range("add_fluid tolerance", tolerance, 0.0, 1.0, "-", lo_open=True, hi_open=True)
    devices = int(check_range("add_fluid devices", devices, 1, 4096, "JAX devices"))
    if smoothing_length is not None:
        smoothing_length = check_range("add_fluid smoothing_length", smoothing_length, 0.0,
                                       float(np.linalg.norm(hi - lo)), "m", lo_open=True)
    return FluidSpec(density=density, viscosity=viscosity, lo=tuple(lo), hi=tuple(hi),
                     cells=tuple(int(c) for c in cells_arr), boundaries=sides,
                     drag_law=check_choice("add_fluid drag_law", drag_law, DRAG_LAWS),
                     coupling_interval=coupling_interval, precision=precision, two_way=check_flag("add_fluid two_way", two_way),
                     advection=check_flag("add_fluid advection", advection), tolerance=tolerance, devices=devices,
                     smoothing_length=smoothing_length)
