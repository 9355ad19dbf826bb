"""Test set-up: CPU device, quiet Warp. The kernel cache stays in Warp's user cache (never the repo)."""

import warnings

import pytest
import warp as wp

wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING
warnings.filterwarnings("ignore", message=".*CUDA driver.*")

DEVICE = "cpu"


def pytest_configure(config):
    wp.init()


@pytest.fixture
def device():
    return DEVICE
