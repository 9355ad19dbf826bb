"""Baseline: time Warp's own ``warp/examples/core/example_dem.py`` (65,536 particles, linear
spring-dashpot, no tangential history, HashGrid rebuilt once per 64-step frame).

    python examples/benchmarks/warp_example_dem.py [--device cuda:0] [--frames 50]

Prints particle-steps/s with the device name, to set beside ``warpdem bench`` in the same run.
"""

import argparse
import time

import warp as wp


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default=None)
    parser.add_argument("--frames", type=int, default=50)
    args = parser.parse_args()
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    from warp.examples.core.example_dem import Example

    with wp.ScopedDevice(args.device):
        device = wp.get_device()
        example = Example(stage_path=None)
        for _ in range(5):  # warm-up: compile, first grid builds
            example.step()
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        for _ in range(args.frames):
            example.step()
        wp.synchronize_device(device)
        elapsed = time.perf_counter() - t0
    n = len(example.x)
    steps = args.frames * example.sim_substeps
    print(f"warp example_dem  {device.alias} ({device.name})  N={n}  {n * steps / elapsed:.3e} particle-steps/s "
          f"({steps} steps in {elapsed:.3f} s)")


if __name__ == "__main__":
    main()
