"""The deformable periodic cell of an element test: stress- or strain-controlled lengths, on the
device (orthorhombic: normal strains only; spheres; no walls).

Particles carry velocities relative to the homogeneous (affine) field v = rate * (x - lo), with
rate = dL/dt / L per axis; positions drift with the field as well as their own velocity, and a
contact sees its partner's image move with the field by rate * d (the Lees-Edwards-type offset of
a deforming periodic box, here for normal strains). Each step writes every particle's share of
sum_c d (x) f, of the affine stiffness sum_c k d^4 / |d|^2 and of the damping (diagonals); a
reduction kernel sums them in int64 fixed point, each particle's share converted by itself (the
same bits in any order, and over MPI ranks the ranks' sums add up to one rank's), and a
one-thread kernel sets the next step's rates. Per axis:

- **stress**: the compression strain rate is gain (sigma_target - sigma) / (E dt + C) + rate_drift,
  with E and C the cell's affine stiffness modulus and damping for that axis: one step closes
  ``gain`` of the error if the packing deformed affinely (it is softer, so the closure is slower);
  limited to ``max_strain_rate``. rate_drift, the integral term, learns the rate an axis must keep
  (a dilating specimen in drained shear) as the wall servo's does (``wall_control``): each step it
  adds ``drift_gain`` of the proportional rate while the servo is below its limit, and a control
  change resets it. Without it the lateral stress of a drained test lags in proportion to the
  shearing rate.
- **strain_rate**: dL/dt = -eps_dot L_ref (engineering, compression positive; L_ref the strain
  reference length).
- **fixed**: the length stays.

The grid keeps its cell counts as the cell deforms (each cell L / dims); when a cell would become
shorter than the interaction range the host rebuilds the grid between blocks.
"""


import functools

import numpy as np
import warp as wp

from warpdem.analysis import love_weber_stress
from warpdem.engine import status as st
from warpdem.errors import check_range
from warpdem.specimen.box import DRIFT_GAIN, default_max_speed, parse_axis_control

AXES = "xyz"
FIXED, STRESS, STRAIN_RATE = 0, 1, 2
CHUNK = 256  # particles one thread of the reduction sums
MAX_BLOCK_STRAIN = 0.01  # the host re-grids between blocks, so a block may strain the cell this much at most


@functools.cache
def cell_control_kernels(ft, ghosts: bool = False):
    """The load reduction and the rate kernel for one float type (``ghosts``: the Simulation is an
    MPI rank's part, whose ghosts the reduction skips)."""
    vec3 = wp.types.vector(3, ft)
    vec3_int64 = wp.types.vector(3, wp.int64)

    @wp.kernel(module="unique", enable_backward=False)
    def reduce_cell_load(
        cell_load: wp.array2d(dtype=vec3),  # (3, N): stress, stiffness, damping diagonals per particle
        particle_id: wp.array(dtype=wp.int32),  # scene index of each (sorted) particle
        ghost_start: int,  # the first ghost's scene index (particle_count: none)
        inverse_units: wp.vec3d,
        particle_count: int,
        status: wp.array(dtype=wp.int32),
        sums: wp.array2d(dtype=wp.int64),  # (3, 3): quantity, axis
    ):
        # each particle's share goes into fixed point by itself, so the sums are the same bits
        # however the particles are sorted or spread over MPI ranks (ghosts are another rank's)
        t = wp.tid()
        if status[st.FROZEN] != 0:
            return
        for q in range(3):
            total = vec3_int64()
            for i in range(t * CHUNK, wp.min((t + 1) * CHUNK, particle_count)):
                if wp.static(ghosts):
                    if particle_id[i] >= ghost_start:
                        continue
                v = cell_load[q, i]
                for a in range(3):
                    total[a] = total[a] + wp.int64(wp.float64(v[a]) * inverse_units[q])
            for a in range(3):
                wp.atomic_add(sums, q, a, total[a])

    @wp.kernel(module="unique", enable_backward=False)
    def control_cell(
        sums: wp.array2d(dtype=wp.int64),  # (3, 3), zeroed here
        units: wp.vec3d,
        mode: wp.array(dtype=wp.int32),  # (3,)
        target: wp.array(dtype=wp.float64),  # (3,) stress [Pa] or engineering strain rate [1/s]
        settings: wp.array(dtype=wp.float64),  # (gain, max strain rate [1/s], drift gain)
        drift: wp.array(dtype=wp.float64),  # (3,) each stress axis' learned steady compression rate [1/s]
        length: wp.array(dtype=wp.vec3d),  # (2,): L now (float64 master), L_ref of the strain [m]
        measured: wp.array2d(dtype=wp.float64),  # (3, 3): stress [Pa], modulus E [Pa], damping C [Pa s] per axis
        cell: wp.array(dtype=vec3),
        dt: wp.float64,
        status: wp.array(dtype=wp.int32),
    ):
        if status[st.FROZEN] != 0:
            return
        rate = cell[1]
        old = length[0]
        # the step just taken grew the cell by (1 + rate dt), as the step kernel assumed
        now = wp.vec3d(old[0] * (wp.float64(1.0) + wp.float64(rate[0]) * dt),
                       old[1] * (wp.float64(1.0) + wp.float64(rate[1]) * dt),
                       old[2] * (wp.float64(1.0) + wp.float64(rate[2]) * dt))
        volume = now[0] * now[1] * now[2]
        ref = length[1]
        new_rate = wp.vec3d()
        for a in range(3):
            # each pair was counted from both particles: halve
            sigma = -wp.float64(sums[0, a]) * units[0] / (wp.float64(2.0) * volume)
            modulus = wp.float64(sums[1, a]) * units[1] / (wp.float64(2.0) * volume)
            damping = wp.float64(sums[2, a]) * units[2] / (wp.float64(2.0) * volume)
            measured[0, a] = sigma
            measured[1, a] = modulus
            measured[2, a] = damping
            for q in range(3):
                sums[q, a] = wp.int64(0)
            if mode[a] == STRESS:
                response = modulus * dt + damping
                compression = settings[1]
                if response > wp.float64(0.0):
                    proportional = settings[0] * (target[a] - sigma) / response
                    if wp.abs(proportional + drift[a]) < settings[1]:  # no wind-up at the rate limit
                        drift[a] = drift[a] + settings[2] * proportional
                    compression = wp.clamp(proportional + drift[a], -settings[1], settings[1])
                new_rate[a] = -compression
            elif mode[a] == STRAIN_RATE:
                new_rate[a] = -target[a] * ref[a] / now[a]
        length[0] = now
        cell[0] = vec3(ft(now[0]), ft(now[1]), ft(now[2]))
        cell[1] = vec3(ft(new_rate[0]), ft(new_rate[1]), ft(new_rate[2]))

    return reduce_cell_load, control_cell


class CellControl:
    """Device arrays of the periodic cell's control (held by the Solver)."""

    def __init__(self, model):
        dev = model.device
        force, stiffness, damping = model.load_units
        # their length (the largest radius they were made for): over MPI ranks every rank's
        # Simulation has the whole scene's load units, not its own particles' largest radius
        r = force / stiffness
        self.units = (force * r, stiffness * r * r, damping * r * r)  # one count of sum d f, k d^2, c d^2
        n = model.particle_count
        self.cell_load = wp.zeros((3, n), dtype=model.vec3, device=dev)
        self.sums = wp.zeros((3, 3), dtype=wp.int64, device=dev)
        self.mode = wp.zeros(3, dtype=wp.int32, device=dev)
        self.target = wp.zeros(3, dtype=wp.float64, device=dev)
        self.settings = wp.array(np.array([0.5, 0.0, DRIFT_GAIN]), dtype=wp.float64, device=dev)
        self.drift = wp.zeros(3, dtype=wp.float64, device=dev)
        lengths = model.domain_hi - model.domain_lo
        self.length = wp.array(np.array([lengths, lengths], dtype=np.float64), dtype=wp.vec3d, device=dev)
        self.measured = wp.zeros((3, 3), dtype=wp.float64, device=dev)
        self.reduce_kernel, self.control_kernel = cell_control_kernels(model.config.float_type, model.config.ghosts)
        self.chunks = -(-n // CHUNK)


class PeriodicCell:
    """Control and read-out of a deformable periodic cell (``Simulation.specimen``); the same
    interface as the specimen box (compression positive; axes "x", "y", "z")."""

    # what the cell keeps on the host (the rest is in its CellControl's device arrays): what a checkpoint carries
    HOST_STATE = ("_modes", "gain", "max_strain_rate", "drift_gain")

    def __init__(self, sim):
        self._sim = sim
        self._control = sim.solver.cell_control
        self._modes = {a: ("fixed", 0.0) for a in AXES}
        self.gain = 0.5
        self.drift_gain = DRIFT_GAIN
        self.max_strain_rate = self.default_max_strain_rate(sim.scene, sim.overlap_warning)
        self._write_settings()

    def default_max_strain_rate(self, scene, overlap_warning: float) -> float:
        """The servo's default strain-rate limit [1/s] for a (whole) scene: two grains closing at
        it across the whole cell overlap by a fifth of ``overlap_warning`` at most
        (:func:`warpdem.specimen.box.default_max_speed` over the shortest cell length), within the
        between-block grid check's limit."""
        return min(default_max_speed(scene, overlap_warning) / float(self.spans().min()), self._rate_limit())

    def control(self, stress: dict | None = None, strain_rate: dict | None = None) -> None:
        """Per axis: stress {axis: Pa} or strain_rate {axis: 1/s, positive = shortening}; the
        other axes keep their length."""
        stress, strain_rate = parse_axis_control("cell", stress, strain_rate)
        mode, target = np.zeros(3, dtype=np.int32), np.zeros(3)
        for k, axis in enumerate(AXES):
            if axis in stress:
                mode[k], target[k] = STRESS, stress[axis]
                self._modes[axis] = ("stress", target[k])
            elif axis in strain_rate:
                rate = strain_rate[axis]
                if abs(rate) > self._rate_limit():
                    raise ValueError(f"cell strain_rate {axis} = {rate!r}: must be at most "
                                     f"{self._rate_limit():.4g} /s in size ({MAX_BLOCK_STRAIN:g} strain per block "
                                     "of steps; the grid follows the cell between blocks)")
                mode[k], target[k] = STRAIN_RATE, rate
                self._modes[axis] = ("strain_rate", rate)
            else:
                self._modes[axis] = ("fixed", 0.0)
        self._control.mode.assign(mode)
        self._control.target.assign(target)
        self._control.drift.zero_()
        # the rates of the next step: strain-rate axes now, stress axes from the next loads
        lengths, ref = self._lengths()
        cell = self._sim.model.cell.numpy()
        cell[1] = np.where(mode == STRAIN_RATE, -target * ref / lengths, np.where(mode == STRESS, cell[1], 0.0))
        self._sim.model.cell.assign(cell)

    def set_servo(self, gain: float | None = None, max_strain_rate: float | None = None,
                  drift_gain: float | None = None) -> None:
        """Servo gain ((0, 1], default 0.5), the largest strain rate [1/s] of a stress axis
        (default: :meth:`default_max_strain_rate`) and the integral gain ([0, 0.5]; default 0.02;
        0: proportional only)."""
        if drift_gain is not None:
            self.drift_gain = check_range("servo drift_gain", drift_gain, 0.0, 0.5, "-")
        if gain is not None:
            self.gain = check_range("servo gain", gain, 0.0, 1.0, "-", lo_open=True)
        if max_strain_rate is not None:
            self.max_strain_rate = check_range("servo max_strain_rate", max_strain_rate, 0.0, self._rate_limit(),
                                               "1/s", lo_open=True)
        self._write_settings()

    @property
    def modes(self) -> dict:
        return dict(self._modes)

    @property
    def reference_spans(self) -> np.ndarray:
        return self._lengths()[1]

    def spans(self) -> np.ndarray:
        """Cell lengths (3,) [m]."""
        return self._lengths()[0]

    def volume(self) -> float:
        return float(np.prod(self.spans()))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.asarray(self._sim.model.domain_lo, np.float64)
        return lo, lo + self.spans()

    def stress_tensor(self, contacts: dict | None = None) -> np.ndarray:
        """Love-Weber stress of the whole cell (3, 3) [Pa], from the contacts now (or the
        ``contacts`` dict given)."""

        c = self._sim.contacts() if contacts is None else contacts
        return love_weber_stress(c, self._sim.positions(), self.volume(), separation=self._sim.separation)

    def stress(self, contacts: dict | None = None) -> np.ndarray:
        """Normal stresses (3,) [Pa] (the diagonal of :meth:`stress_tensor`)."""
        return np.diag(self.stress_tensor(contacts)).copy()

    def cell_loads(self) -> np.ndarray:
        """The servo's view from the last step, (3, 3): per axis stress [Pa], affine modulus E [Pa],
        damping C [Pa s]."""
        return self._control.measured.numpy().copy()  # (on a CPU numpy() is a live view)

    def strain(self) -> np.ndarray:
        """Engineering strain (3,) [-], compression positive, from the reference lengths."""
        lengths, ref = self._lengths()
        return 1.0 - lengths / ref

    def volumetric_strain(self) -> float:
        lengths, ref = self._lengths()
        return 1.0 - float(np.prod(lengths) / np.prod(ref))

    def reset_strain(self) -> None:
        """Measure strains (and strain-rate speeds) from the cell as it is now."""
        lengths = self._control.length.numpy()
        lengths[1] = lengths[0]
        self._control.length.assign(lengths)

    def _rate_limit(self) -> float:
        """The largest strain rate [1/s] the between-block grid check allows."""
        return MAX_BLOCK_STRAIN / (self._sim.solver.block_steps * self._sim.dt)

    def _lengths(self) -> tuple[np.ndarray, np.ndarray]:
        lengths = self._control.length.numpy()
        return lengths[0].copy(), lengths[1].copy()

    def _write_settings(self) -> None:
        self._control.settings.assign(np.array([self.gain, self.max_strain_rate, self.drift_gain]))
