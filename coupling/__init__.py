"""CFD-DEM coupling of warpdem particles with a jax-cfd fluid grid (unresolved, volume averaged).

Not implemented yet: see the coupling issue. Every jax / jax-cfd import of the project lives in this
package, so that ``import warpdem`` never imports JAX.
"""
