"""Pytree helpers shared by the physics, the env and the training loop."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp


def select_leading(mask: jax.Array, on_true: Any, on_false: Any) -> Any:
    """Leafwise ``where(mask, on_true, on_false)`` for pytrees whose leaves lead with the axes of
    `mask` (e.g. one flag per env slot): the mask is broadcast over each leaf's trailing axes."""

    def pick(a: jax.Array, b: jax.Array) -> jax.Array:
        return jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - mask.ndim)), a, b)

    return jax.tree_util.tree_map(pick, on_true, on_false)
