"""brax's own trainers on GraspRefineEnv through `wrap_for_brax_training` (C back-end, tiny sizes)."""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.env import EnvConfig, GraspRefineEnv, wrap_for_brax_training
from mjxgrasp.env.brax_training import BraxTrainingEnv, jax_compat

EPISODE = 27
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def grasp_env():
    return GraspRefineEnv(EnvConfig(num_envs=3, physics="c"))


def test_wrapper_is_a_brax_env_with_brax_state(grasp_env):
    from brax.envs.base import Env, State

    env = wrap_for_brax_training(grasp_env, episode_length=EPISODE)
    assert isinstance(env, Env) and isinstance(env, BraxTrainingEnv)
    assert (env.observation_size, env.action_size, env.backend) == (70, 9, "c")
    assert env.unwrapped is grasp_env
    state = jax.jit(env.reset)(jax.random.split(jax.random.key(0), 6))  # two groups of 3
    assert isinstance(state, State)
    assert state.obs.shape == (6, 70)
    assert state.done.dtype == jnp.float32 and state.reward.dtype == jnp.float32
    # object types stay mixed in every group of slots
    types = np.asarray(state.pipeline_state.info["case"].object_type)
    assert types.tolist() == grasp_env.types.tolist() * 2
    # raw uint32 keys, as brax's trainers make them, are taken too
    raw = jax.random.split(jax.random.PRNGKey(0), 3)
    assert jax.jit(env.reset)(raw).obs.shape == (3, 70)


def test_wrapper_refuses_what_it_cannot_do(grasp_env):
    env = wrap_for_brax_training(grasp_env, episode_length=EPISODE)
    with pytest.raises(ValueError, match="multiple of the GraspRefineEnv's num_envs = 3"):
        env.reset(jax.random.split(jax.random.key(0), 4))
    with pytest.raises(ValueError, match="randomization_fn is not supported"):
        wrap_for_brax_training(grasp_env, EPISODE, randomization_fn=lambda sys, rng: sys)
    with pytest.raises(TypeError, match="unexpected arguments"):
        wrap_for_brax_training(grasp_env, EPISODE, num_vision_envs=2)
    with pytest.raises(TypeError, match="GraspRefineEnv"):
        BraxTrainingEnv(object(), EPISODE)


def test_step_keeps_keys_a_caller_added(grasp_env):
    env = wrap_for_brax_training(grasp_env, episode_length=EPISODE)
    state = env.reset(jax.random.split(jax.random.key(1), 3))
    state.metrics["reward"] = state.reward  # as brax's EvalWrapper does
    state.info["mine"] = jnp.arange(3.0)
    nxt = jax.jit(env.step)(state, jnp.zeros((3, 9)))
    assert "reward" in nxt.metrics and "eps_force" in nxt.metrics
    np.testing.assert_array_equal(np.asarray(nxt.info["mine"]), [0.0, 1.0, 2.0])
    # the bare env keeps them too
    inner = grasp_env.reset(jax.random.key(2))
    inner = inner.replace(metrics={**inner.metrics, "reward": inner.reward})
    assert "reward" in jax.jit(grasp_env.step)(inner, jnp.zeros((3, 9))).metrics


def test_episode_boundaries_under_auto_reset(grasp_env):
    """Two episodes and more per slot inside lax.scan (the docs' recipe): after every end the
    slot starts a fresh case with its counters at zero, the wrist command of the reset (no
    snap of an old lifted command) and no leftover `done`, also after an early end."""
    env = wrap_for_brax_training(grasp_env, episode_length=EPISODE)
    state = jax.jit(env.reset)(jax.random.split(jax.random.key(3), 3))
    # an early end in slot 0 at the first step: a non-finite physics state (marked failed)
    inner = state.pipeline_state
    rows = np.asarray(inner.data.core).copy().view(np.float64)
    rows[0, 1:4] = np.nan
    data = dataclasses.replace(inner.data, core=jnp.asarray(rows.view(np.uint32)))
    state = state.replace(pipeline_state=inner.replace(data=data))
    first_mass = np.asarray(state.pipeline_state.info["case"].mass)

    @jax.jit
    def rollout(state):
        def one(state, _):
            # each episode tightens its fingers in its first two steps, then acts 0 (the default
            # reset leaves the grip the contact made; tests/_env_common.tighten_vs_open)
            first = state.pipeline_state.info["step"][:, None] < 2
            nxt = env.step(state, jnp.zeros((3, 9)).at[:, 6:].set(jnp.where(first, 1.0, 0.0)))
            inner = nxt.pipeline_state
            z = inner.data.readout.obj_pos[:, 2] - inner.info["object_start_pos"][:, 2]
            out = {
                "done": nxt.done,
                "steps": nxt.info["steps"],
                "inner_step": inner.info["step"],
                "inner_done": inner.done,
                "mass": inner.info["case"].mass,
                "rise": z,
                "command_z": inner.info["command"][:, 2],
                "reset_command_z": inner.data.ctrl[:, 2],
                "reward": nxt.reward,
            }
            return nxt, out

        return jax.lax.scan(one, state, None, length=2 * EPISODE + 3)

    _, trace = rollout(state)
    trace = {k: np.asarray(v) for k, v in trace.items()}
    done = trace["done"] > 0
    assert done[0, 0] and not done[0, 1:].any()  # slot 0 ended early, at once
    lifted_after_reset = 0
    for slot in range(3):
        ends = np.flatnonzero(done[:, slot])
        assert len(ends) >= 2, slot
        lengths = np.diff(np.concatenate([[-1], ends]))
        # the wrapper's counter is the episode's own length, and restarts after each end
        np.testing.assert_array_equal(trace["steps"][ends, slot], lengths)
        for t in ends:
            # the returned state is already the fresh episode: step 0, not done
            assert trace["inner_step"][t, slot] == 0 and not trace["inner_done"][t, slot]
            if t + 1 < len(done):
                assert trace["steps"][t + 1, slot] == 1
                # the env's own counter: 1, or 0 again if that first step ended it (a finger
                # that closed past 3 rad without touching ends the episode at once)
                assert trace["inner_step"][t + 1, slot] == (0 if done[t + 1, slot] else 1)
                # no snap: the step after a reset starts from the reset's own wrist command
                assert abs(trace["rise"][t + 1, slot]) < 0.02, (slot, t)
        # a new case at every reset
        masses = [first_mass[slot]] + [trace["mass"][t, slot] for t in ends]
        assert len(set(np.round(masses, 7))) == len(masses), masses
        # full episodes after a reset lift their object again (end of the lift: step 21)
        for start, length in zip(ends[:-1] + 1, lengths[1:], strict=True):
            if length == EPISODE:
                lift_end = start + grasp_env.config.refine_steps + grasp_env.config.lift_steps - 1
                lifted_after_reset += trace["rise"][lift_end, slot] > 0.02
    # after its early end slot 0 runs a whole episode, not `done` at every step
    assert np.flatnonzero(done[:, 0])[1] == EPISODE
    assert lifted_after_reset >= 1
    assert np.all(np.isfinite(trace["reward"]))


def test_the_docs_recipe_runs_inside_scan(grasp_env):
    """docs/env.md's "by hand" recipe, run as written (with this file's env)."""
    text = pathlib.Path(ROOT, "docs", "env.md").read_text()
    section = text[text.index("## Training with brax") :]
    code = section[section.index("```python") + len("```python") : section.index("```\n\n")]
    by_hand = code[code.index("# or by hand") :]
    scope = {"jax": jax, "wrap_for_brax_training": wrap_for_brax_training, "env": grasp_env}
    scope["length"] = grasp_env.config.episode_length
    exec(by_hand, scope)  # noqa: S102 - the project's own documentation
    dones = np.asarray(scope["dones"])
    assert dones.shape == (60, 6) and dones.dtype == np.float32
    assert 0 < dones.sum() < dones.size  # episodes end, and go on after their reset
    assert np.all(np.isfinite(np.asarray(scope["state"].obs)))


def test_jax_compat_puts_back_device_put_replicated_for_its_block_only():
    had = hasattr(jax, "device_put_replicated")
    with jax_compat():
        tree = {"a": jnp.arange(3.0), "b": jnp.ones((2, 2))}
        out = jax.device_put_replicated(tree, jax.local_devices()[:1])
        with jax_compat():  # nested blocks keep it until the outer one ends
            pass
        assert hasattr(jax, "device_put_replicated")
    assert out["a"].shape == (1, 3) and out["b"].shape == (1, 2, 2)
    np.testing.assert_array_equal(np.asarray(out["a"][0]), [0.0, 1.0, 2.0])
    assert jax.pmap(lambda x: x * 2)(out["a"]).shape == (1, 3)
    # the rest of the process sees jax as it is, also after a block that raised
    assert hasattr(jax, "device_put_replicated") == had
    with pytest.raises(KeyError), jax_compat():
        raise KeyError("inside")
    assert hasattr(jax, "device_put_replicated") == had


def _train_with_brax(train, **settings) -> list[float]:
    """Run a brax trainer on the 3-slot env through wrap_for_brax_training; returns its
    evaluation rewards (each checked finite) after checking the trained parameters finite."""
    seen = []
    with jax_compat():
        _, params, _ = train(
            wrap_env_fn=wrap_for_brax_training,
            episode_length=EPISODE,
            num_envs=3,
            num_eval_envs=3,
            num_evals=2,
            seed=0,
            progress_fn=lambda step, m: seen.append(dict(m)),
            **settings,
        )
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree_util.tree_leaves(params))
    rewards = [float(m["eval/episode_reward"]) for m in seen if "eval/episode_reward" in m]
    assert rewards and all(math.isfinite(r) for r in rewards)
    return rewards


def test_brax_ppo_trains_the_env(grasp_env):
    from brax.training.agents.ppo import train as ppo

    rewards = _train_with_brax(
        ppo.train,
        environment=grasp_env,
        num_timesteps=60,
        batch_size=3,
        num_minibatches=1,
        unroll_length=5,
        num_updates_per_batch=1,
    )
    assert len(rewards) == 2


def test_brax_sac_trains_the_env(grasp_env):
    from brax.training.agents.sac import train as sac

    rewards = _train_with_brax(
        sac.train,
        environment=grasp_env,
        num_timesteps=120,
        batch_size=16,
        min_replay_size=30,
        max_replay_size=300,
        grad_updates_per_step=1,
    )
    assert len(rewards) >= 1
