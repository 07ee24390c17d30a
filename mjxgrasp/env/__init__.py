"""The grasp-refinement environment: cases and their samplers, the episode, brax's adapter.

`GraspRefineEnv` (grasp_env.py) and `EnvConfig` (config.py); `wrap_for_brax_training`,
`BraxTrainingEnv` and `jax_compat` (brax_training.py: the env for brax's own PPO and SAC, and
the block to run them in; imported on first use, so importing mjxgrasp.env does not import
brax).
"""

from __future__ import annotations

from typing import Any

from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv, State

__all__ = [
    "BraxTrainingEnv",
    "EnvConfig",
    "GraspRefineEnv",
    "State",
    "jax_compat",
    "wrap_for_brax_training",
]

_BRAX_NAMES = ("BraxTrainingEnv", "jax_compat", "wrap_for_brax_training")


def __getattr__(name: str) -> Any:
    if name in _BRAX_NAMES:
        from mjxgrasp.env import brax_training

        return getattr(brax_training, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
