"""The CPU device count: set before JAX's first device, which importing the package never makes."""

from __future__ import annotations

import os
import subprocess
import sys

import jax
import pytest

from mjxgrasp.devices import use_cpu_devices

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_FRESH = """
from jax._src import xla_bridge
import mjxgrasp.train.cli, mjxgrasp.evaluate.cli, mjxgrasp.env, mjxgrasp.agent
assert not xla_bridge.backends_are_initialized(), "importing mjxgrasp made JAX's devices"
from mjxgrasp.devices import use_cpu_devices
assert use_cpu_devices(2) == 2
import jax
print(len(jax.devices("cpu")))
"""


def test_importing_the_package_leaves_the_device_count_open():
    done = subprocess.run(
        [sys.executable, "-c", _FRESH],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
        timeout=300,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "2"


def test_count_is_fixed_once_jax_has_devices():
    have = len(jax.devices("cpu"))
    assert use_cpu_devices() == have  # None keeps the count in use
    assert use_cpu_devices(have) == have
    with pytest.raises(RuntimeError, match="before JAX's first use of a device"):
        use_cpu_devices(have + 1)
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="positive int"):
            use_cpu_devices(bad)
