"""Per-particle bit masks of which list entries (walls) were touching after the last step.

Bit k set: entry k may hold a non-zero tangential spring, so a non-touching entry whose bit is
clear skips reading its spring. Entries from ``MASK_BITS`` on are not tracked: their springs are
always checked. Shared by the step kernel (updates the masks) and the list build (re-derives them).
"""

import warp as wp

MASK_BITS = 32


@wp.func
def mask_bit(k: int):
    """The bit of entry k (0 if k is not tracked)."""
    if k < MASK_BITS:
        return wp.uint32(1) << wp.uint32(k)
    return wp.uint32(0)


@wp.func
def spring_may_be_set(mask: wp.uint32, k: int):
    """False only if entry k is tracked and was not touching."""
    if k >= MASK_BITS:
        return True
    return (mask & mask_bit(k)) != wp.uint32(0)
