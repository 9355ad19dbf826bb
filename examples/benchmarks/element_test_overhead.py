"""What the element-test control costs per step: the same compressed specimen stepped with plain
walls / a plain periodic box, and with the specimen-box servo / the deformable cell under stress
control (one run, alternating, CPU or GPU).

    python examples/benchmarks/element_test_overhead.py [--device cpu] [--n 2000] [--steps 2048]
"""

import argparse
import time

import numpy as np
import warp as wp

import warpdem as wd
from warpdem.scene import generate


def scene(n, kind, controlled):
    side = (n * np.pi / 6 * 0.9e-3**3 / 0.28) ** (1 / 3)
    pos, r = generate.random_packing((0, 0, 0), (side,) * 3, generate.uniform_diameters(0.8e-3, 1.0e-3, n, seed=1),
                                     seed=2)
    s = wd.Scene(gravity=(0, 0, 0))
    s.add_material("sand", density=2650.0, young=3e8, poisson=0.25, friction=0.5, restitution=0.3)
    s.add_material("platen", young=3e9, poisson=0.25, friction=0.0, restitution=0.3)
    s.add_spheres(pos, r, "sand")
    if kind == "box":
        s.add_box((0, 0, 0), (side,) * 3, "platen", specimen=controlled)
    else:
        s.set_domain((0, 0, 0), (side,) * 3, periodic=(True, True, True), deformable=controlled)
    return s


def rate(sim, steps):
    sim.step(sim.solver.block_steps)
    wp.synchronize_device(sim.device)
    t0 = time.perf_counter()
    sim.step(steps)
    wp.synchronize_device(sim.device)
    return sim.particle_count * steps / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cpu")
    p.add_argument("--n", type=int, default=2000)
    p.add_argument("--steps", type=int, default=2048)
    args = p.parse_args()
    for kind in ("box", "periodic"):
        # compress once under control, then time both variants from that packing
        prepared = wd.Simulation(scene(args.n, kind, True), device=args.device)
        prepared.specimen.control(stress={"x": 5e4, "y": 5e4, "z": 5e4})
        prepared.run(steps=6000)
        packed = prepared.current_scene()
        rates = {}
        for controlled in (False, True, False, True):
            s = _rebuild(packed, kind, controlled)
            sim = wd.Simulation(s, device=args.device, allow_overlap=True)
            if controlled:
                sim.specimen.control(stress={"x": 5e4, "y": 5e4, "z": 5e4})
            rates.setdefault(controlled, []).append(rate(sim, args.steps))
        base, ctl = max(rates[False]), max(rates[True])
        z = 2 * int((sim.contacts()["wall"] < 0).sum()) / sim.particle_count
        print(f"{sim.device} N={sim.particle_count} {kind}: plain {base:.3e}, controlled {ctl:.3e} particle-steps/s "
              f"(x{ctl / base:.2f}), Z={z:.2f}", flush=True)


def _rebuild(packed, kind, controlled):
    """The packed scene with the specimen control switched on or off."""
    from warpdem.scene.toml import scene_from_dict, scene_to_dict

    data = scene_to_dict(packed)
    if kind == "box":
        if not controlled:
            data.pop("specimen_walls", None)
    else:
        data["domain"]["deformable"] = controlled
    return scene_from_dict(data)


if __name__ == "__main__":
    main()
