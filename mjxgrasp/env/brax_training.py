"""GraspRefineEnv as brax's trainers expect it: `wrap_for_brax_training`, their `wrap_env_fn`.

brax's PPO and SAC (`brax.training.agents.*.train.train`) build their env with
`wrap_env_fn(env, episode_length=..., action_repeat=..., randomization_fn=...)`, reset it with
one key per env (`num_envs` of them) and step it inside `lax.scan`, reading `done`, `reward`
(floats) and `info['truncation']`. mujoco_playground names that function
`wrap_for_brax_training`; this is ours. What it returns, `BraxTrainingEnv`:

- is a `brax.envs.Env` with brax's own `State`;
- takes any multiple K of the env's batch B as its batch: the K keys form K / B groups of B
  slots, each group one GraspRefineEnv batch under `jax.vmap` (the C back-end makes that one
  MuJoCo call of K simulations), so the object types stay mixed in every group;
- counts steps and truncates at `episode_length` as brax's EpisodeWrapper does;
- auto-resets with a *fresh reset*: where an episode ended, the whole GraspRefineEnv state (the
  physics, and the episode state kept in its `info`: step counter, wrist command, object start,
  case, flags) is replaced by a new reset's, with a new case. brax's and playground's
  AutoResetWrapper instead restore a cached first `pipeline_state` and `obs`, which would
  replay one case per slot and keep the old episode's counters. The reset runs only on steps
  where some episode ended (`lax.cond`), for all K slots at once (fixed shapes);
- keeps every `metrics` and `info` key a caller adds (brax's EvalWrapper adds some).

The inner GraspRefineEnv `State` is the brax State's `pipeline_state`.

brax 0.14.2, the newest brax, calls `jax.device_put_replicated`, which jax 0.10 removed; run
its trainers inside `jax_compat()`, which puts the function back for the block only
(tests/test_brax.py).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

from mjxgrasp.env.grasp_env import GraspRefineEnv
from mjxgrasp.tree import select_leading


def _device_put_replicated(x: Any, devices: list) -> Any:
    """jax's removed `device_put_replicated`: each leaf stacked once per device along a new
    leading axis and sharded over `devices` along it (what `jax.pmap` takes and returns)."""
    # brax's pmaps name their axis "i"; a state on a mesh of another name would meet their
    # outputs (mesh "i") in one jitted call and jax refuses two meshes in one program
    mesh = jax.sharding.Mesh(np.array(devices), ("i",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("i"))

    def put(leaf):
        leaf = jnp.asarray(leaf)
        return jax.device_put(jnp.stack([leaf] * len(devices)), sharding)

    return jax.tree_util.tree_map(put, x)


_COMPAT_LOCK = threading.Lock()
_COMPAT_USERS = 0


@contextlib.contextmanager
def jax_compat() -> Iterator[None]:
    """Within the block, jax has `device_put_replicated` (removed in jax 0.10), which brax 0.14's
    trainers call (brax issue 671): run them inside it, ``with jax_compat(): sac.train(...)``.

    A jax that has the function is left alone; else it is added on entry and removed when the
    last block (of any thread) ends, also when the block raised, so the rest of the process
    sees jax as it is."""
    global _COMPAT_USERS
    with _COMPAT_LOCK:
        if _COMPAT_USERS == 0 and not hasattr(jax, "device_put_replicated"):
            jax.device_put_replicated = _device_put_replicated
        _COMPAT_USERS += 1
    try:
        yield
    finally:
        with _COMPAT_LOCK:
            _COMPAT_USERS -= 1
            if _COMPAT_USERS == 0 and vars(jax).get("device_put_replicated") is (
                _device_put_replicated
            ):
                del jax.device_put_replicated


def _key_data(rng: jax.Array) -> jax.Array:
    """(K, 2) uint32 key data from K typed keys or from raw (K, 2) keys."""
    if jax.dtypes.issubdtype(rng.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(rng)
    return rng


def _split_key_data(data: jax.Array) -> jax.Array:
    """(K, 2) key data -> (K, 2, 2): each key split in two, as key data."""
    return jax.vmap(lambda k: jax.random.key_data(jax.random.split(jax.random.wrap_key_data(k))))(
        data
    )


class BraxTrainingEnv(Env):
    """A batch of K = G x B grasp episodes for brax's trainers (module docstring)."""

    def __init__(self, env: GraspRefineEnv, episode_length: int, action_repeat: int = 1):
        if not isinstance(env, GraspRefineEnv):
            raise TypeError(f"expected a GraspRefineEnv, got {type(env).__name__}")
        if episode_length < 1 or action_repeat < 1:
            raise ValueError(
                f"episode_length and action_repeat must be >= 1, got {episode_length} and "
                f"{action_repeat}"
            )
        self.env = env
        self.episode_length = int(episode_length)
        self.action_repeat = int(action_repeat)

    # brax Env properties ---------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def backend(self) -> str:
        return self.env.backend

    @property
    def unwrapped(self) -> GraspRefineEnv:
        return self.env

    # batch layout ----------------------------------------------------------------------------
    def _groups(self, count: int) -> int:
        b = self.env.num_envs
        if count % b:
            raise ValueError(
                f"the batch ({count} keys, i.e. num_envs / num_eval_envs) must be a multiple of "
                f"the GraspRefineEnv's num_envs = {b} (its slots' object types: "
                f"{self.env.types.tolist()})"
            )
        return count // b

    def _grouped(self, tree: Any, groups: int) -> Any:
        b = self.env.num_envs
        return jax.tree_util.tree_map(lambda x: x.reshape((groups, b) + x.shape[1:]), tree)

    @staticmethod
    def _flat(tree: Any) -> Any:
        return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), tree)

    def _inner_reset(self, key_data: jax.Array) -> Any:
        """Fresh GraspRefineEnv episodes for K slots: one reset per group of B, keyed by the
        group's first key."""
        groups = self._groups(key_data.shape[0])
        first = key_data.reshape((groups, self.env.num_envs, -1))[:, 0]
        keys = jax.vmap(jax.random.wrap_key_data)(first)
        return self._flat(jax.vmap(self.env.reset)(keys))

    # brax Env methods ------------------------------------------------------------------------
    def reset(self, rng: jax.Array) -> State:
        """One episode per key: rng holds K keys (typed, or raw (K, 2)), K a multiple of B."""
        data = _key_data(rng)
        if data.ndim != 2:
            raise ValueError(
                f"reset takes a batch of keys (K,) or raw keys (K, 2), got shape {rng.shape}"
            )
        split = _split_key_data(data)
        inner = self._inner_reset(split[:, 0])
        count = data.shape[0]
        zeros = jnp.zeros(count, jnp.float32)
        metrics = dict(inner.metrics)
        info = {
            "steps": zeros,
            "truncation": zeros,
            "episode_done": zeros,
            "episode_metrics": {
                "sum_reward": zeros,
                "length": zeros,
                **{name: zeros for name in metrics},
            },
            "reset_key": split[:, 1],
        }
        return State(
            pipeline_state=inner,
            obs=inner.obs,
            reward=inner.reward.astype(jnp.float32),
            done=inner.done.astype(jnp.float32),
            metrics=metrics,
            info=info,
        )

    def step(self, state: State, action: jax.Array) -> State:
        """One policy step of every slot (action (K, 9)), then a fresh reset where it ended."""
        count = action.shape[0]
        groups = self._groups(count)
        # an episode that ended at the last step was reset then: its counters start again
        steps = jnp.where(state.done > 0, 0.0, state.info["steps"])
        prev_done = state.info["episode_done"]
        grouped_action = action.reshape((groups, self.env.num_envs) + action.shape[1:])

        def repeat(inner, _):
            stepped = jax.vmap(self.env.step)(self._grouped(inner, groups), grouped_action)
            stepped = self._flat(stepped)
            return stepped, stepped.reward

        inner, rewards = jax.lax.scan(repeat, state.pipeline_state, None, length=self.action_repeat)
        reward = jnp.sum(rewards, axis=0).astype(jnp.float32)
        steps = steps + self.action_repeat
        ended = inner.done
        out_of_time = steps >= self.episode_length
        done = ended | out_of_time
        truncation = (out_of_time & ~ended).astype(jnp.float32)

        # the episode's sums, as brax's EpisodeWrapper keeps them (its training-metrics logging)
        kept = 1.0 - prev_done
        episode_metrics = dict(state.info["episode_metrics"])
        episode_metrics["sum_reward"] = episode_metrics["sum_reward"] * kept + reward
        episode_metrics["length"] = episode_metrics["length"] * kept + self.action_repeat
        for name, value in inner.metrics.items():
            episode_metrics[name] = episode_metrics[name] * kept + value

        # auto-reset: a fresh reset (new case) for the slots that ended, on steps where any did
        key_data = state.info["reset_key"]
        split = _split_key_data(key_data)
        fresh = jax.lax.cond(jnp.any(done), lambda: self._inner_reset(split[:, 0]), lambda: inner)

        next_inner = select_leading(done, fresh, inner)
        metrics = {**state.metrics, **inner.metrics}
        info = {
            **state.info,
            "steps": steps,
            "truncation": truncation,
            "episode_done": done.astype(jnp.float32),
            "episode_metrics": episode_metrics,
            "reset_key": split[:, 1],
        }
        return State(
            pipeline_state=next_inner,
            obs=next_inner.obs,
            reward=reward,
            done=done.astype(jnp.float32),
            metrics=metrics,
            info=info,
        )


def wrap_for_brax_training(
    env: GraspRefineEnv,
    episode_length: int = 1000,
    action_repeat: int = 1,
    randomization_fn: Any = None,
    vision: bool = False,
    **kwargs: Any,
) -> BraxTrainingEnv:
    """brax's `wrap_env_fn` for GraspRefineEnv (mujoco_playground's name and arguments).

    `episode_length`: brax's truncation length; the grasp episode itself ends after
    `env.config.episode_length` (27) steps, so pass that. The objects and wrist errors are
    drawn by the env at every reset from `[env.ranges]`, so brax's `randomization_fn` (a
    function of a brax System) has nothing to act on and is refused, as is `vision`.
    """
    if randomization_fn is not None:
        raise ValueError(
            "randomization_fn is not supported: GraspRefineEnv draws each reset's object size, "
            "mass and wrist error itself (EnvConfig.ranges)"
        )
    if vision:
        raise ValueError("vision is not supported: GraspRefineEnv observes joints and contacts")
    if kwargs:
        raise TypeError(f"unexpected arguments {sorted(kwargs)} for wrap_for_brax_training")
    return BraxTrainingEnv(env, episode_length, action_repeat)
