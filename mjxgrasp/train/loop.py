"""Generic SAC training loop over a brax-style environment, pure and jittable (purejaxrl pattern).

One *iteration* = ``train_freq`` environment transitions per model (``train_freq // num_envs``
vector steps of ``num_envs`` parallel environments), each written to the replay buffer, then
``gradient_steps`` SGD steps: the thesis's update-to-data ratio of 32 updates per 32 steps.
Everything (environment steps, buffer writes, updates) runs inside ``lax.scan``, so
``jax.jit(jax.vmap(train))(keys)`` trains many independent seeds at once.

Episode ends (``state.done``) are terminal: the target does not bootstrap through them.

Validity: a transition is written only if its observations, action and reward are finite and
the environment does not flag it as failed (``info[failed_key]`` or ``metrics[failed_key]``
when present). An invalid transition ends the episode (logged with ``failed = 1``) and the
environment is reset, so blown-up physics never reaches the buffer.

Auto-reset draws fresh resets with new keys (never a cached start state). Resets are computed
in a pool: at the start of every iteration ``reset_pool`` fresh resets per environment are
computed at once and handed out in order as episodes end. An environment that ends more
episodes than that within one iteration idles (its transitions are not written, ``waiting``
is logged) until the next iteration's pool. The default pool (one reset per vector step)
never idles; a costly reset (the grasp environment) can use a pool of 1 or 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.agent.buffer import ReplayBuffer, Transition, buffer_add, buffer_init
from mjxgrasp.agent.losses import policy_sample
from mjxgrasp.agent.sac import LearnerState, SACConfig, learner_init, update
from mjxgrasp.tree import select_leading


@dataclass(frozen=True)
class TrainConfig:
    """Schedule of one model's training run (the SAC hyper-parameters are in ``sac``)."""

    total_steps: int = 25_000
    num_envs: int = 1
    train_freq: int = 32
    learning_starts: int = 100
    buffer_size: int | None = None
    reset_pool: int | None = None
    failed_key: str = "failed"
    sac: SACConfig = field(default_factory=SACConfig)

    def __post_init__(self) -> None:
        for name in ("total_steps", "num_envs", "train_freq"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive int, got {v!r}")
        if self.train_freq % self.num_envs:
            raise ValueError(
                f"train_freq ({self.train_freq}) must be a multiple of num_envs ({self.num_envs})"
            )
        if not isinstance(self.learning_starts, int) or self.learning_starts < 0:
            raise ValueError(f"learning_starts must be an int >= 0, got {self.learning_starts!r}")
        for name in ("buffer_size", "reset_pool"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or v < 1):
                raise ValueError(f"{name} must be None or a positive int, got {v!r}")

    @property
    def steps_per_iter(self) -> int:
        """Vector steps per iteration."""
        return self.train_freq // self.num_envs

    @property
    def num_iters(self) -> int:
        """Iterations of a full run: ceil(total_steps / train_freq), as SB3's ``learn`` loop."""
        return math.ceil(self.total_steps / self.train_freq)

    @property
    def capacity(self) -> int:
        """Replay rows per model: by default every transition of the run (never overwritten)."""
        return self.buffer_size or self.num_iters * self.train_freq

    @property
    def pool_size(self) -> int:
        return self.reset_pool or self.steps_per_iter


@jax.tree_util.register_dataclass
@dataclass
class TrainState:
    """One model's whole training state: learner, replay buffer, environments, counters, key."""

    learner: LearnerState
    buffer: ReplayBuffer
    env_state: Any
    episode_return: jax.Array
    episode_length: jax.Array
    waiting: jax.Array
    env_steps: jax.Array
    iteration: jax.Array
    key: jax.Array


@dataclass(frozen=True)
class Trainer:
    """``init(key) -> TrainState``; ``run_chunk(state, n_iters) -> (state, logs)`` (``n_iters``
    static); ``train(key) -> (state, logs)`` runs ``config.num_iters`` iterations."""

    config: TrainConfig
    init: Callable[[jax.Array], TrainState]
    run_chunk: Callable[[TrainState, int], tuple[TrainState, dict]]
    train: Callable[[jax.Array], tuple[TrainState, dict]]


def _failed_flag(state: Any, key: str, n: int) -> jax.Array:
    flag = jnp.zeros((n,), bool)
    for container in (getattr(state, "info", None), getattr(state, "metrics", None)):
        if isinstance(container, dict) and key in container:
            flag = flag | (jnp.asarray(container[key]).reshape(n) > 0)
    return flag


def make_train(env: Any, config: TrainConfig) -> Trainer:
    """Build the pure training functions for ``env`` (brax-style: ``reset(key)``,
    ``step(state, action)``, ``observation_size``, ``action_size``; actions in [-1, 1])."""
    for attr in ("reset", "step", "observation_size", "action_size"):
        if not hasattr(env, attr):
            raise TypeError(f"env must have a '{attr}' attribute (brax-style environment)")
    cfg = config
    sac = cfg.sac
    n_env, n_steps, n_pool = cfg.num_envs, cfg.steps_per_iter, cfg.pool_size
    obs_size, act_size = int(env.observation_size), int(env.action_size)
    if getattr(env, "batched", False):
        # a natively batched env (GraspRefineEnv): one reset(key) makes all num_envs episodes
        if int(env.num_envs) != n_env:
            raise ValueError(
                f"the env holds {env.num_envs} environments but TrainConfig.num_envs is {n_env}"
            )

        def v_reset(keys: jax.Array) -> Any:
            return env.reset(keys[0])

        v_step = env.step
    else:
        v_reset = jax.vmap(env.reset)
        v_step = jax.vmap(env.step)

    def reset_pool(key: jax.Array) -> Any:
        """n_pool fresh resets per env, leaves shaped (n_env, n_pool, ...)."""
        keys = jax.random.split(key, n_pool * n_env)
        keys = keys.reshape((n_pool, n_env) + keys.shape[1:])
        pool = jax.vmap(v_reset)(keys)
        return jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), pool)

    def init(key: jax.Array) -> TrainState:
        key_learner, key_env, key_run = jax.random.split(key, 3)
        return TrainState(
            learner=learner_init(key_learner, obs_size, act_size, sac),
            buffer=buffer_init(cfg.capacity, obs_size, act_size),
            env_state=v_reset(jax.random.split(key_env, n_env)),
            episode_return=jnp.zeros((n_env,), jnp.float32),
            episode_length=jnp.zeros((n_env,), jnp.int32),
            waiting=jnp.zeros((n_env,), bool),
            env_steps=jnp.zeros((), jnp.int32),
            iteration=jnp.zeros((), jnp.int32),
            key=key_run,
        )

    def env_step(carry: tuple, key: jax.Array, actor: Any, pool: Any) -> tuple[tuple, dict]:
        env_state, ptr, waiting, ep_ret, ep_len, buffer, env_steps = carry
        key_pi, key_random = jax.random.split(key)
        obs = env_state.obs
        pi_action, _ = policy_sample(actor, obs, key_pi, sac.log_std_range)
        random_action = jax.random.uniform(key_random, (n_env, act_size), minval=-1.0, maxval=1.0)
        action = jnp.where(env_steps < cfg.learning_starts, random_action, pi_action)
        nxt = v_step(env_state, action)
        reward = jnp.asarray(nxt.reward, jnp.float32).reshape(n_env)
        done = jnp.asarray(nxt.done).reshape(n_env) > 0
        finite = (
            jnp.all(jnp.isfinite(obs), axis=-1)
            & jnp.all(jnp.isfinite(nxt.obs), axis=-1)
            & jnp.all(jnp.isfinite(action), axis=-1)
            & jnp.isfinite(reward)
        )
        failed = (~finite | _failed_flag(nxt, cfg.failed_key, n_env)) & ~waiting
        valid = ~failed & ~waiting
        transition = Transition(
            obs=obs, action=action, reward=reward, next_obs=nxt.obs, done=done.astype(jnp.float32)
        )
        buffer = buffer_add(buffer, transition, valid)
        ep_ret = ep_ret + jnp.where(valid, reward, 0.0)
        ep_len = ep_len + (~waiting).astype(jnp.int32)
        ended = (done | failed) & ~waiting
        log = {
            "done": ended,
            "failed": failed,
            "waiting": waiting,
            "episode_return": ep_ret,
            "episode_length": ep_len,
            "metrics": nxt.metrics,
        }
        can_reset = ended & (ptr < n_pool)
        slot = jnp.minimum(ptr, n_pool - 1)
        fresh = jax.tree.map(lambda x: x[jnp.arange(n_env), slot], pool)
        env_state = select_leading(can_reset, fresh, nxt)
        ptr = ptr + can_reset.astype(jnp.int32)
        waiting = waiting | (ended & ~can_reset)
        ep_ret = jnp.where(ended, 0.0, ep_ret)
        ep_len = jnp.where(ended, 0, ep_len)
        return (env_state, ptr, waiting, ep_ret, ep_len, buffer, env_steps + n_env), log

    def iteration(ts: TrainState, _: None) -> tuple[TrainState, dict]:
        key, key_pool, key_steps, key_update = jax.random.split(ts.key, 4)
        pool = reset_pool(key_pool)
        ptr = ts.waiting.astype(jnp.int32)
        env_state = select_leading(ts.waiting, jax.tree.map(lambda x: x[:, 0], pool), ts.env_state)
        carry = (
            env_state,
            ptr,
            jnp.zeros((n_env,), bool),
            ts.episode_return,
            ts.episode_length,
            ts.buffer,
            ts.env_steps,
        )
        carry, step_logs = jax.lax.scan(
            lambda c, k: env_step(c, k, ts.learner.actor, pool),
            carry,
            jax.random.split(key_steps, n_steps),
        )
        env_state, _, waiting, ep_ret, ep_len, buffer, env_steps = carry
        learner, upd = jax.lax.cond(
            env_steps > cfg.learning_starts,
            lambda: update(ts.learner, buffer, key_update, sac),
            lambda: (ts.learner, _zero_metrics()),
        )
        upd = dict(upd, updated=env_steps > cfg.learning_starts, env_steps=env_steps)
        new = TrainState(
            learner=learner,
            buffer=buffer,
            env_state=env_state,
            episode_return=ep_ret,
            episode_length=ep_len,
            waiting=waiting,
            env_steps=env_steps,
            iteration=ts.iteration + 1,
            key=key,
        )
        return new, {"step": step_logs, "update": upd}

    def run_chunk(ts: TrainState, n_iters: int) -> tuple[TrainState, dict]:
        if not isinstance(n_iters, int) or n_iters < 1:
            raise ValueError(f"n_iters must be a positive Python int (static), got {n_iters!r}")
        return jax.lax.scan(iteration, ts, None, length=n_iters)

    def train(key: jax.Array) -> tuple[TrainState, dict]:
        return run_chunk(init(key), cfg.num_iters)

    return Trainer(config=cfg, init=init, run_chunk=run_chunk, train=train)


def _zero_metrics() -> dict:
    z = jnp.zeros((), jnp.float32)
    return {"critic_loss": z, "actor_loss": z, "ent_coef": z, "q_mean": z, "log_prob": z}


def episode_table(step_logs: dict) -> dict[str, np.ndarray]:
    """Rows of the episodes that ended, in time order, from one model's step logs
    (leaves shaped (n_iters, steps_per_iter, num_envs)): env index, return, length, failed and
    every scalar env metric at the episode's last step."""
    done = np.asarray(step_logs["done"]).reshape(-1, np.shape(step_logs["done"])[-1])
    t_idx, env_idx = np.nonzero(done)

    def pick(x: Any) -> np.ndarray:
        a = np.asarray(x)
        return a.reshape(done.shape + a.shape[3:])[t_idx, env_idx]

    table = {
        "step": t_idx,
        "env": env_idx,
        "episode_return": pick(step_logs["episode_return"]),
        "episode_length": pick(step_logs["episode_length"]),
        "failed": pick(step_logs["failed"]),
    }
    for name, value in step_logs["metrics"].items():
        table[name] = pick(value)
    return table
