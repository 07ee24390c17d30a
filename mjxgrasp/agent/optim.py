"""Adam as in ``torch.optim.Adam`` (bias-corrected, defaults betas (0.9, 0.999), eps 1e-8)."""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass
class AdamState:
    """First and second moment estimates (same pytree as the parameters) and the step count."""

    mu: object
    nu: object
    count: jax.Array


def adam_init(params: object) -> AdamState:
    """Zero moments, step count 0."""
    zeros = jax.tree.map(jnp.zeros_like, params)
    return AdamState(
        mu=zeros, nu=jax.tree.map(jnp.zeros_like, params), count=jnp.zeros((), jnp.int32)
    )


def adam_update(
    grads: object,
    state: AdamState,
    params: object,
    lr: float,
    b1: float = 0.9,
    b2: float = 0.999,
    eps: float = 1e-8,
) -> tuple[object, AdamState]:
    """One torch Adam step: p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)."""
    count = state.count + 1
    t = count.astype(jnp.float32)
    mu = jax.tree.map(lambda m, g: b1 * m + (1.0 - b1) * g, state.mu, grads)
    nu = jax.tree.map(lambda v, g: b2 * v + (1.0 - b2) * g * g, state.nu, grads)
    step_size = lr / (1.0 - b1**t)
    sqrt_bc2 = jnp.sqrt(1.0 - b2**t)
    new_params = jax.tree.map(
        lambda p, m, v: p - step_size * m / (jnp.sqrt(v) / sqrt_bc2 + eps), params, mu, nu
    )
    return new_params, AdamState(mu=mu, nu=nu, count=count)
