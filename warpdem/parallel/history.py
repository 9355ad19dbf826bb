"""Contact history that follows its particles from one Simulation to another.

A rank hands particles to another (migration), or a run restarts on a different decomposition:
the new Simulation's neighbour list is built from scratch, and the tangential springs of the
contacts must come along. :func:`contact_history` lists them keyed by particle ids - (id_i,
id_j, spring) for list entries, (id_i, wall, spring) for plane walls - and
:func:`set_contact_history` writes them into another Simulation's list wherever the same pair
is an entry (each direction of a pair is its own entry: the two are exact negatives), and a
particle's mesh-contact slots (``mesh_kernels.MESH_SLOTS`` springs with the normals that key
them) as they are. A superquadric pair's warm start (its last midway point, relative to the
lower-id particle, the same in both rows) travels with its spring. ``ids`` maps a
Simulation's scene order to global ids (default: the scene index itself).
"""

import numpy as np

from warpdem.contact.masks import MASK_BITS
from warpdem.walls.mesh.kernels import MESH_SLOTS


def _global_ids(sim, ids) -> np.ndarray:
    """Global id of each sorted slot of ``sim``'s state."""
    pid = sim.solver.state.particle_id.numpy()
    return pid.astype(np.int64) if ids is None else np.asarray(ids, dtype=np.int64)[pid]


def empty_history() -> dict:
    """A history with no springs (the layout of :func:`contact_history`)."""
    return {"pair_i": np.zeros(0, np.int64), "pair_j": np.zeros(0, np.int64), "pair_spring": np.zeros((0, 3)),
            "pair_warm": np.zeros((0, 3)),
            "wall_i": np.zeros(0, np.int64), "wall": np.zeros(0, np.int64), "wall_spring": np.zeros((0, 3)),
            "mesh_i": np.zeros(0, np.int64), "mesh_slots": np.zeros((0, 2 * MESH_SLOTS, 3))}


def contact_history(sim, ids=None) -> dict:
    """The non-zero tangential springs [m] of ``sim``'s contacts: ``pair_i``, ``pair_j`` (ids),
    ``pair_spring`` (K, 3), ``pair_warm`` (K, 3) (a superquadric pair's warm start [m], else 0;
    an entry with either is listed); ``wall_i`` (ids), ``wall`` (wall index), ``wall_spring``
    (L, 3); ``mesh_i`` (ids of particles with a mesh slot in use), ``mesh_slots`` (M,
    2 MESH_SLOTS, 3): their slots' springs then the normals that key them."""
    nl = sim.solver.neighbors
    friction, superquadrics = sim.model.config.friction, sim.model.config.superquadrics
    if not friction and not superquadrics:
        return empty_history()
    gid = _global_ids(sim, ids)
    count, neighbor = nl.count.numpy(), nl.neighbor.numpy()
    k, i = np.nonzero(np.arange(nl.capacity)[:, None] < count[None, :])
    s = nl.spring.numpy().astype(np.float64)[k, i] if friction else np.zeros((len(k), 3))
    warm = nl.warm_start.numpy().astype(np.float64)[k, i] if superquadrics else np.zeros((len(k), 3))
    keep = (s != 0.0).any(axis=1) | (warm != 0.0).any(axis=1)
    rows = nl.wall_spring.numpy().astype(np.float64)
    walls = rows[: sim.model.wall_count] if friction else np.zeros((0, len(gid), 3))
    w, iw = np.nonzero((walls != 0.0).any(axis=2))
    out = {"pair_i": gid[i[keep]], "pair_j": gid[neighbor[k[keep], i[keep]]], "pair_spring": s[keep],
           "pair_warm": warm[keep], "wall_i": gid[iw], "wall": w.astype(np.int64), "wall_spring": walls[w, iw]}
    slots = rows[sim.model.wall_count:].transpose(1, 0, 2)  # (N, 2 MESH_SLOTS, 3) when there are meshes
    used = np.flatnonzero((slots != 0.0).any(axis=(1, 2))) if sim.model.config.meshes and friction \
        else np.zeros(0, np.int64)
    out.update(mesh_i=gid[used], mesh_slots=slots[used] if len(used) else np.zeros((0, 2 * MESH_SLOTS, 3)))
    return out


def rows_of(history: dict, ids) -> dict:
    """The part of ``history`` that belongs to the particles ``ids`` (the first of each pair)."""
    keep = {"pair": np.isin(history["pair_i"], ids), "wall": np.isin(history["wall_i"], ids),
            "mesh": np.isin(history["mesh_i"], ids)}
    return {k: v[keep[k.split("_")[0]]] for k, v in history.items()}


def _lookup(keys: np.ndarray, table_keys: np.ndarray):
    """(found mask, index into table_keys) of each key (table_keys sorted)."""
    at = np.clip(np.searchsorted(table_keys, keys), 0, max(len(table_keys) - 1, 0))
    found = (table_keys[at] == keys) if len(table_keys) else np.zeros(len(keys), bool)
    return found, at


def _masks(springs: np.ndarray) -> np.ndarray:
    """Per-particle bit masks (entry k < MASK_BITS set where its spring is non-zero), springs (K, N, 3)."""
    rows = min(springs.shape[0], MASK_BITS)
    bits = (springs[:rows] != 0.0).any(axis=2).astype(np.uint64) << np.arange(rows, dtype=np.uint64)[:, None]
    return np.bitwise_or.reduce(bits, axis=0).astype(np.uint32) if rows else np.zeros(springs.shape[1], np.uint32)


def set_contact_history(sim, history: dict, ids=None) -> int:
    """Write ``history`` (from :func:`contact_history`) into ``sim``'s current list and wall
    springs wherever the pair (or particle-wall contact) is present, after a rebuild (every
    Simulation has one at construction). Returns the number of entries written; pairs no longer
    within the list's range are dropped (as a rebuild drops them)."""
    friction, superquadrics = sim.model.config.friction, sim.model.config.superquadrics
    if not friction and not superquadrics:
        return 0
    nl = sim.solver.neighbors
    gid = _global_ids(sim, ids)
    span = int(max(gid.max(initial=0), history["pair_i"].max(initial=0), history["pair_j"].max(initial=0))) + 1
    written = 0
    count, neighbor = nl.count.numpy(), nl.neighbor.numpy()
    table = history["pair_i"] * span + history["pair_j"]
    order = np.argsort(table, kind="stable")
    k, i = np.nonzero(np.arange(nl.capacity)[:, None] < count[None, :])
    found, at = _lookup(gid[i] * span + gid[neighbor[k, i]], table[order])
    written += int(found.sum())
    if superquadrics:
        warm = nl.warm_start.numpy()
        warm[k[found], i[found]] = history["pair_warm"][order[at[found]]]
        nl.warm_start.assign(warm)
    if not friction:
        return written
    spring = nl.spring.numpy()
    spring[k[found], i[found]] = history["pair_spring"][order[at[found]]]
    nl.spring.assign(spring)
    nl.contact_mask.assign(_masks(spring.astype(np.float64)))
    walls = nl.wall_spring.numpy()
    if sim.model.wall_count and len(history["wall_i"]):
        wall_count = sim.model.wall_count
        table = history["wall_i"] * wall_count + history["wall"]
        order = np.argsort(table, kind="stable")
        w, iw = np.meshgrid(np.arange(wall_count), np.arange(len(gid)), indexing="ij")
        w, iw = w.ravel(), iw.ravel()
        found, at = _lookup(gid[iw] * wall_count + w, table[order])
        walls[w[found], iw[found]] = history["wall_spring"][order[at[found]]]
        written += int(found.sum())
        nl.wall_spring.assign(walls)
        nl.wall_contact_mask.assign(_masks(walls[:wall_count].astype(np.float64)))
    mesh_i = history.get("mesh_i", np.zeros(0, np.int64))
    if sim.model.config.meshes and len(mesh_i):
        first = sim.model.wall_count
        order = np.argsort(mesh_i, kind="stable")
        found, at = _lookup(gid, mesh_i[order])
        mine = np.flatnonzero(found)
        walls[first:, mine] = history["mesh_slots"][order[at[mine]]].transpose(1, 0, 2)
        written += len(mine)
        nl.wall_spring.assign(walls)
    return written


__all__ = ["contact_history", "empty_history", "rows_of", "set_contact_history"]
