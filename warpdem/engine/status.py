"""The device status word and the frozen-block protocol.

A block of steps runs on the device without talking to the host (on CUDA it is one CUDA graph).
When something goes wrong inside it (a neighbour list that does not fit its capacity, a
non-finite value), the kernel that notices records what and when in ``status`` and sets
``FROZEN``; every later kernel of the block then returns at once, so the state stays as it was
before the failing step. After the block the host reads the status once, and either regrows the
list and goes on from the recorded step, or raises with the step and particle.

A list overflow freezes before the step that needed the new list, so the run resumes exactly
(bitwise) after regrowth. A non-finite value is found inside a step: positions and velocities stay
at the last good step (the step writes into the other buffer), but the in-place tangential springs
of the particles already processed in that launch are one step ahead; a run is not meant to go on
after that error.
"""

import numpy as np

FROZEN = 0  # != 0: every kernel returns immediately
OVERFLOW_STEP = 1  # block step (0-based) whose rebuild overflowed; NOT_SET if none
OVERFLOW_NEED = 2  # the largest per-particle neighbour count found
BAD_STEP = 3  # block step that produced a non-finite value; NOT_SET if none
BAD_PARTICLE = 4  # smallest id of a particle that went non-finite
REBUILD_COUNT = 5  # neighbour-list rebuilds done so far (the host reads it for reports)
NONCONVERGED = 6  # superquadric contact solves that hit their iteration cap, cumulative (each pair once)
MESH_OVERFLOW_NEED = 7  # the largest per-particle count of candidate mesh triangles found
LENGTH = 8

NOT_SET = np.iinfo(np.int32).max


def initial_status() -> np.ndarray:
    s = np.zeros(LENGTH, dtype=np.int32)
    s[[OVERFLOW_STEP, BAD_STEP, BAD_PARTICLE]] = NOT_SET
    return s
