"""The time stepper: rebuild-if-needed, then one fused force-and-integrate kernel, per step.

Steps run in blocks. A block is captured once as a graph (the rebuild sits in a conditional
node, ``wp.capture_if``) and replayed: a CUDA graph on CUDA, Warp's CPU graph on the CPU, where
replay removes most of the Python overhead per step (5x faster for a 64-particle scene).
Nothing inside a block allocates or synchronises with the host; after each block the host reads
the status word once (see :mod:`warpdem.status`) and regrows the neighbour list or raises.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from warpdem.engine import groups
from warpdem.engine import status as st
from warpdem.engine.capacity import available_memory, check_list_growth, check_mesh_candidate_growth
from warpdem.engine.detection import NeighborList
from warpdem.engine.model import Model, State
from warpdem.engine.step_kernels import step_kernels
from warpdem.engine.tuning import StepTuning, make_pack_kernel, make_pack_motion_kernel
from warpdem.errors import SimulationError
from warpdem.shapes.superquadric.pair_pass import make_superquadric_pass
from warpdem.specimen.box import WallControl
from warpdem.specimen.cell import CellControl

MAX_CACHED_GRAPHS = 16


class Solver:
    """Advances a Model's state with a fixed time step ``dt`` [s].

    Args:
        model, state: from :func:`warpdem.model.build_model` (state in scene order).
        dt: time step [s].
        skin: Verlet skin [m]; the list is rebuilt once a particle moved more than skin/2.
        block_steps: steps per block; one graph per block length and parity.
        use_graph: capture and replay blocks as graphs (default True; False launches from Python).
        rebuild_every_step: rebuild the list before every step (for tests of the rebuild logic).
        tuning: how the step kernel is compiled and launched (the same physics, bitwise but for
            the list order's round-off; default: the measured best, with ``WARPDEM_STEP_TUNING``
            applied - see :mod:`warpdem.engine.tuning`).
    """

    def __init__(self, model: Model, state: State, dt: float, skin: float, block_steps: int = 64,
                 use_graph: bool = True, rebuild_every_step: bool = False, neighbor_capacity: int = 16,
                 tuning: StepTuning | None = None):
        if block_steps < 1:
            raise ValueError(f"block_steps = {block_steps}: must be >= 1")
        self.model = model
        self.dt = float(dt)
        self.block_steps = int(block_steps)
        dev = model.device
        self.use_graph = bool(use_graph)
        self.tuning = StepTuning.from_environment() if tuning is None else tuning
        self.neighbors = NeighborList(model, skin, capacity=neighbor_capacity, touching_first=self.tuning.touching_first,
                                      rows_by_id=self.tuning.rows_by_id,
                                      split_pair_solve=self.tuning.split_pair_solve)
        other = State.allocate(model)
        scratch = State.allocate(model)
        # views: (current, scratch-for-rebuild) for each parity of the step counter; the attribute
        # arrays (radius, material, id, shape) are shared by both parities
        self._views = [
            (state, State.combine(other, scratch)),
            (State.combine(other, state), State.combine(state, scratch)),
        ]
        self.parity = 0
        self.status = wp.array(st.initial_status(), dtype=wp.int32, device=dev)
        self.rebuild_flag = wp.ones(1, dtype=wp.int32, device=dev)
        # the step index at the start of the current block (float64, exact to 2^53): kernels take
        # t = (clock + block_step) dt, the same bits however the run was cut into blocks
        self.clock = wp.zeros(1, dtype=wp.float64, device=dev)
        self.neighbors.clock, self.neighbors.dt = self.clock, self.dt  # a rebuild places the meshes at its step
        self.step_kernel, self.evaluate_kernel = step_kernels(model.config, self.tuning)
        self.pair_pass = make_superquadric_pass(model.config, self.tuning) if model.config.superquadrics else None
        # (x, y, z, r) of each parity's state for the step's neighbour reads (engine/tuning.py)
        packed_count = model.particle_count if self.tuning.packed_gather else 1
        vec4 = wp.types.vector(4, model.config.float_type)
        self._packed = [wp.zeros(packed_count, dtype=vec4, device=dev) for _ in range(2)]
        # (v, w) of each parity's state, two 4-vectors a particle (engine/tuning.py)
        motion_count = 2 * model.particle_count if self.tuning.packed_motion else 1
        self._motion = [wp.zeros(motion_count, dtype=vec4, device=dev) for _ in range(2)]
        # the specimen box's servo state (None without one); its kernel runs after every step
        self.wall_control = WallControl(model, model.specimen_walls, 0.0) if model.config.wall_loads else None
        self._no_wall_load = wp.zeros((1, 4), dtype=wp.int64, device=dev)
        # the deformable periodic cell's control (None without one); its kernels run after every step
        self.cell_control = CellControl(model) if model.config.deforming_cell else None
        self._no_cell_load = wp.zeros((3, 1), dtype=model.vec3, device=dev)
        # a force per particle [N], scene order, that the step adds to gravity and the contacts
        # (the pore fluid's; held between coupling steps); one unused entry without one
        self.external_force = wp.zeros(model.particle_count if model.config.external_force else 1,
                                       dtype=model.vec3, device=dev)
        self._graphs = {}  # (parity, length) -> captured graph
        self.regrowths = 0  # neighbour-list (or mesh-candidate) reallocations so far
        self.regrids = 0  # new cell grids as a deforming periodic cell changed its lengths (_follow_cell)
        self._launches = None
        self._specimen_control_now = None
        self._refresh_launches = [None, None]
        # layout of the superquadric pair pass: None: the entries to solve compacted into a work
        # list on a GPU (every lane of a warp then has a solve), one thread per row on a CPU;
        # 0: compacted anywhere; k > 0: k threads per row. Set it before the first step, or call
        # _invalidate() after.
        self.pair_threads_per_row = None
        # True: the specimen's control (a box's walls, a cell's rates) is not launched after each
        # step; the caller launches it (control_specimen_now) after each single step
        # (warpdem.parallel sums the loads first)
        self.specimen_controlled_outside = False
        # squared displacement that triggers a rebuild; negative: every step
        self._trigger = -1.0 if rebuild_every_step else (0.5 * self.neighbors.skin) ** 2
        # the same for a mesh's travel [m] (its half: particle and mesh each move up to skin / 2)
        self._trigger_distance = -1.0 if rebuild_every_step else self.neighbors.skin

    @property
    def state(self) -> State:
        """The current state (sorted order)."""
        return self._views[self.parity][0]

    # ------------------------------------------------------------------ launches
    def _rebuild(self, block_step: int) -> None:
        current, scratch = self._views[self.parity]
        self.neighbors.rebuild(current, scratch, self.status, self.rebuild_flag, block_step)
        self.refresh_packed()

    def refresh_packed(self) -> None:
        """Rewrite the packed copies of the current state - (x, y, z, r) and (v, w) where the
        tuning uses them - after a rebuild or the host changed the state (a launch, so it may be
        captured)."""
        launches = self._refresh_launches[self.parity]
        if launches is None:  # recorded once per parity: the arguments never change
            current, ft = self._views[self.parity][0], self.model.config.float_type
            n, dev = self.model.particle_count, self.model.device
            launches = []
            if self.tuning.packed_gather:
                launches.append(wp.launch(make_pack_kernel(ft), n, inputs=[current.position, current.radius],
                                          outputs=[self._packed[self.parity]], device=dev, record_cmd=True))
            if self.tuning.packed_motion:
                launches.append(wp.launch(make_pack_motion_kernel(ft), n,
                                          inputs=[current.velocity, current.angular_velocity],
                                          outputs=[self._motion[self.parity]], device=dev, record_cmd=True))
            self._refresh_launches[self.parity] = launches
        for launch in launches:
            launch.launch()

    def step_groups(self, parity: int) -> dict:
        """The step kernel's argument groups from ``parity``'s state (engine/groups.py)."""
        m, nl = self.model, self.neighbors
        wc, cc = self.wall_control, self.cell_control
        inverse_units = (0.0, 0.0, 0.0) if wc is None else tuple(1.0 / u for u in m.load_units)
        cur, out = self._views[parity][0], self._views[1 - parity][0]
        return dict(
            state=groups.state_group(m, cur, self._packed[parity], self._motion[parity]),
            attrs=groups.attribute_group(m, cur), nbrs=groups.neighbor_group(m, nl), walls=groups.wall_group(m, nl),
            meshes=groups.mesh_group(m, nl), materials=groups.material_group(m), shapes=groups.shape_group(m),
            domain=groups.domain_group(m, 2.0 * m.radius_max + nl.skin),
            settings=groups.settings_group(m, self.dt, self.clock, self.external_force, self._trigger,
                                           0.5 * self._trigger_distance, inverse_units),
            block_step=0,
            out=groups.state_group(m, out, self._packed[1 - parity], self._motion[1 - parity]),
            outputs=groups.step_output_group(m, self._no_wall_load if wc is None else wc.wall_load,
                                             self._no_cell_load if cc is None else cc.cell_load, self.status,
                                             self.rebuild_flag),
            reports=groups.report_group(m),
        )

    def _record_step_launches(self):
        m = self.model
        return [wp.launch(self.step_kernel, m.particle_count,
                          inputs=groups.by_name(self.step_kernel, self.step_groups(parity)), device=m.device,
                          block_dim=self.tuning.block_dim, record_cmd=True) for parity in (0, 1)]

    def _record_control_launches(self):
        """The specimen's update after each step, as (launch, takes block_step): the walls of a
        specimen box, or the reduction and the rates of a deformable cell (empty without either).
        With ``specimen_controlled_outside`` the control itself is left to control_specimen_now
        (a cell's reduction stays: it is this Simulation's own part of the loads)."""
        wc, cc, m = self.wall_control, self.cell_control, self.model
        if cc is not None:
            reduce = wp.launch(cc.reduce_kernel, cc.chunks,
                               inputs=[cc.cell_load, self._views[0][0].particle_id, m.ghost_start,
                                       wp.vec3d(*(1.0 / u for u in cc.units)), m.particle_count, self.status],
                               outputs=[cc.sums], device=m.device, record_cmd=True)
            if self.specimen_controlled_outside:
                return [(reduce, False)]
            return [(reduce, False), (self._launch_specimen_control(record_cmd=True), False)]
        if wc is not None and not self.specimen_controlled_outside:
            return [(self._launch_specimen_control(record_cmd=True), True)]
        return []

    def _launch_specimen_control(self, record_cmd: bool = False):
        """The specimen's update for the step just taken from its summed loads: the walls of a
        specimen box (block_step 0: the clock's step) or the rates of a deformable cell."""
        wc, cc, m = self.wall_control, self.cell_control, self.model
        if cc is not None:
            return wp.launch(cc.control_kernel, 1,
                             inputs=[cc.sums, wp.vec3d(*cc.units), cc.mode, cc.target, cc.settings, cc.drift, cc.length,
                                     cc.measured, m.cell, wp.float64(self.dt), self.status],
                             device=m.device, record_cmd=record_cmd)
        return wp.launch(wc.kernel, 1,
                         inputs=[wc.wall_load, wc.box_walls, wc.mode, wc.target, wc.settings, wc.drift, wc.position,
                                 wc.measured, m.wall_origin, m.wall_normal, m.wall_velocity, self.clock,
                                 wp.float64(self.dt), 0, self.status],
                         device=m.device, record_cmd=record_cmd)

    @property
    def specimen_load_sums(self):
        """The int64 fixed-point sums of the specimen's loads the control reads (the walls'
        ``wall_load``, a cell's ``sums``; None without a specimen): over MPI ranks each rank's
        hold its own particles' part, which the caller sums before control_specimen_now."""
        if self.cell_control is not None:
            return self.cell_control.sums
        return None if self.wall_control is None else self.wall_control.wall_load

    def _record_pair_launches(self):
        """The superquadric pair pass for each parity: a list of launches (empty without
        superquadrics). On a GPU the entries to solve are compacted first (one solve per thread);
        on a CPU threads take rows; ``pair_threads_per_row`` chooses (0: compacted, k: k threads
        a row)."""
        m, nl, sq = self.model, self.neighbors, self.pair_pass
        if sq is None:
            return [[], []]
        ft, v3, n = m.config.float_type, m.vec3, m.particle_count
        threads = self.pair_threads_per_row
        compacted = threads == 0 or (threads is None and wp.get_device(m.device).is_cuda)
        launches = []
        for cur in (self._views[0][0], self._views[1][0]):
            bodies = [cur.position, cur.velocity, cur.angular_velocity, cur.orientation, cur.radius, cur.material,
                      cur.particle_id, nl.row_key, cur.shape, nl.count, nl.neighbor, nl.spring, nl.warm_start,
                      m.pair_params, m.material_density, m.shape_half_axes, m.shape_exponents, m.shape_volume,
                      m.shape_inertia, v3(*m.box_length), ft(self.dt), self.status]
            results = [nl.pair_gap, nl.pair_force, nl.pair_torque]
            if compacted:
                select_inputs = [cur.velocity, cur.angular_velocity, cur.radius, cur.particle_id, nl.row_key, cur.shape,
                                 nl.count, nl.neighbor, ft(self.dt), self.status, nl.pair_gap, nl.pair_work,
                                 nl.pair_work_count]
                listed = [
                    wp.launch(sq.reset, 1, inputs=[nl.pair_work_count], device=m.device, record_cmd=True),
                    wp.launch(sq.select, (nl.capacity, n), inputs=select_inputs, device=m.device, record_cmd=True),
                ]
                work = nl.pair_work.shape[0]
                if self.tuning.split_pair_solve:
                    finish_count = nl.pair_work_count[1:]
                    midway = [nl.pair_finish_work, finish_count, nl.midway_point, nl.midway_normal]
                    listed += [
                        wp.launch(sq.midway_listed, work, device=m.device, record_cmd=True, inputs=[
                            cur.position, cur.orientation, cur.radius, cur.particle_id, nl.row_key, cur.shape, nl.count,
                            nl.neighbor, nl.spring, nl.warm_start, m.shape_half_axes, m.shape_exponents,
                            v3(*m.box_length), self.status, nl.pair_work, nl.pair_work_count], outputs=results + midway),
                        wp.launch(sq.finish_listed, work, device=m.device, record_cmd=True, inputs=[
                            cur.position, cur.velocity, cur.angular_velocity, cur.orientation, cur.radius, cur.material,
                            cur.particle_id, nl.row_key, cur.shape, nl.neighbor, nl.spring, m.pair_params,
                            m.material_density, m.shape_half_axes, m.shape_exponents, m.shape_volume, m.shape_inertia,
                            v3(*m.box_length), ft(self.dt), nl.pair_work, nl.pair_finish_work, finish_count,
                            nl.midway_point, nl.midway_normal], outputs=results),
                    ]
                else:
                    listed.append(wp.launch(sq.solve_listed, work, inputs=[*bodies, nl.pair_work, nl.pair_work_count],
                                            outputs=results, device=m.device, record_cmd=True))
                launches.append(listed)
            else:
                per_row = threads or 1
                launches.append([wp.launch(sq.solve_rows, (per_row, n), inputs=[*bodies, per_row], outputs=results,
                                           device=m.device, record_cmd=True)])
        return launches

    def control_specimen_now(self, step: int) -> None:
        """The specimen's update for the step just taken, outside the step's launches (with
        ``specimen_controlled_outside``: over MPI ranks the caller first sums each rank's
        ``specimen_load_sums``); the same launch as inside them. A deforming cell's host view and
        grid then follow it, as after a block (``step``: the steps done)."""
        if self._specimen_control_now is None:  # recorded once: its arguments never change
            self._specimen_control_now = self._launch_specimen_control(record_cmd=True)
        self._specimen_control_now.launch()
        if self.cell_control is not None:
            self._follow_cell(step)

    def _launch_steps(self, count: int) -> None:
        """Launch ``count`` steps from the current parity (no host synchronisation)."""
        if self._launches is None:
            self._launches = self._record_step_launches()
            self._pair_launches = self._record_pair_launches()
            self._control_launches = self._record_control_launches()
        for k in range(count):
            wp.capture_if(self.rebuild_flag, on_true=self._rebuild, block_step=k)
            for pair_launch in self._pair_launches[self.parity]:
                pair_launch.launch()
            launch = self._launches[self.parity]
            launch.set_param_by_name("block_step", k)
            launch.launch()
            for control, takes_block_step in self._control_launches:
                if takes_block_step:
                    control.set_param_by_name("block_step", k)
                control.launch()
            self.parity ^= 1

    def _launch_block(self, length: int) -> None:
        """Launch ``length`` steps, replaying a graph captured once per (parity, length)."""
        if not self.use_graph:
            self._launch_steps(length)
            return
        start = self.parity
        key = (start, length)
        if key not in self._graphs:
            if len(self._graphs) >= MAX_CACHED_GRAPHS:  # many different step counts: start afresh
                self._graphs = {}
            with wp.ScopedCapture(device=self.model.device, force_module_load=False) as capture:
                self._launch_steps(length)
            self._graphs[key] = capture.graph
        wp.capture_launch(self._graphs[key])
        self.parity = (start + length) % 2

    @property
    def _graph(self):
        """The graph of a full block from parity 0, if captured (tests look at it)."""
        return self._graphs.get((0, self.block_steps))

    def _invalidate(self) -> None:
        self._graphs = {}
        self._launches = None
        self._specimen_control_now = None  # recorded launches outside the step's (control_specimen_now,
        self._refresh_launches = [None, None]  # refresh_packed per parity)

    # ------------------------------------------------------------------ public
    def rebuild_now(self, step: int = 0) -> None:
        """Force a neighbour-list rebuild at step index ``step`` (used at start and after the radii
        changed), growing as needed."""
        self.clock.assign(np.array([float(step)]))
        self.rebuild_flag.fill_(1)
        while True:
            self._rebuild(0)
            s = self.status.numpy()
            if not s[st.FROZEN]:
                return
            self._recover_overflow(s)

    def _recover_overflow(self, s: np.ndarray) -> None:
        self.regrowths += 1
        nl = self.neighbors
        if s[st.OVERFLOW_NEED] > nl.capacity:
            check_list_growth(nl, int(s[st.OVERFLOW_NEED]), available_memory(self.model.device))
            nl.grow(int(s[st.OVERFLOW_NEED]))
        if s[st.MESH_OVERFLOW_NEED] > nl.mesh_capacity:
            check_mesh_candidate_growth(nl, int(s[st.MESH_OVERFLOW_NEED]), available_memory(self.model.device))
            nl.grow_mesh_candidates(int(s[st.MESH_OVERFLOW_NEED]))
        rebuilds = int(s[st.REBUILD_COUNT])
        fresh = st.initial_status()
        fresh[st.REBUILD_COUNT] = rebuilds
        self.status.assign(fresh)
        self.rebuild_flag.fill_(1)
        self._invalidate()

    def advance(self, steps: int, start_step: int) -> None:
        """Run ``steps`` steps starting at step index ``start_step`` (time start_step dt).

        Raises SimulationError on a non-finite value, with the state left at the last good step
        (``self.state``) and ``self.steps_done`` set to the number of good steps.
        """
        done = 0
        self.steps_done = 0
        while done < steps:
            # blocks end at multiples of block_steps of the run's step count, so that what the host
            # does between blocks (a deforming cell's grid check) happens at the same steps however
            # the run is cut into calls: a checkpoint taken mid-block resumes bitwise
            block = min(self.block_steps - (start_step + done) % self.block_steps, steps - done)
            if block < self.block_steps:  # a partial block goes in powers of two: few graph lengths to capture
                block = 1 << (block.bit_length() - 1)
            start_parity = self.parity
            self.clock.assign(np.array([float(start_step + done)]))
            self._launch_block(block)
            s = self.status.numpy()
            if not s[st.FROZEN]:
                done += block
                self.steps_done = done
                if self.cell_control is not None and not self.specimen_controlled_outside:
                    self._follow_cell(start_step + done, regrid=(start_step + done) % self.block_steps == 0)
                continue
            completed = int(min(s[st.OVERFLOW_STEP], s[st.BAD_STEP]))
            self.parity = (start_parity + completed) % 2
            done += completed
            self.steps_done = done
            if s[st.BAD_STEP] != st.NOT_SET and s[st.BAD_STEP] <= s[st.OVERFLOW_STEP]:
                raise SimulationError(
                    f"non-finite position, velocity or angular velocity at step {start_step + done + 1} "
                    f"(t = {(start_step + done + 1) * self.dt:.6g} s), particle {int(s[st.BAD_PARTICLE])}. "
                    "Usual causes: a time step too large for the stiffness (lower dt_factor), "
                    "particles created overlapping, or a wall moving into a dense packing too fast."
                )
            self._recover_overflow(s)

    def _follow_cell(self, step: int, regrid: bool = True) -> None:
        """After each block of a deforming cell: the host's view of the lengths follows the
        device's; with ``regrid`` (after each whole block: every block_steps steps of the run)
        the grid is rebuilt when its cells (L / dims) come within 2 % of the interaction range
        (the host checks once a block, so a block may strain the cell by less than that), or grew
        to 2.5 times it."""
        m, nl = self.model, self.neighbors
        lengths = self.cell_control.length.numpy()[0]
        m.domain_hi = np.asarray(m.domain_lo, np.float64) + lengths
        reach = 2.0 * m.radius_max + nl.skin
        cell = lengths / np.array(nl.grid.dims)
        if regrid and (cell.min() < 1.02 * reach or cell.max() > 2.5 * reach):  # a block strains < 1 % (cell_control)
            nl.regrid(m.radius_max)  # (with room: detection.DEFORMING_CELL_ROOM)
            self.regrids += 1
            self._invalidate()
            self.rebuild_now(step)

    @property
    def bytes_per_particle(self) -> float:
        """Device memory held by the state buffers and the neighbour list, per particle [B]."""
        arrays = {a.ptr: a.capacity for views in self._views for view in views for a in vars(view).values()}
        arrays.update({a.ptr: a.capacity for a in self._packed + self._motion})
        return sum(arrays.values()) / self.model.particle_count + self.neighbors.bytes_per_particle

    @property
    def rebuild_count(self) -> int:
        return int(self.status.numpy()[st.REBUILD_COUNT])

    @property
    def nonconverged_count(self) -> int:
        """Superquadric contact solves that hit their iteration cap so far (each pair and step once)."""
        return int(self.status.numpy()[st.NONCONVERGED])
