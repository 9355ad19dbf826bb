"""The coupled run: a :class:`warpdem.Simulation` whose scene has a fluid owns one FluidCoupling.

Every ``coupling_interval`` DEM steps the simulation calls :meth:`FluidCoupling.exchange`: the
particles' porosity and drag go to the fluid (Warp kernels, :mod:`coupling.exchange`), the fluid
takes one step of ``coupling_interval * dt`` (JAX, :mod:`coupling.fluid`), and the fluid's force on
each particle comes back and is held for the next interval. Arrays pass between Warp and JAX by
DLPack on the same device (no copy, no host round trip); the two only synchronise their streams.

JAX's float64 needs its x64 mode (``jax.config.update("jax_enable_x64", True)`` or
``JAX_ENABLE_X64=1``); the library never sets it, nor JAX's GPU memory preallocation (by default
JAX takes 75 % of the GPU at its first use, which can starve Warp: set
``XLA_PYTHON_CLIENT_PREALLOCATE=false`` before JAX starts; ``warpdem run`` does for coupled scenes).
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import warp as wp

from warpdem.constants import SPHERE_VOLUME_FACTOR
from warpdem.errors import NumericalSafetyWarning

from .exchange import exchange_kernels
from .fluid import FluidConfig, FluidState, face_average, face_average_back, initial_state, make_step
from .porosity import POROSITY_FLOOR, VOLUME_FRACTION_BITS, deposit_solid_volume
from .sharding import FluidSharding

DEFAULT_TOLERANCE = {"float32": 1e-5, "float64": 1e-10}
_WP_FLOAT = {"float32": wp.float32, "float64": wp.float64}


def jax_device_for(warp_device):
    """The JAX device that shares memory with a Warp device."""
    dev = wp.get_device(warp_device)
    if dev.is_cpu:
        return jax.devices("cpu")[0]
    gpus = [d for d in jax.devices() if d.platform in ("gpu", "cuda")]
    if not gpus:
        raise RuntimeError(f"Warp runs on {dev.alias} but JAX sees no GPU: install jax with CUDA support "
                           "(pip install 'jax[cuda12]'), or run the scene on the CPU")
    return gpus[dev.ordinal]


class FluidCoupling:
    """The fluid of a coupled run and its exchange with the particles of one Simulation.

    ``FluidCoupling(sim)``: the fluid of ``sim``'s scene, coupled to all its particles (what a
    Simulation builds for itself). Over MPI ranks (warpdem.parallel) every rank holds the whole
    fluid and a ``reducer`` sums the ranks' deposits, which are int64 fixed point and so the same
    bits in any order: ``FluidCoupling(None, scene=..., dt=..., device=..., reducer=...)``, then
    :meth:`attach` to each local Simulation (or None) and :meth:`start`. Particles at or past
    ``sim.model.ghost_start`` (ghosts: copies of another rank's) are neither deposited nor pushed.
    """

    def __init__(self, sim, scene=None, dt=None, device=None, reducer=None, start: bool = True):
        scene = sim.scene if sim is not None else scene
        spec = scene.fluid
        self.spec = spec
        self.reducer = reducer
        precision = spec.precision or scene.precision
        if precision == "float64" and not jax.config.jax_enable_x64:
            raise ValueError("the fluid's precision is float64 but JAX's x64 mode is off: call "
                             "jax.config.update('jax_enable_x64', True) before building the Simulation, set "
                             "JAX_ENABLE_X64=1, or add_fluid(precision='float32')")
        self.precision = precision
        self.interval = spec.coupling_interval
        self.dem_dt = float(sim.dt if sim is not None else dt)
        self.dt = spec.coupling_interval * self.dem_dt  # the fluid's time step [s]
        self.config = FluidConfig(
            dims=tuple(spec.cells), lo=tuple(spec.lo), hi=tuple(spec.hi), kinds=spec.kinds(),
            density=spec.density, viscosity=spec.viscosity, dtype=precision, advection=spec.advection,
            tolerance=spec.tolerance or DEFAULT_TOLERANCE[precision])
        self._check_time_step()
        cfg = self.config
        self.device = sim.device if sim is not None else device
        self.jax_device = jax_device_for(self.device)
        # the fluid split over several JAX devices (None: all of it on the Warp device's)
        self.sharding = FluidSharding(cfg.dims, spec.devices, self.jax_device) if spec.devices > 1 else None
        self._step = make_step(self.config)
        fl = _WP_FLOAT[precision]
        (self._radius_kernel, self._drag_kernel, self._deposit_kernel, self._faces_kernel, self._porosity_kernel,
         self._force_kernel) = exchange_kernels(_WP_FLOAT[scene.precision], fl, spec.drag_law,
                                                bool(scene.particles.is_superquadric.any()))
        dev = self.device
        self._origin = wp.vec3d(*cfg.lo)
        self._spacing = wp.vec3d(*cfg.spacing)
        self._dims = wp.vec3i(*cfg.dims)
        self._periodic = wp.vec3i(*(int(cfg.periodic(a)) for a in range(3)))
        self._solid = wp.zeros(cfg.dims, dtype=wp.int64, device=dev)
        self.porosity = wp.zeros(cfg.dims, dtype=fl, device=dev)
        self._smoother = None  # the porosity's diffusion smoothing (coupling.smoothing), only where asked for
        if spec.smoothing_length is not None:
            from .smoothing import PorositySmoother

            self._smoother = PorositySmoother(spec.smoothing_length, cfg.spacing, cfg.dims,
                                              [cfg.periodic(a) for a in range(3)], fl, dev)
        # the porosity the flow was solved with (one way: the clear fluid's ones); a particle's
        # interstitial velocity is the flow's superficial velocity over it
        self.flow_porosity = self.porosity if spec.two_way else wp.ones(cfg.dims, dtype=fl, device=dev)
        self._k_sum = [wp.zeros(cfg.face_shape(a), dtype=wp.int64, device=dev) for a in range(3)]
        self._kv_sum = [wp.zeros(cfg.face_shape(a), dtype=wp.int64, device=dev) for a in range(3)]
        self.face_drag = [wp.zeros(cfg.face_shape(a), dtype=fl, device=dev) for a in range(3)]
        self.face_drag_velocity = [wp.zeros(cfg.face_shape(a), dtype=fl, device=dev) for a in range(3)]
        self._solid_sum = [wp.zeros(cfg.face_shape(a), dtype=wp.int64, device=dev) for a in range(3)]
        self._plain_k_sum = [wp.zeros(cfg.face_shape(a), dtype=wp.int64, device=dev) for a in range(3)]
        # per face, the porosity the fluid's pressure gradient acts through (exchange.finish_faces)
        self.pressure_porosity = [wp.zeros(cfg.face_shape(a), dtype=fl, device=dev) for a in range(3)]
        # per face, the fluid's solid volume over the particles' deposited there (one way: 1, the
        # clear fluid has none; each particle takes -V grad p as it is)
        make = wp.zeros if spec.two_way else wp.ones
        self.pressure_share = [make(cfg.face_shape(a), dtype=fl, device=dev) for a in range(3)]
        self._share_out = self.pressure_share if spec.two_way else [wp.zeros_like(x) for x in self.pressure_share]
        # max k, max |k v_a|, max k / m over the particles (order-independent atomics; the ranks' max)
        self._largest = wp.zeros(3, dtype=wp.float64, device=dev)
        # the unit of the solid-volume sums: the whole scene's largest particle, the same on every rank
        self._volume_unit = SPHERE_VOLUME_FACTOR * float(scene.particles.radius.max()) ** 3 * 2.0**-VOLUME_FRACTION_BITS
        if not spec.two_way:
            with jax.default_device(self.jax_device):
                dt_np = np.dtype(precision)
                self._one_way = self._on_mesh((jnp.ones(cfg.dims, dt_np),
                                               [jnp.zeros(cfg.face_shape(a), dt_np) for a in range(3)]))
                self._one_way_faces = self._on_mesh([jnp.ones(cfg.face_shape(a), dt_np) for a in range(3)])
        self.pressure_gradient = tuple(jnp.zeros(cfg.face_shape(a), np.dtype(precision)) for a in range(3))
        self._boundary_values = spec.boundary_values(0.0)
        self.velocity = None  # the fluid's face velocities on the Warp device (what its kernels read)
        self.info: dict = {}
        self.exchanges = 0
        self._jax_views = None
        self.state: FluidState | None = None
        self.attach(sim)
        if start:
            self.start()

    def attach(self, sim) -> None:
        """Couple the particles of ``sim`` (None: this rank has none now); the fluid state stays."""
        self.sim = sim
        n = sim.model.particle_count if sim is not None else 0
        dev = self.device
        self._work_count = wp.zeros(1, dtype=wp.int32, device=dev)
        self._work = wp.zeros(max(n, 1), dtype=wp.int32, device=dev)
        self._equivalent_radius = wp.zeros(n, dtype=wp.float64, device=dev)
        self.particle_drag_coefficient = wp.zeros(n, dtype=wp.float64, device=dev)
        self.particle_drag_force = wp.zeros(n, dtype=wp.vec3d, device=dev)  # sorted order
        self.particle_pressure_force = wp.zeros(n, dtype=wp.vec3d, device=dev)  # sorted order

    def start(self) -> None:
        """The fluid at rest in the particles' porosity now (collective over the reducer's ranks)."""
        self._deposit_porosity()
        self._set_state(initial_state(self.config, None if not self.spec.two_way else wp.to_jax(self.porosity),
                                      self.jax_device))

    def _on_mesh(self, tree):
        """``tree``'s arrays where the fluid lives (split over the devices, or as they are)."""
        return tree if self.sharding is None else self.sharding.put_all(tree)

    def _set_state(self, state: FluidState) -> None:
        self.state = self._on_mesh(state)
        self.velocity = (state.velocity if self.sharding is None
                         else tuple(self.sharding.gather(u) for u in self.state.velocity))

    # ------------------------------------------------------------------ checks
    def _check_time_step(self) -> None:
        cfg = self.config
        h = float(cfg.spacing.min())
        viscous = cfg.density * h * h / (6.0 * cfg.viscosity)
        if self.dt > viscous:
            raise ValueError(
                f"fluid time step {self.dt:.4g} s (coupling_interval {self.interval} x DEM dt {self.dem_dt:.4g} s) "
                f"is above the explicit viscous limit rho h^2 / (6 mu) = {viscous:.4g} s of {h:.4g} m cells: "
                f"lower coupling_interval to <= {max(1, int(viscous / self.dem_dt))} or use larger cells")

    # ------------------------------------------------------------------ exchange
    def _grid_inputs(self):
        return [self._origin, self._spacing, self._dims, self._periodic]

    def _particles(self):
        """(model, state) of the attached particles, or None."""
        return (self.sim.model, self.sim.solver.state) if self.sim is not None else None

    def _sum(self, arrays) -> None:
        if self.reducer is not None:
            self.reducer.sum_int64(arrays)

    def _deposit_porosity(self) -> None:
        self._solid.zero_()
        particles = self._particles()
        if particles is not None:
            m, st = particles
            wp.launch(self._radius_kernel, m.particle_count,
                      inputs=[st.radius, st.shape, st.particle_id, m.ghost_start, m.shape_volume],
                      outputs=[self._equivalent_radius], device=self.device)
            cfg = self.config
            deposit_solid_volume(st.position, self._equivalent_radius, cfg.lo, cfg.spacing, cfg.dims,
                                 [cfg.periodic(a) for a in range(3)], self._volume_unit, self._solid,
                                 self._work_count, self._work, self.device)
        self._sum([self._solid])
        wp.launch(self._porosity_kernel, self.config.dims,
                  inputs=[self._solid, self._volume_unit, self.config.cell_volume, POROSITY_FLOOR],
                  outputs=[self.porosity], device=self.device)
        if self._smoother is not None:
            self._smoother(self.porosity)

    def exchange(self, time: float | None = None) -> None:
        """One coupling step at ``time`` [s] (default: the simulation's time; see the module
        docstring). Collective over the reducer's ranks."""
        self._deposit_porosity()
        self._deposit_drag()
        self._fluid_step(self.sim.time if time is None else time)
        self._forces()
        self.exchanges += 1
        self._check_solve(time)

    def _deposit_drag(self) -> None:
        """Each particle's drag coefficient, then K and Kv on the faces."""
        cfg, particles = self.config, self._particles()
        self._largest.zero_()
        if particles is not None:
            m, st = particles
            wp.launch(self._drag_kernel, m.particle_count,
                      inputs=[st.position, st.velocity, st.material, self._equivalent_radius, m.material_density,
                              self.porosity, self.flow_porosity, *[wp.from_jax(u) for u in self.velocity],
                              *self._grid_inputs(),
                              self.spec.density, self.spec.viscosity],
                      outputs=[self.particle_drag_coefficient, self._largest], device=self.device)
        if self.reducer is not None:
            self.reducer.max_float64(self._largest)
        for a in range(3):
            self._k_sum[a].zero_()
            self._kv_sum[a].zero_()
            self._solid_sum[a].zero_()
            self._plain_k_sum[a].zero_()
        if particles is not None:
            wp.launch(self._deposit_kernel, m.particle_count,
                      inputs=[st.position, st.velocity, self.particle_drag_coefficient, self._largest,
                              self.flow_porosity, self._equivalent_radius, 1.0 / self._volume_unit,
                              *self._grid_inputs()],
                      outputs=[*self._k_sum, *self._kv_sum, *self._solid_sum, *self._plain_k_sum],
                      device=self.device)
        self._sum(self._k_sum + self._kv_sum + self._solid_sum + self._plain_k_sum)
        for a in range(3):
            wp.launch(self._faces_kernel, cfg.face_shape(a),
                      inputs=[self._k_sum[a], self._kv_sum[a], self._largest, a, cfg.dims[a], int(cfg.periodic(a)),
                              cfg.cell_volume, self._solid_sum[a], self._volume_unit, self.flow_porosity, self._dims,
                              self._periodic, self._plain_k_sum[a]],
                      outputs=[self.face_drag[a], self.face_drag_velocity[a], self._share_out[a],
                               self.pressure_porosity[a]],
                      device=self.device)

    def _fluid_step(self, time: float) -> None:
        """The JAX step on the Warp fields (DLPack views; the streams synchronised both ways)."""
        wp.synchronize_device(self.device)  # Warp's stream done before JAX reads the arrays
        if self.spec.two_way:
            if self._jax_views is None:  # JAX views of the Warp fields: made once, read at every step
                self._jax_views = (wp.to_jax(self.porosity), [wp.to_jax(k) for k in self.face_drag],
                                   [wp.to_jax(k) for k in self.face_drag_velocity],
                                   [wp.to_jax(e) for e in self.pressure_porosity])
            porosity, drag, drag_velocity, pressure_porosity = self._on_mesh(self._jax_views)
        else:
            porosity, drag = self._one_way
            drag_velocity = drag
            pressure_porosity = self._one_way_faces
        self._boundary_values = self.spec.boundary_values(time).astype(np.dtype(self.precision))
        values = self._on_mesh(jax.device_put(self._boundary_values, self.jax_device))
        state, gradient, self.info = self._step(self.state, porosity, drag, drag_velocity, pressure_porosity, values,
                                                self.dt)
        self._set_state(state)
        self.pressure_gradient = gradient if self.sharding is None else tuple(self.sharding.gather(g)
                                                                              for g in gradient)
        jax.block_until_ready((self.state, self.velocity, self.pressure_gradient))  # before Warp reads them

    def _forces(self) -> None:
        """The fluid's force on each particle, held for the coupling interval."""
        particles = self._particles()
        if particles is None:
            return
        m, st = particles
        wp.launch(self._force_kernel, m.particle_count,
                  inputs=[st.position, st.velocity, st.particle_id, self._equivalent_radius,
                          self.particle_drag_coefficient, self.flow_porosity, *[wp.from_jax(u) for u in self.velocity],
                          *[wp.from_jax(g) for g in self.pressure_gradient], *self.pressure_share, *self._grid_inputs(),
                          self.spec.density, wp.vec3d(*m.gravity)],
                  outputs=[self.sim.solver.external_force, self.particle_drag_force, self.particle_pressure_force],
                  device=self.device)

    def _check_solve(self, time: float | None) -> None:
        iterations = int(self.info["iterations"])
        if iterations >= self.config.max_iterations:
            time = self.sim.time if time is None else time
            warnings.warn(
                f"fluid pressure solve at t = {time:.6g} s stopped at its cap of {iterations} iterations "
                f"with relative residual {float(self.info['residual']):.3g} (tolerance {self.config.tolerance:.1g}); "
                "usual causes: a porosity or drag that changes by orders of magnitude between cells, or a fluid "
                "time step far above the bed's response time; use a smaller coupling_interval",
                NumericalSafetyWarning, stacklevel=3)

    def response_time(self) -> float:
        """The shortest particle response time to drag m_i / k_i [s] at the last exchange (inf
        before one, or without drag); over all ranks."""
        rate = float(self._largest.numpy()[2]) if self.exchanges else 0.0  # max k / m
        return 1.0 / rate if rate > 0.0 else float("inf")

    def check_stability(self, time: float | None = None) -> None:
        """Warn (NumericalSafetyWarning) where the fluid step outruns what its explicit parts allow:
        the drag force is held for a fluid step, so the step must stay below the particles'
        response time m/k (CFDEMcoupling's coupling-interval check); and the Courant number."""
        time = self.sim.time if time is None else time
        tau = self.response_time()
        if self.dt > 0.5 * tau:
            limit = max(1, int(0.5 * tau / self.dem_dt))
            warnings.warn(
                f"t = {time:.6g} s: the fluid step {self.dt:.3g} s exceeds half the shortest particle "
                f"response time to drag m/k = {tau:.3g} s; the drag force held over a fluid step then over-"
                f"corrects the slip (oscillation, then blow-up). Use coupling_interval <= {limit}",
                NumericalSafetyWarning, stacklevel=3)
        courant = float(self.info.get("courant", 0.0))
        if courant > 0.5:
            warnings.warn(
                f"t = {time:.6g} s: fluid Courant number {courant:.2f} > 0.5 (explicit advection); "
                "use a smaller coupling_interval or larger cells", NumericalSafetyWarning, stacklevel=3)

    # ------------------------------------------------------------------ restart
    def state_arrays(self) -> dict:
        """The fluid state a restart needs, name -> numpy (velocities, pressure, last porosity)."""
        out = {f"fluid/velocity_{'xyz'[a]}": np.asarray(u) for a, u in enumerate(self.state.velocity)}
        out["fluid/pressure"] = np.asarray(self.state.pressure)
        out["fluid/porosity"] = np.asarray(self.state.porosity)
        return out

    def restore_state_arrays(self, arrays: dict) -> None:
        put = lambda name: jax.device_put(np.asarray(arrays[name], np.dtype(self.precision)), self.jax_device)  # noqa: E731
        self._set_state(FluidState(tuple(put(f"fluid/velocity_{c}") for c in "xyz"), put("fluid/pressure"),
                                   put("fluid/porosity")))

    # ------------------------------------------------------------------ reports
    def fields(self) -> dict:
        """The fluid now, as numpy:

        - porosity (cells): the porosity the flow was solved with (one way: the particles', which
          the drag reads; the flow itself saw none), pressure (cells) [Pa], excess over hydrostatic;
        - velocity (cells, 3) [m/s]: interstitial, at cell centres (the mean of each cell's faces);
        - flux_x, flux_y, flux_z (face arrays) [m/s]: the superficial velocity eps u through each face,
          positive along +axis (n + 1 faces along a bounded axis, n along a periodic one);
        - boundary_pressure_x-, ... (one per bounded side; the cells' shape without that axis) [Pa]:
          the prescribed value on a pressure side; on a velocity or wall side, the edge cells'
          pressure carried half a cell by the gradient the face's momentum balance gives."""
        cfg = self.config
        centre, flux = [], {}
        eps = np.asarray(self.state.porosity, np.float64)
        for a in range(3):  # (the fluid's own averages, on the host)
            u = np.asarray(self.state.velocity[a], np.float64)
            centre.append(np.asarray(face_average_back(u, a, cfg.periodic(a)), np.float64))
            flux[f"flux_{'xyz'[a]}"] = u * np.asarray(face_average(eps, a, cfg.periodic(a)), np.float64)
        pressure = np.asarray(self.state.pressure, np.float64)
        out = {"porosity": eps if self.spec.two_way else self.porosity.numpy().astype(np.float64),
               "pressure": pressure, "velocity": np.stack(centre, axis=-1), **flux}
        for a in range(3):
            if cfg.periodic(a):
                continue
            g = np.asarray(self.pressure_gradient[a], np.float64)
            half = 0.5 * cfg.spacing[a]
            for side, (cell, face, sign) in enumerate(((0, 0, -1.0), (-1, -1, 1.0))):
                name = f"boundary_pressure_{'xyz'[a]}{'-+'[side]}"
                if cfg.kinds[a][side] == "pressure":
                    out[name] = np.full(np.take(pressure, cell, a).shape, float(self._boundary_values[a, side]))
                else:
                    out[name] = np.take(pressure, cell, a) + sign * half * np.take(g, face, a)
        return out

    def particle_forces(self) -> dict:
        """The fluid's force on each of the attached Simulation's particles, as held since the last
        exchange, (N, 3) [N] in its particle order (ghosts left out): ``drag`` k (u - v),
        ``pressure_gradient`` -V grad p of the excess pore pressure, ``buoyancy`` -rho_f V g (the
        hydrostatic part) and their sum ``total`` (what the particle is pushed by). Zero for a
        particle outside the fluid's box."""
        if self.sim is None:
            return {name: np.zeros((0, 3)) for name in ("drag", "pressure_gradient", "buoyancy", "total")}
        m, st = self.sim.model, self.sim.solver.state
        ids = st.particle_id.numpy()
        own = ids < m.ghost_start
        out = {}
        for name, sorted_values in (("drag", self.particle_drag_force), ("pressure_gradient", self.particle_pressure_force)):
            values = np.zeros((m.ghost_start, 3))
            values[ids[own]] = sorted_values.numpy()[own]
            out[name] = values
        out["total"] = self.sim.solver.external_force.numpy()[:m.ghost_start].astype(np.float64)
        out["buoyancy"] = out["total"] - out["drag"] - out["pressure_gradient"]
        return out

    def drag_totals(self) -> tuple[np.ndarray, np.ndarray]:
        """(drag on the particles summed, drag on the fluid summed) [N] of the last exchange: equal
        and opposite (momentum conservation between the phases)."""
        on_particles = self.particle_drag_force.numpy().sum(axis=0)
        cfg = self.config
        on_fluid = np.zeros(3)
        for a in range(3):
            k = self.face_drag[a].numpy().astype(np.float64)
            kv = self.face_drag_velocity[a].numpy().astype(np.float64)
            u = np.asarray(self.state.velocity[a], np.float64)
            volume = np.full(cfg.face_shape(a), cfg.cell_volume)
            if not cfg.periodic(a):
                index = [slice(None)] * 3
                for end in (0, -1):
                    index[a] = end
                    volume[tuple(index)] *= 0.5
            on_fluid[a] = float(((k * u - kv) * volume).sum())
        return on_particles, -on_fluid

    def summary(self) -> str:
        i = self.info
        if not i:
            return "fluid                 no fluid step yet"
        return (f"fluid                 {self.exchanges} steps of {self.dt:.4g} s ({self.interval} DEM steps each), "
                f"{tuple(self.config.dims)} cells, last pressure solve {int(i['iterations'])} iterations "
                f"(residual {float(i['residual']):.2g}), Courant number {float(i['courant']):.3g}, continuity error "
                f"{float(i['continuity']):.2g}")

