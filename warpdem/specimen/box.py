"""The specimen box of an element test: stress- or strain-controlled walls, on the device.

A scene's ``add_box(..., specimen=True)`` gives six walls (-x, +x, -y, +y, -z, +z). Each step
sums every wall's normal load (force, contact stiffness, contact count; fixed point, see
``model.LOAD_FRACTION_BITS``), then one small kernel moves the walls for the next step. Per axis:

- **stress**: each wall of the pair is servoed on its own load to the target sigma (compression
  positive) times the current face area A (the product of the other two spans), with PFC's servo
  gain extended by the contact damping: the inward speed is
  v = gain (sigma A - F) / (K dt + C) + v_drift, where K and C are the summed normal stiffness
  and damping coefficient of the wall's contacts (a wall moving at v changes F by about
  K v dt + C v in a step; without C the damped contacts' immediate response to the wall's speed
  drives a period-2 oscillation), so that one step closes ``gain`` of the force error if the
  specimen responded as stiffly as its wall contacts; gain <= 0.5 is stable (the specimen is
  softer than its wall contacts, so the closure is slower). v_drift, the integral term, adds
  ``drift_gain`` of the mean of the two walls' proportional speeds each step, while both touch
  and the servo is below its limit: it learns the compression speed an axis must keep (a bulging
  specimen), which proportional control would lag, and never a common drift of the two walls
  (a rigid translation of the specimen that no force error corrects).
  Limited to ``max_speed``; a wall without contacts approaches at ``max_speed``.
- **strain_rate**: both walls approach each other at a constant speed, eps_dot L0 / 2 each, where
  L0 is the strain reference span (``reference_spans``): a constant platen speed, i.e. a constant
  engineering strain rate d(strain)/dt, compression positive.
- **fixed**: the walls stand still.

The wall positions are kept in float64 on the device; the planes the contact kernels see are
re-anchored every step (origin = position - v t), so the kernels' origin + v t stays exact.
Everything lives in device arrays that the captured step graphs read, so changing a target or a
mode between run() calls costs no recompilation or capture.
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import warp as wp

from warpdem.analysis import love_weber_stress
from warpdem.contact.timestep import wall_speed_limit
from warpdem.engine import status as st
from warpdem.errors import check_positive, check_range

AXES = "xyz"
FIXED, STRESS, STRAIN_RATE = 0, 1, 2
DRIFT_GAIN = 0.02  # integral gain of the wall servo (fraction of the proportional speed learned per step)


def parse_axis_control(where: str, stress, strain_rate) -> tuple[dict, dict]:
    """Check a per-axis control request (shared by the specimen box and the periodic cell):
    {axis: stress [Pa] > 0} and {axis: finite strain rate [1/s]}, no axis in both."""
    stress, strain_rate = dict(stress or {}), dict(strain_rate or {})
    for axis in (*stress, *strain_rate):
        if axis not in AXES:
            raise ValueError(f"{where} control axis {axis!r}: must be one of 'x', 'y', 'z'")
    both = set(stress) & set(strain_rate)
    if both:
        raise ValueError(f"{where} control: axis {sorted(both)[0]!r} is given both a stress and a strain rate")
    stress = {a: check_range(f"{where} stress {a}", v, 0.0, np.inf, "Pa", lo_open=True) for a, v in stress.items()}
    for axis, rate in strain_rate.items():
        if not np.isfinite(float(rate)):
            raise ValueError(f"{where} strain_rate {axis} = {rate!r}: must be finite [1/s]")
    return stress, {a: float(v) for a, v in strain_rate.items()}


@functools.cache
def wall_control_kernel(ft):
    """The per-step wall update for one float type."""
    vec3 = wp.types.vector(3, ft)

    @wp.kernel(module="unique", enable_backward=False)
    def control_walls(
        wall_load: wp.array2d(dtype=wp.int64),  # (6, 4) this step's sums, zeroed here
        box_walls: wp.array(dtype=wp.int32),  # (6,) scene wall index of each slot
        mode: wp.array(dtype=wp.int32),  # (3,) per axis
        target: wp.array(dtype=wp.float64),  # (3,) stress [Pa]
        settings: wp.array(dtype=wp.float64),  # (gain, max_speed [m/s], units of force, stiffness, damping, drift gain)
        drift: wp.array(dtype=wp.float64),  # (6,) each wall's learned steady speed [m/s] (the integral term)
        position: wp.array(dtype=wp.vec3d),  # (6,) plane points now [m], advanced here
        measured: wp.array2d(dtype=wp.float64),  # (6, 4) last step's force [N], stiffness [N/m], damping [N s/m], contacts
        wall_origin: wp.array(dtype=vec3),
        wall_normal: wp.array(dtype=vec3),
        wall_velocity: wp.array(dtype=vec3),
        clock: wp.array(dtype=wp.float64),  # the block's first step index
        dt: wp.float64,
        block_step: int,
        status: wp.array(dtype=wp.int32),
    ):
        if status[st.FROZEN] != 0:
            return
        gain = settings[0]
        max_speed = settings[1]
        # the step just taken moved each wall by its velocity
        for slot in range(6):
            w = box_walls[slot]
            v = wall_velocity[w]
            position[slot] = position[slot] + dt * wp.vec3d(wp.float64(v[0]), wp.float64(v[1]), wp.float64(v[2]))
            for c in range(3):
                measured[slot, c] = wp.float64(wall_load[slot, c]) * settings[2 + c]
            measured[slot, 3] = wp.float64(wall_load[slot, 3])
            for c in range(4):
                wall_load[slot, c] = wp.int64(0)
        span = wp.vec3d(position[1][0] - position[0][0], position[3][1] - position[2][1], position[5][2] - position[4][2])
        t_next = (clock[0] + wp.float64(block_step + 1)) * dt
        for axis in range(3):
            if mode[axis] == STRESS:
                area = span[(axis + 1) % 3] * span[(axis + 2) % 3]
                proportional = wp.vec2d()
                touching = int(0)
                for side in range(2):
                    slot = 2 * axis + side
                    response = measured[slot, 1] * dt + measured[slot, 2]  # force change per unit speed over a step
                    if response > wp.float64(0.0):
                        proportional[side] = gain * (target[axis] * area - measured[slot, 0]) / response
                        touching += 1
                # integral action on the axis' compression, the mean of its two walls' inward speeds: a
                # specimen that must keep deforming (bulging in shear) learns that speed instead of
                # lagging the target by speed * response / gain. Learned only while both walls touch
                # and the servo is below its speed limit (no wind-up); never on the walls' difference,
                # a rigid drift of the specimen that no force error would ever correct.
                if touching == 2:
                    mean = wp.float64(0.5) * (proportional[0] + proportional[1])
                    if wp.abs(mean + drift[2 * axis]) < max_speed:
                        drift[2 * axis] = drift[2 * axis] + settings[5] * mean
                        drift[2 * axis + 1] = drift[2 * axis]
                for side in range(2):
                    slot = 2 * axis + side
                    w = box_walls[slot]
                    speed = max_speed  # a wall without contacts approaches
                    if measured[slot, 1] * dt + measured[slot, 2] > wp.float64(0.0):
                        speed = wp.clamp(proportional[side] + drift[slot], -max_speed, max_speed)
                    elif target[axis] * area <= measured[slot, 0]:
                        speed = wp.float64(0.0)
                    wall_velocity[w] = ft(speed) * wall_normal[w]
        for slot in range(6):
            w = box_walls[slot]
            p = position[slot]
            v = wall_velocity[w]
            vd = wp.vec3d(wp.float64(v[0]), wp.float64(v[1]), wp.float64(v[2]))
            anchor = p - t_next * vd
            wall_origin[w] = vec3(ft(anchor[0]), ft(anchor[1]), ft(anchor[2]))

    return control_walls


class WallControl:
    """Device arrays of the specimen box's control (held by the Solver)."""

    def __init__(self, model, walls, time: float):
        dev = model.device
        origin = model.wall_origin.numpy().astype(np.float64)
        velocity = model.wall_velocity.numpy().astype(np.float64)
        self.walls = list(walls)
        self.box_walls = wp.array(np.array(walls, dtype=np.int32), dtype=wp.int32, device=dev)
        self.wall_load = wp.zeros((6, 4), dtype=wp.int64, device=dev)
        self.mode = wp.zeros(3, dtype=wp.int32, device=dev)
        self.target = wp.zeros(3, dtype=wp.float64, device=dev)
        self.settings = wp.array(np.array([0.5, 0.0, *model.load_units, 0.0]), dtype=wp.float64, device=dev)
        self.drift = wp.zeros(6, dtype=wp.float64, device=dev)
        self.position = wp.array(origin[self.walls] + velocity[self.walls] * time, dtype=wp.vec3d, device=dev)
        self.measured = wp.zeros((6, 4), dtype=wp.float64, device=dev)
        self.kernel = wall_control_kernel(model.config.float_type)


def host_state(box) -> dict:
    """A copy of what a specimen (:class:`SpecimenBox` or a deformable ``PeriodicCell``) keeps on
    the host, its ``HOST_STATE``: what a checkpoint or an MPI rank's next local Simulation carries."""
    return {k: copy.deepcopy(getattr(box, k)) for k in box.HOST_STATE}


def set_host_state(box, state: dict) -> None:
    """Give a specimen the host state of :func:`host_state` (copied: ``state`` stays the caller's)."""
    for key, value in state.items():
        setattr(box, key, copy.deepcopy(value))


def host_state_to_json(state: dict) -> dict:
    """:func:`host_state` as JSON values (arrays as lists)."""
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in state.items()}


def host_state_from_json(data: dict) -> dict:
    """:func:`host_state_to_json` undone: the reference spans an array, each axis mode a tuple."""
    state = dict(data)
    if "reference_spans" in state:
        state["reference_spans"] = np.array(state["reference_spans"])
    if "_modes" in state:
        state["_modes"] = {axis: tuple(mode) for axis, mode in state["_modes"].items()}
    return state


def default_max_speed(scene, overlap_warning: float) -> float:
    """The servo's default speed limit [m/s] for a (whole) scene: the speed whose impact on a
    grain at rest overlaps it by a fifth of ``overlap_warning`` (:func:`warpdem.timestep.wall_speed_limit`)."""

    return wall_speed_limit(scene, overlap_warning)


class SpecimenBox:
    """Control and read-out of the specimen box (``Simulation.specimen``).

    Stresses and strains are compression positive; axes are "x", "y", "z"."""

    # what the box keeps on the host (the rest is in the device arrays of its WallControl and the
    # model's wall planes): what a checkpoint, or the next local Simulation of an MPI rank, carries
    HOST_STATE = ("reference_spans", "_modes", "max_speed", "gain", "drift_gain")

    def __init__(self, sim):
        self._sim = sim
        self._control = sim.solver.wall_control
        self.reference_spans = self.spans()
        self._modes = {a: ("fixed", 0.0) for a in AXES}
        self.max_speed = default_max_speed(sim.scene, sim.overlap_warning)  # see set_servo
        self.gain = 0.5
        self.drift_gain = DRIFT_GAIN
        self._write_settings()

    # ------------------------------------------------------------------ control
    def control(self, stress: dict | None = None, strain_rate: dict | None = None) -> None:
        """Set the control of each axis; axes named in neither dict are held fixed.

        stress: {axis: target normal stress [Pa], compression positive}; strain_rate: {axis: rate
        [1/s], positive = shortening}. Example, drained triaxial compression at sigma_3 = 100 kPa:
        ``control(stress={"x": 1e5, "y": 1e5}, strain_rate={"z": 0.05})``.
        """
        stress, strain_rate = parse_axis_control("specimen", stress, strain_rate)
        mode = np.zeros(3, dtype=np.int32)
        target = np.zeros(3)
        velocity = self._sim.model.wall_velocity.numpy()
        normal = self._sim.model.wall_normal.numpy()
        for k, axis in enumerate(AXES):
            lo_wall, hi_wall = self._control.walls[2 * k], self._control.walls[2 * k + 1]
            if axis in stress:
                target[k] = stress[axis]
                mode[k] = STRESS
                self._modes[axis] = ("stress", target[k])
                continue  # the kernel sets the velocity from the load
            rate = strain_rate.get(axis, 0.0)
            speed = 0.5 * rate * self.reference_spans[k]  # inward, each wall
            for w in (lo_wall, hi_wall):
                velocity[w] = speed * normal[w]
            mode[k] = STRAIN_RATE if axis in strain_rate else FIXED
            self._modes[axis] = ("strain_rate", rate) if axis in strain_rate else ("fixed", 0.0)
        self._sim.model.wall_velocity.assign(velocity)
        self._control.mode.assign(mode)
        self._control.target.assign(target)
        self._control.drift.zero_()
        self._reanchor()

    def set_servo(self, gain: float | None = None, max_speed: float | None = None,
                  drift_gain: float | None = None) -> None:
        """Servo gain (fraction of the force error closed per step, (0, 1]; default 0.5), the
        largest wall speed [m/s] (default: the speed whose impact on a grain at rest overlaps it
        by a fifth of the overlap warning: :func:`default_max_speed`) and the integral gain ([0, 0.5]; default 0.02; 0: proportional only)."""
        if drift_gain is not None:
            self.drift_gain = check_range("servo drift_gain", drift_gain, 0.0, 0.5, "-")
        if gain is not None:
            self.gain = check_range("servo gain", gain, 0.0, 1.0, "-", lo_open=True)
        if max_speed is not None:
            self.max_speed = check_positive("servo max_speed", max_speed, "m/s")
        self._write_settings()

    @property
    def modes(self) -> dict:
        """The control of each axis: {axis: (mode, value)}."""
        return dict(self._modes)

    # ------------------------------------------------------------------ read-out
    def wall_positions(self) -> np.ndarray:
        """Plane points of the six walls now, (6, 3) [m] (-x, +x, -y, +y, -z, +z)."""
        return self._control.position.numpy().copy()  # (on a CPU numpy() is a view of the live array)

    def spans(self) -> np.ndarray:
        """Box dimensions between opposite walls (3,) [m]."""
        p = self.wall_positions()
        return np.array([p[1, 0] - p[0, 0], p[3, 1] - p[2, 1], p[5, 2] - p[4, 2]])

    def volume(self) -> float:
        """Box volume [m^3]."""
        return float(np.prod(self.spans()))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) corners of the box now [m]."""
        p = self.wall_positions()
        return np.array([p[0, 0], p[2, 1], p[4, 2]]), np.array([p[1, 0], p[3, 1], p[5, 2]])

    def wall_loads(self) -> np.ndarray:
        """Last step's load on each wall, (6, 4): normal force [N], summed contact stiffness [N/m]
        and damping coefficient [N s/m], contact count."""
        return self._control.measured.numpy().copy()

    def stress(self, contacts: dict | None = None) -> np.ndarray:
        """Boundary stress per axis (3,) [Pa]: the mean of the two walls' normal contact force
        over the face area, from the contacts as they are now (what the next step applies; the
        servo's own per-step loads are in :meth:`wall_loads`), or the ``contacts`` dict given."""
        c = self._sim.contacts() if contacts is None else contacts
        return self.stress_from_wall_forces(self._sim._wall_forces(c))

    def stress_tensor(self, contacts: dict | None = None) -> np.ndarray:
        """The Love-Weber stress (3, 3) [Pa], compression positive, of the particles in the box
        over its volume (contacts with the walls included, from the centres to the contact points):
        its diagonal is the walls' :meth:`stress` at equilibrium, and it has the shear components
        the walls cannot measure. From the contacts now, or the ``contacts`` dict given."""

        c = self._sim.contacts() if contacts is None else contacts
        return love_weber_stress(c, self._sim.positions(), self.volume(), separation=self._sim.separation)

    def stress_from_wall_forces(self, wall_forces) -> np.ndarray:
        """:meth:`stress` from the scene's wall forces (W, 3) [N] (each wall's contact force on the
        particles, ``Monitor.wall_forces``)."""
        walls = list(self._control.walls)
        forces = np.asarray(wall_forces, dtype=np.float64)[walls]
        normals = self._sim.model.wall_normal.numpy().astype(np.float64)[walls]
        push = -(forces * normals).sum(axis=1)  # along each wall's outward direction
        s = self.spans()
        area = np.array([s[1] * s[2], s[0] * s[2], s[0] * s[1]])
        return 0.5 * (push[0::2] + push[1::2]) / area

    def strain(self) -> np.ndarray:
        """Engineering strain per axis (3,) [-], compression positive, from ``reference_spans``."""
        return 1.0 - self.spans() / self.reference_spans

    def volumetric_strain(self) -> float:
        """1 - V / V_ref [-], compression positive."""
        return 1.0 - self.volume() / float(np.prod(self.reference_spans))

    def reset_strain(self) -> None:
        """Measure strains from the box as it is now (e.g. at the start of shearing)."""
        self.reference_spans = self.spans()

    # ------------------------------------------------------------------ internals
    def _write_settings(self) -> None:
        s = self._control.settings.numpy()
        s[0], s[1], s[5] = self.gain, self.max_speed, self.drift_gain
        self._control.settings.assign(s)

    def _reanchor(self) -> None:
        """Planes through the current positions for the velocities just set (as the kernel does)."""
        m = self._sim.model
        t = self._sim.time
        origin = m.wall_origin.numpy()
        velocity = m.wall_velocity.numpy().astype(np.float64)
        for slot, w in enumerate(self._control.walls):
            origin[w] = self.wall_positions()[slot] - t * velocity[w]
        m.wall_origin.assign(origin)
