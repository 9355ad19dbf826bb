"""How the step kernel is compiled and launched: choices that change its speed, not its physics.

Every option but two leaves the trajectories bitwise the same (tests/test_step_tuning.py runs
each against the plain kernel). ``touching_first`` orders each neighbour-list row with the
pairs touching at the rebuild first, so the lanes of a GPU warp take their (expensive) contact
branch at the same entries instead of one lane at a time; it changes the order in which a
particle sums its contact forces, so results differ by round-off (tested to agree to it).
``rows_by_id`` sorts each row by the partners' particle ids instead: the force sums then do not
depend on the particles' order in memory, which differs between one Simulation and the local
ones of a run over several MPI ranks - with it on everywhere, the two runs agree bitwise
(``WARPDEM_STEP_TUNING=rows_by_id=1``; tests/test_mpi.py).
``fast_math`` (CUDA's approximate square root and division) is for measurement only. The options
exist so that ``examples/benchmarks/step_variants.py`` can measure what each buys on a GPU; the
defaults are the measured best (docs/performance.md).

Packed copies: ``packed_motion`` (on) has the step read a touching neighbour's velocity and
spin as two 4-vectors (16 bytes each in float32) instead of six 4-byte loads, ``packed_gather``
(off: measured 1-2 % slower) its position and radius as one. The step kernel writes the copies
beside the new state, a rebuild writes them after reordering, and
:meth:`warpdem.solver.Solver.refresh_packed` after any other host-side change of the state (a
checkpoint load). On CUDA the loads are vectorised reads through the read-only cache
(``__ldg``); the buffers they read are never written by the same launch.
"""


import functools
import os
from dataclasses import dataclass, fields, replace

import warp as wp

ENVIRONMENT_VARIABLE = "WARPDEM_STEP_TUNING"


@dataclass(frozen=True)
class StepTuning:
    packed_gather: bool = False  # neighbour (x, y, z, r) as one vector load
    packed_motion: bool = True  # a touching neighbour's velocity and angular velocity as two vector loads
    hoist_material: bool = True  # one particle material: its pair parameters read once per particle, not per contact
    lean_launch: bool = True  # no grid-stride loop in the step kernel (fewer registers)
    block_dim: int = 128  # CUDA threads per block of the step kernel
    # CUDA register cap per thread of the step kernel: 0 the compiler's choice, -1 automatic (64 in
    # float32, where it lifts the occupancy from 3 to 4 blocks of 256; none in float64, where it spills)
    max_registers: int = -1
    fast_math: bool = False  # CUDA fast math: approximate sqrt and division - CHANGES results; measurement only
    touching_first: bool = True  # list rows: pairs touching at the rebuild first - changes the force sums' order
    # list rows sorted by partner id (overrides touching_first): each force sum in an order independent of memory
    # order, so runs on any number of MPI ranks equal one rank's bitwise; costs the warp coherence touching_first buys
    rows_by_id: bool = False
    # CUDA register cap per thread of the superquadric pair solve (superquadric_pass.solve_listed;
    # 0: the compiler's choice, 239-244 registers on an H100, which caps it at 8 warps per SM;
    # a cap of 128 measured 2 % slower there, bitwise the same)
    pair_max_registers: int = 0
    # the compacted superquadric pair solve as two kernels, the midway point over the work list and
    # the normal polish with the law over the pairs overlapping there. Measured on an H100 (1e5
    # ellipsoids): no gain (-3 %; +1 % with a 128-register cap), since the midway kernel alone
    # still takes 215 registers (one kernel 244); off. Bitwise the same as one kernel on a CPU
    # (tested); on CUDA the trajectories part by round-off (the compiled arithmetic differs)
    split_pair_solve: bool = False

    @classmethod
    def from_environment(cls) -> "StepTuning":
        """The defaults, with ``WARPDEM_STEP_TUNING="name=value,..."`` applied (for benchmarks)."""
        text = os.environ.get(ENVIRONMENT_VARIABLE, "").strip()
        return cls.parse(text) if text else cls()

    @classmethod
    def parse(cls, text: str) -> "StepTuning":
        known = {f.name: f.type for f in fields(cls)}
        changes = {}
        for item in filter(None, (part.strip() for part in text.split(","))):
            name, _, value = item.partition("=")
            name = name.strip()
            if name not in known:
                raise ValueError(f"{ENVIRONMENT_VARIABLE}: unknown option {name!r} (known: {', '.join(known)})")
            if known[name] in (bool, "bool"):
                if value.strip() not in ("0", "1"):
                    raise ValueError(f"{ENVIRONMENT_VARIABLE}: {name}={value!r}: use 0 or 1")
                changes[name] = value.strip() == "1"
            else:
                changes[name] = int(value)
        return replace(cls(), **changes)

    def register_cap(self, ft) -> int:
        """The register cap for float type ``ft`` (0: none)."""
        if self.max_registers >= 0:
            return self.max_registers
        return 64 if ft is wp.float32 else 0

    def describe(self) -> str:
        return ",".join(f"{f.name}={int(getattr(self, f.name))}" for f in fields(self))

    def changes(self) -> str:
        """The options that differ from the defaults ("default" if none)."""
        default = StepTuning()
        changed = [f"{f.name}={int(getattr(self, f.name))}" for f in fields(self)
                   if getattr(self, f.name) != getattr(default, f.name)]
        return ",".join(changed) or "default"


_SNIPPETS = {
    # one 16-byte (float) or two 16-byte (double) loads through the read-only cache on CUDA
    wp.float32: """
#if defined(__CUDA_ARCH__)
    const float4 v = __ldg(reinterpret_cast<const float4*>(packed.data) + index);
    return wp::vec_t<4, float>(v.x, v.y, v.z, v.w);
#else
    return packed.data[index];
#endif
""",
    wp.float64: """
#if defined(__CUDA_ARCH__)
    const double2* p = reinterpret_cast<const double2*>(packed.data) + 2 * index;
    const double2 a = __ldg(p);
    const double2 b = __ldg(p + 1);
    return wp::vec_t<4, double>(a.x, a.y, b.x, b.y);
#else
    return packed.data[index];
#endif
""",
}


@functools.cache
def make_packed_load(ft):
    """``load_packed(packed, index)``: entry ``index`` of a contiguous array of 4-vectors."""
    vec4 = wp.types.vector(4, ft)

    @wp.func_native(_SNIPPETS[ft])
    def load_packed(packed: wp.array(dtype=vec4), index: int) -> vec4: ...

    return load_packed


_STORE_SNIPPETS = {
    wp.float32: """
#if defined(__CUDA_ARCH__)
    reinterpret_cast<float4*>(packed.data)[index] = make_float4(value[0], value[1], value[2], value[3]);
#else
    packed.data[index] = value;
#endif
""",
    wp.float64: """
#if defined(__CUDA_ARCH__)
    double2* p = reinterpret_cast<double2*>(packed.data) + 2 * index;
    p[0] = make_double2(value[0], value[1]);
    p[1] = make_double2(value[2], value[3]);
#else
    packed.data[index] = value;
#endif
""",
}


@functools.cache
def make_packed_store(ft):
    """``store_packed(packed, index, value)``: one vector store of a 4-vector on CUDA."""
    vec4 = wp.types.vector(4, ft)

    @wp.func_native(_STORE_SNIPPETS[ft])
    def store_packed(packed: wp.array(dtype=vec4), index: int, value: vec4): ...

    return store_packed


@functools.cache
def make_pack_kernel(ft):
    """``pack(position, radius, packed)``: packed[i] = (x, y, z, r)."""
    vec3 = wp.types.vector(3, ft)
    vec4 = wp.types.vector(4, ft)

    @wp.kernel(module="unique", enable_backward=False)
    def pack(position: wp.array(dtype=vec3), radius: wp.array(dtype=ft), packed: wp.array(dtype=vec4)):
        i = wp.tid()
        x = position[i]
        packed[i] = vec4(x[0], x[1], x[2], radius[i])

    return pack


@functools.cache
def make_pack_motion_kernel(ft):
    """``pack_motion(velocity, angular_velocity, motion)``: motion[2i], motion[2i+1] =
    (vx, vy, vz, wx), (wy, wz, 0, 0)."""
    vec3 = wp.types.vector(3, ft)
    vec4 = wp.types.vector(4, ft)

    @wp.kernel(module="unique", enable_backward=False)
    def pack_motion(velocity: wp.array(dtype=vec3), angular_velocity: wp.array(dtype=vec3),
                    motion: wp.array(dtype=vec4)):
        i = wp.tid()
        v = velocity[i]
        w = angular_velocity[i]
        motion[2 * i] = vec4(v[0], v[1], v[2], w[0])
        motion[2 * i + 1] = vec4(w[1], w[2], ft(0.0), ft(0.0))

    return pack_motion
