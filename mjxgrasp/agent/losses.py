"""SAC losses (Haarnoja et al. 2018, SB3 1.x form), each a pure function of parameters and a batch."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjxgrasp.agent.buffer import Transition
from mjxgrasp.agent.distributions import clamp_log_std, sample_tanh_gaussian
from mjxgrasp.agent.networks import Params, actor_apply, critic_apply


def policy_sample(
    actor: Params, obs: jax.Array, key: jax.Array, log_std_range: tuple[float, float]
) -> tuple[jax.Array, jax.Array]:
    """Reparameterised action and its log-probability from the squashed Gaussian policy."""
    mean, log_std = actor_apply(actor, obs)
    return sample_tanh_gaussian(key, mean, clamp_log_std(log_std, *log_std_range))


def critic_target(
    actor: Params,
    target_critic: Params,
    batch: Transition,
    alpha: jax.Array,
    gamma: float,
    key: jax.Array,
    log_std_range: tuple[float, float],
) -> jax.Array:
    """Soft Bellman target r + gamma (1 - done) (min_k Q'_k(s', a') - alpha log pi(a'|s'))."""
    next_action, next_logp = policy_sample(actor, batch.next_obs, key, log_std_range)
    next_q = jnp.min(critic_apply(target_critic, batch.next_obs, next_action), axis=0)
    next_v = next_q - alpha * next_logp
    return jax.lax.stop_gradient(batch.reward + gamma * (1.0 - batch.done) * next_v)


def critic_loss(
    critic: Params, batch: Transition, target: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """0.5 * sum over critics of the mean squared Bellman residual (SB3); aux: mean Q."""
    q = critic_apply(critic, batch.obs, batch.action)
    loss = 0.5 * jnp.sum(jnp.mean((q - target[None, :]) ** 2, axis=-1))
    return loss, jnp.mean(q)


def actor_loss(
    actor: Params,
    critic: Params,
    obs: jax.Array,
    alpha: jax.Array,
    key: jax.Array,
    log_std_range: tuple[float, float],
) -> tuple[jax.Array, jax.Array]:
    """mean(alpha log pi(a|s) - min_k Q_k(s, a)), a reparameterised; aux: log pi(a|s)."""
    action, logp = policy_sample(actor, obs, key, log_std_range)
    q = jnp.min(critic_apply(jax.lax.stop_gradient(critic), obs, action), axis=0)
    return jnp.mean(alpha * logp - q), logp


def alpha_loss(log_alpha: jax.Array, logp: jax.Array, target_entropy: float) -> jax.Array:
    """SB3's entropy-coefficient loss: -mean(log_alpha * (log pi + target_entropy))."""
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(logp + target_entropy))
