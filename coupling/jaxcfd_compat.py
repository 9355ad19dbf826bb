"""The one place where the project imports jax-cfd (and where its incompatibilities are handled).

jax-cfd 0.2.1 is unmaintained and predates JAX 0.6. Two of its code paths break on current JAX:
``jax.tree_map`` (removed from JAX) and its boundary padding, which hands ``jnp.pad`` the ``None``
it stores for periodic axes. Neither is reached by what we use: the grid geometry
(``grids.Grid``), the one-dimensional Laplacians with boundary conditions
(``array_utils.laplacian_matrix_w_boundaries``) and the fast-diagonalisation transform
(``fast_diagonalization.transform``), which together give the pressure solve's preconditioner.
The volume-averaged step itself (porosity in every term, a variable-coefficient pressure
equation, non-zero pressure boundaries) is not expressible through jax-cfd and is ours
(:mod:`coupling.fluid`). Nothing here patches ``jax`` or ``jax_cfd`` globally.
"""

import jax.numpy as jnp
import numpy as np
from jax_cfd.base import array_utils, boundaries, fast_diagonalization, grids

_BC = {"periodic": boundaries.BCType.PERIODIC, "pressure": boundaries.BCType.DIRICHLET,
       "wall": boundaries.BCType.NEUMANN, "velocity": boundaries.BCType.NEUMANN}


def make_grid(dims, lo, hi) -> grids.Grid:
    """A jax-cfd grid of ``dims`` cells spanning the box [lo, hi] [m]."""
    return grids.Grid(tuple(int(n) for n in dims), domain=tuple((float(a), float(b)) for a, b in zip(lo, hi)))


def laplacian_inverse(grid: grids.Grid, kinds, dtype):
    """The inverse of the cell-centred unit-coefficient Laplacian for our pressure boundary kinds.

    ``kinds``: per axis ``(lo, hi)`` of ``"periodic" | "pressure" | "wall" | "velocity"``; a pressure
    side is a Dirichlet face, a wall or velocity side a Neumann one. Returns a function of a cell
    array giving L^-1 applied to it (the null space of an all-Neumann/periodic operator is
    dropped). Built by fast diagonalisation (one eigen-decomposition per axis)."""
    bc = boundaries.HomogeneousBoundaryConditions(tuple((_BC[a], _BC[b]) for a, b in kinds))
    operators = array_utils.laplacian_matrix_w_boundaries(grid, (0.5,) * grid.ndim, bc)
    smallest = 1e-9 * max(float(np.abs(np.asarray(m)).max()) for m in operators)
    return fast_diagonalization.transform(lambda lam: jnp.where(lam < -smallest, 1.0 / lam, 0.0),
                                          [np.asarray(m, dtype=dtype) for m in operators], np.dtype(dtype),
                                          hermitian=True, implementation="matmul")
