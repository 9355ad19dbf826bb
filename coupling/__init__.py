"""CFD-DEM coupling of warpdem particles with a fluid on jax-cfd's grid (unresolved, volume averaged).

- ``coupling.fluid``: the fluid step in JAX (volume-averaged flow, model A, staggered grid,
  implicit drag, a preconditioned pressure solve; ``coupling.jaxcfd_compat`` holds the only
  jax-cfd import);
- ``coupling.porosity``, ``coupling.drag``, ``coupling.exchange``: Warp kernels for the cell
  porosity, the drag laws and the exchange between particles and faces;
- ``coupling.coupled``: ``FluidCoupling``, which a ``warpdem.Simulation`` of a scene with
  ``add_fluid`` owns and calls every coupling interval.

Every jax / jax-cfd import of the project lives in this package, so ``import warpdem`` and dry
scenes never import JAX. See docs/coupling.md.
"""
