"""SAC learner state, hyper-parameters and the update (gradient steps as one ``lax.scan``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mjxgrasp.agent import losses
from mjxgrasp.agent.buffer import ReplayBuffer, Transition, buffer_sample
from mjxgrasp.agent.networks import NetworkConfig, Params, actor_apply, init_actor, init_critic
from mjxgrasp.agent.optim import AdamState, adam_init, adam_update


@dataclass(frozen=True)
class SACConfig:
    """SAC hyper-parameters: the thesis's table 4.5 (SPEC section 5), SB3 1.x defaults otherwise.

    ``ent_coef``: a float fixes the entropy coefficient (thesis: 0.01); ``"auto"`` learns it
    (SB3: initial value ``init_ent_coef``, target entropy -act_size unless given).
    """

    learning_rate: float = 1e-4
    batch_size: int = 64
    gradient_steps: int = 32
    tau: float = 1e-4
    gamma: float = 0.99
    ent_coef: float | str = 0.01
    init_ent_coef: float = 1.0
    target_entropy: float | None = None
    target_update_interval: int = 1
    hidden: tuple[int, ...] = (256, 256)
    log_std_min: float = -20.0
    log_std_max: float = 2.0
    adam_b1: float = 0.9
    adam_b2: float = 0.999
    adam_eps: float = 1e-8

    def __post_init__(self) -> None:
        if isinstance(self.ent_coef, str):
            if self.ent_coef != "auto":
                raise ValueError(
                    f"ent_coef must be a positive float or 'auto', got {self.ent_coef!r}"
                )
        elif not (float(self.ent_coef) > 0):
            raise ValueError(f"ent_coef must be a positive float or 'auto', got {self.ent_coef!r}")
        for name in ("batch_size", "gradient_steps", "target_update_interval"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive int, got {v!r}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")

    @property
    def learn_alpha(self) -> bool:
        return self.ent_coef == "auto"

    @property
    def log_std_range(self) -> tuple[float, float]:
        return (self.log_std_min, self.log_std_max)


@jax.tree_util.register_dataclass
@dataclass
class LearnerState:
    """Everything SAC learns: networks, target critics, optimiser moments, entropy coefficient."""

    actor: Params
    critic: Params
    target_critic: Params
    actor_opt: AdamState
    critic_opt: AdamState
    log_alpha: jax.Array
    alpha_opt: AdamState
    num_updates: jax.Array


def learner_init(key: jax.Array, obs_size: int, act_size: int, cfg: SACConfig) -> LearnerState:
    """Fresh networks (torch init), target critics equal to the critics, zero Adam moments."""
    net = NetworkConfig(obs_size=obs_size, act_size=act_size, hidden=tuple(cfg.hidden))
    key_actor, key_critic = jax.random.split(key)
    actor = init_actor(key_actor, net)
    critic = init_critic(key_critic, net)
    init_alpha = cfg.init_ent_coef if cfg.learn_alpha else float(cfg.ent_coef)
    log_alpha = jnp.asarray(math.log(init_alpha), jnp.float32)
    return LearnerState(
        actor=actor,
        critic=critic,
        target_critic=jax.tree.map(jnp.copy, critic),
        actor_opt=adam_init(actor),
        critic_opt=adam_init(critic),
        log_alpha=log_alpha,
        alpha_opt=adam_init(log_alpha),
        num_updates=jnp.zeros((), jnp.int32),
    )


def polyak(target: Params, online: Params, tau: float) -> Params:
    """target <- (1 - tau) target + tau online (SB3 ``polyak_update``)."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


def sgd_step(
    state: LearnerState, batch: Transition, key: jax.Array, cfg: SACConfig
) -> tuple[LearnerState, dict]:
    """One SAC gradient step in SB3's order: critic, actor, entropy coefficient, targets.

    The entropy coefficient used throughout the step is its value before this step's update
    (SB3 detaches it first), so the order of the actor and alpha updates does not matter.
    """
    key_next, key_pi = jax.random.split(key)
    alpha = jnp.exp(state.log_alpha)
    adam = dict(b1=cfg.adam_b1, b2=cfg.adam_b2, eps=cfg.adam_eps)
    lr = cfg.learning_rate

    target = losses.critic_target(
        state.actor, state.target_critic, batch, alpha, cfg.gamma, key_next, cfg.log_std_range
    )
    (c_loss, q_mean), c_grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
        state.critic, batch, target
    )
    critic, critic_opt = adam_update(c_grads, state.critic_opt, state.critic, lr, **adam)

    (a_loss, logp), a_grads = jax.value_and_grad(losses.actor_loss, has_aux=True)(
        state.actor, critic, batch.obs, alpha, key_pi, cfg.log_std_range
    )
    actor, actor_opt = adam_update(a_grads, state.actor_opt, state.actor, lr, **adam)

    log_alpha, alpha_opt = state.log_alpha, state.alpha_opt
    if cfg.learn_alpha:
        target_entropy = (
            -float(batch.action.shape[-1]) if cfg.target_entropy is None else cfg.target_entropy
        )
        al_grad = jax.grad(losses.alpha_loss)(log_alpha, logp, target_entropy)
        log_alpha, alpha_opt = adam_update(al_grad, alpha_opt, log_alpha, lr, **adam)

    num_updates = state.num_updates + 1
    if cfg.target_update_interval == 1:
        target_critic = polyak(state.target_critic, critic, cfg.tau)
    else:
        do = (num_updates % cfg.target_update_interval) == 0
        moved = polyak(state.target_critic, critic, cfg.tau)
        target_critic = jax.tree.map(lambda m, t: jnp.where(do, m, t), moved, state.target_critic)
    new_state = LearnerState(
        actor=actor,
        critic=critic,
        target_critic=target_critic,
        actor_opt=actor_opt,
        critic_opt=critic_opt,
        log_alpha=log_alpha,
        alpha_opt=alpha_opt,
        num_updates=num_updates,
    )
    metrics = {
        "critic_loss": c_loss,
        "actor_loss": a_loss,
        "ent_coef": alpha,
        "q_mean": q_mean,
        "log_prob": jnp.mean(logp),
    }
    return new_state, metrics


def update(
    state: LearnerState, buffer: ReplayBuffer, key: jax.Array, cfg: SACConfig
) -> tuple[LearnerState, dict]:
    """``cfg.gradient_steps`` SGD steps on fresh batches of ``cfg.batch_size``; mean metrics."""

    def body(s: LearnerState, k: jax.Array) -> tuple[LearnerState, dict]:
        key_batch, key_step = jax.random.split(k)
        batch = buffer_sample(buffer, key_batch, cfg.batch_size)
        return sgd_step(s, batch, key_step, cfg)

    state, metrics = jax.lax.scan(body, state, jax.random.split(key, cfg.gradient_steps))
    return state, jax.tree.map(jnp.mean, metrics)


def policy_action(
    actor: Params, obs: jax.Array, key: jax.Array | None, cfg: SACConfig
) -> jax.Array:
    """Stochastic action (training) if ``key`` is given, else the deterministic tanh(mean)."""
    if key is None:
        mean, _ = actor_apply(actor, obs)
        return jnp.tanh(mean)
    action, _ = losses.policy_sample(actor, obs, key, cfg.log_std_range)
    return action
