"""Fixed-size replay buffer of JAX arrays (one per model; vmap it for many models).

Transitions carry a ``valid`` flag: invalid ones (blown-up physics, NaN observations) are
scattered to an out-of-range row with ``mode="drop"``, so they are never written and do not
advance the insert position. Sampling is uniform with replacement over the filled rows, as in SB3.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass
class Transition:
    """A batch of transitions (leading axis = batch). ``done`` is terminal: no bootstrap."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    done: jax.Array


@jax.tree_util.register_dataclass
@dataclass
class ReplayBuffer:
    """Ring buffer: ``data`` rows [0, size) are filled; ``insert`` is the next row to write."""

    data: Transition
    insert: jax.Array
    size: jax.Array

    @property
    def capacity(self) -> int:
        return self.data.reward.shape[-1]


def buffer_init(capacity: int, obs_size: int, act_size: int) -> ReplayBuffer:
    """Empty float32 buffer of ``capacity`` rows."""
    if not isinstance(capacity, int) or capacity < 1:
        raise ValueError(f"capacity must be a positive int, got {capacity!r}")
    f32 = jnp.float32
    data = Transition(
        obs=jnp.zeros((capacity, obs_size), f32),
        action=jnp.zeros((capacity, act_size), f32),
        reward=jnp.zeros((capacity,), f32),
        next_obs=jnp.zeros((capacity, obs_size), f32),
        done=jnp.zeros((capacity,), f32),
    )
    zero = jnp.zeros((), jnp.int32)
    return ReplayBuffer(data=data, insert=zero, size=zero)


def buffer_bytes(capacity: int, obs_size: int, act_size: int) -> int:
    """Bytes held by one buffer (float32 rows: obs, action, reward, next_obs, done)."""
    return 4 * capacity * (2 * obs_size + act_size + 2)


def buffer_add(buf: ReplayBuffer, batch: Transition, valid: jax.Array) -> ReplayBuffer:
    """Write the rows of ``batch`` whose ``valid`` is True, in order, wrapping around."""
    cap = buf.capacity
    valid = valid.astype(jnp.int32)
    offset = jnp.cumsum(valid) - valid
    rows = jnp.where(valid == 1, (buf.insert + offset) % cap, cap)  # cap is out of range: dropped
    data = jax.tree.map(
        lambda store, x: store.at[rows].set(x.astype(store.dtype), mode="drop"), buf.data, batch
    )
    n = jnp.sum(valid)
    return ReplayBuffer(
        data=data, insert=(buf.insert + n) % cap, size=jnp.minimum(buf.size + n, cap)
    )


def buffer_sample(buf: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """Uniform sample with replacement from the filled rows (row 0 if the buffer is empty)."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return jax.tree.map(lambda x: x[idx], buf.data)
