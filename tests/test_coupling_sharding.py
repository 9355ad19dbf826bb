"""The fluid grid split over several JAX devices of one process (coupling.sharding)."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import pytest

from coupling.sharding import FluidSharding, split_axis


def test_the_split_axis_is_the_longest_that_the_device_count_divides():
    assert split_axis((8, 6, 16), 2) == 2 and split_axis((8, 6, 16), 4) == 2
    assert split_axis((12, 6, 10), 3) == 0 and split_axis((6, 6, 5), 2) == 0  # ties: the first axis
    with pytest.raises(ValueError, match="no axis of the \\(5, 7, 9\\) cells divides into 2"):
        split_axis((5, 7, 9), 2)
    with pytest.raises(ValueError, match="JAX sees .* cpu device"):
        FluidSharding((64, 64, 64), 64, jax.devices("cpu")[0])


def test_a_fluid_split_over_devices_is_the_one_device_fluid_to_round_off():
    """A two-way coupled seepage column with its fluid on 2 and 4 JAX CPU devices against one
    device: the particles and the fluid fields to round-off (tests/fluid_sharding_check.py)."""
    env = {**os.environ, "XLA_FLAGS": "--xla_force_host_platform_device_count=4", "JAX_ENABLE_X64": "1"}
    script = Path(__file__).with_name("fluid_sharding_check.py")
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=900, env=env)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert result.stdout.strip().endswith("ok")


def test_the_device_count_is_a_scene_file_key():
    from warpdem.scene.toml import scene_from_text, scene_to_dict

    text = """
gravity = [0.0, 0.0, 0.0]
[materials.sand]
density = 2650.0
young = 1e7
poisson = 0.3
[[spheres]]
material = "sand"
positions = [[0.001, 0.001, 0.001]]
radius = 0.0003
[domain]
lo = [0.0, 0.0, 0.0]
hi = [0.004, 0.004, 0.004]
[fluid]
cells = [2, 2, 4]
devices = 2
"""
    scene = scene_from_text(text)
    assert scene.fluid.devices == 2 and scene_to_dict(scene)["fluid"]["devices"] == 2
    with pytest.raises(ValueError, match="add_fluid devices"):
        scene_from_text(text.replace("devices = 2", "devices = 0"))
