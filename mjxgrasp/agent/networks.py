"""Actor and twin-critic MLPs as plain pytrees (no flax), initialised like torch ``nn.Linear``.

Layout choices (measured in bench/sac.py): the twin critics are one network whose weights carry a
leading axis of 2, so their first layer is a single GEMM over the shared ``concat(obs, act)`` input
and the deeper layers are one batched matmul; the actor's mean and log-std heads are one fused
``(256, 2 * act)`` layer, which is exactly two torch ``Linear`` layers side by side (same fan-in,
same initial distribution).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

Params = dict


@dataclass(frozen=True)
class NetworkConfig:
    """Sizes of the actor and critic MLPs (SB3 SAC default: two hidden layers of 256, ReLU)."""

    obs_size: int
    act_size: int
    hidden: tuple[int, ...] = (256, 256)
    num_critics: int = 2

    def __post_init__(self) -> None:
        for name in ("obs_size", "act_size", "num_critics"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ValueError(f"{name} must be a positive int, got {getattr(self, name)!r}")
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise ValueError(
                f"hidden must be a non-empty tuple of positive ints, got {self.hidden}"
            )


def dense_init(key: jax.Array, fan_in: int, fan_out: int, lead: tuple[int, ...] = ()) -> Params:
    """Torch ``nn.Linear`` default init: weights and biases ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)).

    (kaiming_uniform with a = sqrt(5) gives exactly this bound for the weights.)
    """
    key_w, key_b = jax.random.split(key)
    bound = 1.0 / jnp.sqrt(fan_in)
    w = jax.random.uniform(key_w, (*lead, fan_in, fan_out), jnp.float32, -bound, bound)
    b = jax.random.uniform(key_b, (*lead, fan_out), jnp.float32, -bound, bound)
    return {"w": w, "b": b}


def init_actor(key: jax.Array, cfg: NetworkConfig) -> Params:
    """Actor: trunk obs -> hidden (ReLU) and one fused head giving [mean, log_std]."""
    sizes = (cfg.obs_size, *cfg.hidden)
    keys = jax.random.split(key, len(sizes))
    trunk = [dense_init(k, i, o) for k, i, o in zip(keys[:-1], sizes[:-1], sizes[1:], strict=True)]
    key_mu, key_ls = jax.random.split(keys[-1])
    mu = dense_init(key_mu, sizes[-1], cfg.act_size)
    log_std = dense_init(key_ls, sizes[-1], cfg.act_size)
    head = {k: jnp.concatenate([mu[k], log_std[k]], axis=-1) for k in ("w", "b")}
    return {"trunk": trunk, "head": head}


def actor_apply(params: Params, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Unclamped (mean, log_std) of the pre-tanh Gaussian for obs of shape (..., obs_size)."""
    h = obs
    for layer in params["trunk"]:
        h = jax.nn.relu(h @ layer["w"] + layer["b"])
    out = h @ params["head"]["w"] + params["head"]["b"]
    mean, log_std = jnp.split(out, 2, axis=-1)
    return mean, log_std


def init_critic(key: jax.Array, cfg: NetworkConfig) -> Params:
    """``num_critics`` independent Q-networks stacked on a leading axis, input concat(obs, act)."""
    sizes = (cfg.obs_size + cfg.act_size, *cfg.hidden, 1)
    keys = jax.random.split(key, len(sizes) - 1)
    lead = (cfg.num_critics,)
    layers = [
        dense_init(k, i, o, lead) for k, i, o in zip(keys, sizes[:-1], sizes[1:], strict=True)
    ]
    return {"layers": layers}


def critic_apply(params: Params, obs: jax.Array, act: jax.Array) -> jax.Array:
    """Q-values of shape (num_critics, batch) for obs (batch, obs_size) and act (batch, act_size)."""
    x = jnp.concatenate([obs, act], axis=-1)
    first, *rest = params["layers"]
    # Shared input: one (batch, in) @ (in, num_critics * hidden) GEMM.
    h = jnp.einsum("bi,kio->kbo", x, first["w"]) + first["b"][:, None, :]
    for layer in rest:
        h = jax.nn.relu(h)
        h = jnp.einsum("kbi,kio->kbo", h, layer["w"]) + layer["b"][:, None, :]
    return h[..., 0]


def count_params(params: Params) -> int:
    """Number of scalars in a parameter pytree."""
    return sum(int(x.size) for x in jax.tree.leaves(params))
