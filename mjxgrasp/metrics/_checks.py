"""Argument validation for the metric functions (runs at trace time, on static shapes)."""

from __future__ import annotations

import numbers

import jax
import jax.numpy as jnp
import numpy as np


def float_dtype() -> jnp.dtype:
    """float32, or float64 when jax's x64 mode is on."""
    return jnp.zeros((), dtype=float).dtype


def as_float(x, name: str, shape: tuple) -> jax.Array:
    """Cast ``x`` to the metric float dtype and check its shape; ``None`` in ``shape`` is free."""
    x = jnp.asarray(x)
    ok = x.ndim == len(shape) and all(
        s is None or s == d for s, d in zip(shape, x.shape, strict=False)
    )
    if not ok:
        want = (
            "("
            + ", ".join("n" if s is None else str(s) for s in shape)
            + ("," if len(shape) == 1 else "")
            + ")"
        )
        raise ValueError(f"{name} must have shape {want}, got {tuple(x.shape)}")
    return x.astype(float_dtype())


def as_mask(mask, num_contacts: int) -> jax.Array:
    """Boolean contact mask of shape (C,)."""
    mask = jnp.asarray(mask)
    if mask.shape != (num_contacts,):
        raise ValueError(f"mask must have shape ({num_contacts},), got {tuple(mask.shape)}")
    return mask.astype(bool)


def check_mu(mu) -> None:
    """mu must be > 0 (checked when it is a concrete number)."""
    if isinstance(mu, jax.core.Tracer):
        return
    value = np.asarray(mu)
    if value.shape != ():
        raise ValueError(f"mu must be a scalar, got shape {value.shape}")
    if not value > 0:
        raise ValueError(f"mu must be > 0, got {float(value)}")


def check_num_edges(num_edges) -> int:
    """num_edges must be a Python int >= 3 (it fixes array shapes)."""
    if isinstance(num_edges, bool) or not isinstance(num_edges, numbers.Integral):
        raise ValueError(f"num_edges must be an int >= 3, got {num_edges!r}")
    if num_edges < 3:
        raise ValueError(f"num_edges must be >= 3, got {num_edges}")
    return int(num_edges)


def check_torque_scale(torque_scale) -> None:
    """torque_scale must be > 0 (checked when concrete)."""
    if isinstance(torque_scale, jax.core.Tracer):
        return
    if not np.asarray(torque_scale) > 0:
        raise ValueError(f"torque_scale must be > 0, got {torque_scale!r}")


def contacts_of(positions_or_normals, name: str) -> int:
    """Number of contact slots C from a (C, 3) argument."""
    shape = jnp.shape(positions_or_normals)
    if len(shape) != 2 or shape[1] != 3:
        raise ValueError(f"{name} must have shape (C, 3), got {tuple(shape)}")
    return int(shape[0])
