"""XLA host devices on a CPU: how many devices JAX's CPU client splits this machine into.

The CPU client reads the count once, when JAX makes its devices, so it must be set first;
importing mjxgrasp never makes them (tests/test_devices.py). bench/sac.py uses one device per core
to time the learner with the model axis sharded over the cores (docs/benchmarks.md).
"""

from __future__ import annotations

import os

import jax


def use_cpu_devices(count: int | None = None) -> int:
    """Ask for ``count`` XLA host (CPU) devices, default one per core; returns the count in use.

    Harmless where the default back-end is a GPU (it only sizes the CPU client). Once JAX has
    made its devices the count is fixed: then ``None`` keeps it, and an explicit ``count`` that
    differs raises RuntimeError (a late call must not silently do nothing).
    """
    if count is not None and (not isinstance(count, int) or count < 1):
        raise ValueError(f"cpu device count must be a positive int, got {count!r}")
    want = (os.cpu_count() or 1) if count is None else count
    try:
        # jax refuses a changed count once it has made its devices (a RuntimeError)
        jax.config.update("jax_num_cpu_devices", want)
    except RuntimeError:
        have = len(jax.devices("cpu"))
        if count is None or count == have:
            return have
        raise RuntimeError(
            f"{count} CPU devices asked after JAX made its {have}: the count must be set before "
            "JAX's first use of a device"
        ) from None
    return want
