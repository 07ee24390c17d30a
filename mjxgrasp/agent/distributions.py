"""Tanh-squashed diagonal Gaussian (SAC policy), exact log-density by change of variables."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

LOG_STD_MIN = -20.0
LOG_STD_MAX = 2.0
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def clamp_log_std(
    log_std: jax.Array, lo: float = LOG_STD_MIN, hi: float = LOG_STD_MAX
) -> jax.Array:
    """Hard clamp as in SB3 (``th.clamp``): zero gradient outside [lo, hi]."""
    return jnp.clip(log_std, lo, hi)


def log_det_tanh_jacobian(u: jax.Array) -> jax.Array:
    """log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), stable for large |u|.

    SB3 uses log(1 - tanh(u)^2 + 1e-6) instead, which differs only where the squashed action is
    within ~1e-3 of the bound (there the epsilon biases the density); we keep the exact form.
    """
    return 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))


def gaussian_log_prob(u: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Sum over the last axis of the diagonal-Gaussian log-density of u."""
    z = (u - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - _HALF_LOG_2PI, axis=-1)


def tanh_gaussian_log_prob(u: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Log-density of the action a = tanh(u), expressed through the pre-tanh sample u."""
    return gaussian_log_prob(u, mean, log_std) - jnp.sum(log_det_tanh_jacobian(u), axis=-1)


def sample_tanh_gaussian(
    key: jax.Array, mean: jax.Array, log_std: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Reparameterised sample a = tanh(mean + std * eps) and its log-density log pi(a)."""
    eps = jax.random.normal(key, mean.shape, mean.dtype)
    u = mean + jnp.exp(log_std) * eps
    return jnp.tanh(u), tanh_gaussian_log_prob(u, mean, log_std)


def deterministic_action(mean: jax.Array) -> jax.Array:
    """Test-time action tanh(mean) (SB3 ``deterministic=True``)."""
    return jnp.tanh(mean)
