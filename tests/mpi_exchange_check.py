"""Run under ``mpiexec -n K``: the ghost exchange and the migration of warpdem.parallel against
the answer computed from the whole cloud on every rank (tests/test_mpi.py starts it).
Exits non-zero on rank 0 if any rank disagrees."""

import sys

import numpy as np
from mpi4py import MPI

from warpdem.parallel import GridDecomposition
from warpdem.parallel.exchange import exchange_ghosts, migrate


def check(periodic: bool, comm, shape) -> list:
    rank, size = comm.Get_rank(), comm.Get_size()
    rng = np.random.default_rng(7)
    n = 3000
    x = np.column_stack([rng.uniform(0, 0.05, n), rng.uniform(0, 0.05, n), rng.exponential(0.02, n) % 0.1])
    ids = np.arange(n, dtype=np.int64) * 3 + 11  # ids are not indices
    v = rng.normal(0, 1, (n, 3))
    dec = GridDecomposition.balanced(x, shape, lo=(0.0, 0.0, 0.0), hi=(0.05, 0.05, 0.1), halo=3.5e-3,
                                     periodic=(periodic, False, periodic))
    mine = dec.owner(x) == rank
    owned = {"id": ids[mine], "position": x[mine], "velocity": v[mine]}
    problems = []
    ghosts = exchange_ghosts(comm, dec, owned)
    index, shift = dec.ghosts(rank, x)
    expected = sorted(zip(ids[index].tolist(), map(tuple, np.round(shift / dec.length).astype(int).tolist())))
    images = np.round((ghosts["position"] - x[(ghosts["id"] - 11) // 3]) / dec.length).astype(int)
    got = sorted(zip(ghosts["id"].tolist(), map(tuple, images.tolist())))
    if got != expected:
        problems.append(f"rank {rank} on {shape}: the ghosts received differ from those expected ({len(got)} "
                        f"received, {len(expected)} expected)")
    if not np.array_equal(ghosts["image"], images):
        problems.append(f"rank {rank} on {shape}: the ghosts' image fields do not match their shifts")
    if not np.array_equal(ghosts["velocity"], v[(ghosts["id"] - 11) // 3]):
        problems.append(f"rank {rank} on {shape}: ghost velocities do not match their particles")
    # every particle moves; each must end on the owner of its new position, none lost or doubled
    moved = dict(owned)
    moved["position"] = owned["position"] + rng.normal(0, 2e-3, owned["position"].shape)
    after = migrate(comm, dec, moved)
    every = comm.allgather(after["id"])
    if rank == 0:
        all_ids = np.sort(np.concatenate(every))
        if not np.array_equal(all_ids, ids):
            problems.append(f"after migration {len(all_ids)} particles, {len(np.unique(all_ids))} distinct, of {n}")
    if not np.all(dec.owner(after["position"]) == rank):
        problems.append(f"rank {rank}: holds particles it does not own after migration")
    if np.any(np.diff(after["id"]) <= 0):
        problems.append(f"rank {rank}: migrated particles not ordered by id")
    return problems


def main() -> int:
    comm = MPI.COMM_WORLD
    size = comm.Get_size()
    grids = [(1, 1, size), (size, 1, 1)] + ([(2, 1, 2), (2, 2, 1)] if size == 4 else [])
    problems = [p for shape in grids for periodic in (False, True) for p in check(periodic, comm, shape)]
    problems = [p for part in comm.gather(problems, root=0) or [] for p in part]
    if comm.Get_rank() == 0:
        print("\n".join(problems) if problems else f"ok on {comm.Get_size()} ranks")
        return 1 if problems else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
