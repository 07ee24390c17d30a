"""Physics back-ends behind one interface: make_physics(config, batch_size, physics)."""

from __future__ import annotations

import jax
import numpy as np

from mjxgrasp.physics.base import Physics, type_schedule
from mjxgrasp.physics.types import (
    ContactReadout,
    PhysState,
    full_ctrl,
    mat_to_rpy,
    pose_compose,
    rpy_to_mat,
)
from mjxgrasp.scene.mjcf import SceneConfig

BACKENDS = ("c", "warp", "mjx", "auto")
BACKEND_HELP = (
    "physics back-end: c (MuJoCo C on every CPU core, the fast path on CPUs), warp (MJX's MuJoCo "
    "Warp: no-slip solver, for CUDA GPUs), mjx (MJX-JAX: GPU/TPU, differentiable, no no-slip "
    "solver, so grasps creep), auto (warp where a CUDA GPU is visible, c otherwise)"
)


def check_backend(physics: str) -> str:
    """``physics`` if it names a back-end, else ValueError naming the valid ones."""
    if physics not in BACKENDS:
        raise ValueError(f"physics must be one of {BACKENDS}, got {physics!r}")
    return physics


def resolve_backend(physics: str) -> str:
    """'auto' -> 'warp' where JAX sees a CUDA GPU, else 'c' (docs/physics.md)."""
    check_backend(physics)
    if physics == "auto":
        return "warp" if jax.default_backend() in ("gpu", "cuda") else "c"
    return physics


def make_physics(
    config: SceneConfig | None,
    batch_size: int,
    physics: str = "auto",
    types: np.ndarray | None = None,
) -> Physics:
    """Build the back-end. `types` (B,) fixes each env slot's object type (default thirds)."""
    cfg = config or SceneConfig()
    name = resolve_backend(physics)
    if name == "mjx":
        from mjxgrasp.physics.mjx_backend import MjxPhysics

        return MjxPhysics(cfg, batch_size, types)
    if name == "warp":
        from mjxgrasp.physics.warp_backend import WarpPhysics

        return WarpPhysics(cfg, batch_size, types)
    from mjxgrasp.physics.c_backend import CPhysics

    return CPhysics(cfg, batch_size, types)


__all__ = [
    "BACKENDS",
    "BACKEND_HELP",
    "check_backend",
    "ContactReadout",
    "PhysState",
    "Physics",
    "SceneConfig",
    "full_ctrl",
    "make_physics",
    "mat_to_rpy",
    "pose_compose",
    "resolve_backend",
    "rpy_to_mat",
    "type_schedule",
]
