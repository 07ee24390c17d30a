"""The generic SAC loop on the toy point-mass task: schedule, determinism, seeds, validity, learning."""

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.agent import SACConfig
from mjxgrasp.agent.networks import actor_apply
from mjxgrasp.agent.toy_env import PointMassReach
from mjxgrasp.train import TrainConfig, episode_table, make_train
from mjxgrasp.tree import select_leading

SMALL = SACConfig(hidden=(32, 32), learning_rate=1e-3, tau=0.01)


def _leaves_equal(a, b):
    return all(
        np.array_equal(x, y, equal_nan=True)
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )


def _evaluate_toy_policy(
    env: Any, actor: Any, key: jax.Array, num_episodes: int, max_steps: int
) -> dict[str, jax.Array]:
    """Deterministic (tanh(mean)) returns and final metrics of ``num_episodes`` fresh episodes of
    the (unbatched) toy env, each run until its first ``done`` or ``max_steps``."""
    states = jax.vmap(env.reset)(jax.random.split(key, num_episodes))

    def body(carry: tuple, _: None) -> tuple[tuple, None]:
        state, ret, alive, final = carry
        mean, _ = actor_apply(actor, state.obs)
        nxt = jax.vmap(env.step)(state, jnp.tanh(mean))
        ret = ret + jnp.where(alive, nxt.reward, 0.0)
        final = select_leading(alive, nxt.metrics, final)
        alive = alive & ~(nxt.done > 0)
        return (nxt, ret, alive, final), None

    init = (states, jnp.zeros((num_episodes,)), jnp.ones((num_episodes,), bool), states.metrics)
    (_, ret, _, final), _ = jax.lax.scan(body, init, None, length=max_steps)
    return {"episode_return": ret, **final}


def test_thesis_schedule_and_chunked_run_equals_full_run():
    cfg = TrainConfig(total_steps=128, sac=SMALL)
    trainer = make_train(PointMassReach(), cfg)
    assert cfg.num_iters == 4 and cfg.capacity == 128
    run2 = jax.jit(lambda s: trainer.run_chunk(s, 2))
    full_state, full_logs = jax.jit(trainer.train)(jax.random.PRNGKey(7))
    s, logs_a = run2(trainer.init(jax.random.PRNGKey(7)))
    s, logs_b = run2(s)
    assert _leaves_equal(s, full_state)
    joined = jax.tree.map(lambda a, b: np.concatenate([a, b]), logs_a, logs_b)
    assert _leaves_equal(joined, full_logs)
    upd = full_logs["update"]
    # SB3: train after a rollout once num_timesteps > learning_starts (100): from 128 steps on.
    np.testing.assert_array_equal(upd["env_steps"], [32, 64, 96, 128])
    np.testing.assert_array_equal(upd["updated"], [False, False, False, True])
    assert int(full_state.learner.num_updates) == 32
    assert int(full_state.buffer.size) == 128
    # 20-step episodes: 6 ended; logged return equals the sum of the buffer's rewards.
    table = episode_table(full_logs["step"])
    assert len(table["episode_return"]) == 6 and not table["failed"].any()
    rewards = np.asarray(full_state.buffer.data.reward)[:120].reshape(6, 20).sum(1)
    np.testing.assert_allclose(table["episode_return"], rewards, rtol=1e-5)
    assert set(table) >= {"success", "distance", "episode_length"}


def test_determinism_vmapped_seeds_equal_single_runs_and_differ():
    cfg = TrainConfig(total_steps=192, num_envs=2, learning_starts=64, sac=SMALL)
    trainer = make_train(PointMassReach(), cfg)
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    batched, _ = jax.jit(jax.vmap(trainer.train))(keys)
    single = jax.jit(trainer.train)
    for i in range(3):
        alone, _ = single(keys[i])
        if i == 0:
            assert _leaves_equal(alone, single(keys[i])[0])  # determinism under a fixed key
        for x, y in zip(
            jax.tree.leaves(alone.learner), jax.tree.leaves(batched.learner), strict=True
        ):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y)[i], rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(alone.buffer.data.obs, batched.buffer.data.obs[i], atol=1e-5)
    w = np.asarray(batched.learner.actor["trunk"][0]["w"])
    assert np.abs(w[0] - w[1]).max() > 1e-2 and np.abs(w[1] - w[2]).max() > 1e-2
    obs = np.asarray(batched.buffer.data.obs)
    assert not np.allclose(obs[0], obs[1])


def test_blown_up_transitions_never_reach_the_buffer_and_resets_are_fresh():
    env = PointMassReach(blowup_radius=0.9)
    cfg = TrainConfig(total_steps=640, learning_starts=10**6, sac=SMALL)  # random actions only
    state, logs = jax.jit(make_train(env, cfg).train)(jax.random.PRNGKey(1))
    step = jax.tree.map(np.asarray, logs["step"])
    failed = step["failed"].ravel()
    assert failed.sum() >= 10, "the test needs blow-ups"
    n = int(state.buffer.size)
    assert n == int((~failed & ~step["waiting"].ravel()).sum()) < 640
    data = jax.tree.map(lambda x: np.asarray(x)[:n], state.buffer.data)
    for leaf in jax.tree.leaves(data):
        assert np.isfinite(leaf).all()
    assert np.abs(data.next_obs[:, :2]).max() <= 0.9 * np.sqrt(2)
    assert (np.linalg.norm(data.next_obs[:, :2], axis=1) <= 0.9).all()
    table = episode_table(logs["step"])
    assert table["failed"].sum() == failed.sum()
    # Every episode starts from its own reset: start goals (obs[2:4] right after an episode end,
    # blown-up or not) are all different.
    ended = (step["done"] | step["failed"]).ravel()
    starts = np.flatnonzero(ended[:-1]) + 1
    written = np.cumsum(~failed) - 1  # row in the buffer of each logged step
    goals = data.obs[written[starts[~failed[starts]]], 2:4]
    assert len(goals) > 20
    assert len(np.unique(goals.round(6), axis=0)) == len(goals)


def test_reset_pool_exhaustion_idles_and_is_never_written():
    env = PointMassReach(horizon=1)
    cfg = TrainConfig(
        total_steps=64, num_envs=2, train_freq=16, reset_pool=2, learning_starts=10**6, sac=SMALL
    )
    state, logs = jax.jit(make_train(env, cfg).train)(jax.random.PRNGKey(2))
    step = jax.tree.map(np.asarray, logs["step"])
    waiting = step["waiting"]
    # Per env and iteration of 8 steps: the first iteration runs 3 episodes (initial state + 2
    # pool resets), later ones 2 (the idle env takes pool[0] at the start, then pool[1]).
    np.testing.assert_array_equal((~waiting).sum(axis=1), [[3, 3], [2, 2], [2, 2], [2, 2]])
    assert int(state.buffer.size) == 18 == step["done"].sum()
    goals = np.asarray(state.buffer.data.obs)[:18, 2:4]
    assert len(np.unique(goals.round(6), axis=0)) == 18


def _random_policy_return(env, key, n, horizon):
    key_reset, key_act = jax.random.split(key)
    states = jax.vmap(env.reset)(jax.random.split(key_reset, n))
    total = jnp.zeros(n)
    for k in jax.random.split(key_act, horizon):
        states = jax.vmap(env.step)(states, jax.random.uniform(k, (n, 2), minval=-1, maxval=1))
        total = total + states.reward
    return float(total.mean())


@pytest.mark.slow
def test_sac_learns_point_mass_reaching():
    env = PointMassReach()
    sac = SACConfig(hidden=(64, 64), learning_rate=1e-3, tau=0.005, gamma=0.9)
    cfg = TrainConfig(total_steps=3000, sac=sac)
    state, logs = jax.jit(make_train(env, cfg).train)(jax.random.PRNGKey(0))
    ev = _evaluate_toy_policy(env, state.learner.actor, jax.random.PRNGKey(5), 256, env.horizon)
    learned = float(ev["episode_return"].mean())
    random = _random_policy_return(env, jax.random.PRNGKey(5), 256, env.horizon)
    # Random actions: about -20 (distance ~1 kept for 20 steps); reaching the goal: about -3.
    assert learned > 0.4 * random, (learned, random)
    assert float(ev["success"].mean()) > 0.3
    table = episode_table(logs["step"])
    assert table["episode_return"][-20:].mean() > table["episode_return"][:5].mean() + 5


def test_bad_input_errors():
    with pytest.raises(ValueError, match="num_envs"):
        TrainConfig(num_envs=3)
    with pytest.raises(ValueError, match="total_steps"):
        TrainConfig(total_steps=0)
    with pytest.raises(ValueError, match="reset_pool"):
        TrainConfig(reset_pool=0)
    with pytest.raises(TypeError, match="reset"):
        make_train(object(), TrainConfig())
    trainer = make_train(PointMassReach(), TrainConfig(sac=SMALL))
    with pytest.raises(ValueError, match="n_iters"):
        trainer.run_chunk(trainer.init(jax.random.PRNGKey(0)), 0)
