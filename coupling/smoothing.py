"""Diffusion-based coarse graining of the porosity field (Sun & Xiao 2015, Int. J. Multiphase Flow
71; Capecelatro & Desjardins 2013 for the same idea with an implicit solve).

The cell porosity deposited from the particles is smoothed by solving the diffusion equation

    d eps / d tau = laplacian(eps),   0 < tau < T = b^2 / 4,

on the fluid grid, which convolves the field with a Gaussian kernel exp(-r^2 / b^2) of bandwidth
``b`` = ``[fluid] smoothing_length`` [m]: the physical width of the averaging, set by the user
(a few particle diameters) and the same whatever the cells. It is what makes the coupling
grid-independent where cells are comparable to the particles, and it damps the cell-scale
feedback behind grid-locked layers in fluidised beds (docs/coupling.md, "Smoothing").

Explicit steps of the 7-point Laplacian, each of pseudo-time dtau <= 1 / (2 sum_a h_a^-2) (the
largest that keeps every new value a convex combination of old ones: no new extrema, the
porosity stays within its floor and 1); walls are no-flux (a mirror cell), periodic axes wrap.
The steps conserve the total void (and solid) volume to round-off, and for any grid the discrete
field's second moment grows by exactly 2 T = b^2 / 2 per axis away from walls (the variance of
the kernel): tests/test_coupling_smoothing.py checks both. Each step is a stencil per cell,
no atomics: the same bits on every run, device and rank.
"""

import functools
import math

import numpy as np
import warp as wp


def smoothing_steps(bandwidth: float, spacing) -> tuple[int, float]:
    """(explicit steps, pseudo-time per step) that diffuse to T = b^2 / 4 on cells of ``spacing``
    [m]: the fewest steps within the positivity limit 1 / (2 sum h^-2)."""
    total = 0.25 * bandwidth * bandwidth
    limit = 1.0 / (2.0 * float(np.sum(1.0 / np.asarray(spacing, np.float64) ** 2)))
    steps = max(1, math.ceil(total / limit * (1.0 - 1e-12)))
    return steps, total / steps


@functools.cache
def diffusion_kernel(fl):
    """One explicit diffusion step for fields of float type ``fl``."""

    @wp.func
    def neighbour(field: wp.array3d(dtype=fl), i: int, j: int, k: int, a: int, step: int, dims: wp.vec3i,
                  periodic: wp.vec3i):
        index = wp.vec3i(i, j, k)
        n = index[a] + step
        if n < 0 or n >= dims[a]:
            if periodic[a] != 0:
                n = (n + dims[a]) % dims[a]
            else:
                n = index[a]  # a wall: the mirror cell, no flux
        index[a] = n
        return field[index[0], index[1], index[2]]

    @wp.kernel(enable_backward=False, module="unique")
    def diffuse(source: wp.array3d(dtype=fl), dims: wp.vec3i, periodic: wp.vec3i, coefficient: wp.vec3d,
                target: wp.array3d(dtype=fl)):
        # target = source + dtau * laplacian(source); coefficient[a] = dtau / h_a^2
        i, j, k = wp.tid()
        centre = wp.float64(source[i, j, k])
        change = wp.float64(0.0)
        for a in range(3):
            if dims[a] > 1:
                change += coefficient[a] * (wp.float64(neighbour(source, i, j, k, a, -1, dims, periodic))
                                            + wp.float64(neighbour(source, i, j, k, a, 1, dims, periodic))
                                            - wp.float64(2.0) * centre)
        target[i, j, k] = fl(centre + change)

    return diffuse


class PorositySmoother:
    """Smooths a porosity field in place by diffusion of bandwidth ``bandwidth`` [m] on cells of
    ``spacing`` [m] (dims cells; ``periodic`` per axis)."""

    def __init__(self, bandwidth: float, spacing, dims, periodic, dtype, device):
        self.steps, dtau = smoothing_steps(bandwidth, spacing)
        self.kernel = diffusion_kernel(dtype)
        self.coefficient = wp.vec3d(*(dtau / float(h) ** 2 for h in spacing))
        self.dims, self.periodic = wp.vec3i(*dims), wp.vec3i(*(int(p) for p in periodic))
        self.scratch = wp.zeros(tuple(dims), dtype=dtype, device=device)
        self.device = device

    def __call__(self, field) -> None:
        a, b = field, self.scratch
        for _ in range(self.steps):
            wp.launch(self.kernel, a.shape, inputs=[a, self.dims, self.periodic, self.coefficient], outputs=[b],
                      device=self.device)
            a, b = b, a
        if a is not field:  # an odd number of steps ended in the scratch field
            wp.copy(field, a)
