"""CFD-DEM coupling of warpdem particles with a jax-cfd fluid grid (unresolved, volume averaged).

So far: ``coupling.porosity``, the cell porosity field from the particles (exact sphere-cell
intersection volumes, a Warp kernel, deterministic), and ``coupling.drag``, drag laws as Warp
functions (Ergun/Wen-Yu with Gidaspow's switch, Di Felice, Beetstra). The fluid model, the face
averaging and the exchange are still to come (the coupling issue). Every jax / jax-cfd import of the project lives in this
package, so that ``import warpdem`` never imports JAX.
"""
