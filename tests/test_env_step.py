"""GraspRefineEnv.step's parts, each on its own (MuJoCo C back-end), and the object-type checks
that hold under jit."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _env_common import ground_truth_cuboids

from mjxgrasp.env import frameworks as fw
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import HOLD, LIFT, REFINE, GraspRefineEnv
from mjxgrasp.physics import make_physics, pose_compose
from mjxgrasp.scene import make_object_params


@pytest.fixture(scope="module")
def env():
    config = EnvConfig(num_envs=2, physics="c", chunks_per_step=2, reward_chunks=1)
    return GraspRefineEnv(config, types=np.array([0, 0]))


@pytest.fixture(scope="module")
def start(env):
    return jax.jit(env.reset_to_case)(jax.random.key(0), ground_truth_cuboids(2))


def test_stage_follows_the_step_counter(env):
    steps = jnp.array([0, 14, 15, 20, 21, 26])
    stage = np.asarray(env._stage(steps)).tolist()
    assert stage == [REFINE, REFINE, LIFT, LIFT, HOLD, HOLD]


def test_command_composes_the_scaled_action_and_adds_the_lift_only_when_lifting(env):
    cfg = env.config
    command = jnp.array([[0.0, 0.1, 0.2, -np.pi / 2, 0.0, 0.3, 0.5, 1.0, 3.1]] * 2)
    action = jnp.array([[0.0] * 9, [1.0, -1.0, 0.5, 0.0, 0.0, 1.0, -1.0, 0.0, 1.0]])
    stage = jnp.array([REFINE, LIFT])
    new, lift = env._command(command, action, stage)
    np.testing.assert_allclose(np.asarray(new[0]), np.asarray(command[0]), atol=1e-7)
    increment = jnp.array([0.005, -0.005, 0.0025, 0.0, 0.0, cfg.max_rotation_action])
    wrist = pose_compose(command[1:, :6], increment[None])
    np.testing.assert_allclose(np.asarray(new[1, :6]), np.asarray(wrist[0]), atol=1e-7)
    fingers = [0.5 - cfg.max_finger_action, 1.0, cfg.finger_limit]  # the last one is clipped
    np.testing.assert_allclose(np.asarray(new[1, 6:]), fingers, atol=1e-6)
    np.testing.assert_allclose(np.asarray(lift), [0.0, cfg.lift_height / cfg.lift_steps])


def test_check_action_clips_and_zeroes_nan(env):
    action = jnp.array([[2.0, -3.0, jnp.nan] + [0.5] * 6] * 2)
    out = np.asarray(env._check_action(action))
    assert out[0, :3].tolist() == [1.0, -1.0, 0.0] and out.dtype == np.float32
    with pytest.raises(ValueError, match=r"action must have shape \(2, 9\)"):
        env._check_action(jnp.zeros((2, 8)))


def test_simulate_advances_the_clock_and_samples_finite_metrics(env, start):
    cfg = env.config
    # the fingers commanded 0.28 rad past the reset's (a policy's tightening): the reset leaves
    # only the grip the contact made
    command = start.info["command"].at[:, 6:9].add(2 * cfg.max_finger_action)
    data, averaged = jax.jit(env._simulate)(
        start.data, command, jnp.zeros(2), start.info["case"].mass
    )
    ro = env.physics.sense(data)
    np.testing.assert_allclose(
        np.asarray(ro.time - start.data.readout.time), env.step_time, rtol=1e-6
    )
    assert sorted(averaged) == ["delta_cur", "delta_task", "eps_force", "eps_torque"]
    for value in averaged.values():
        assert value.shape == (cfg.num_envs,) and np.isfinite(np.asarray(value)).all()
    assert (np.asarray(averaged["eps_force"]) > 0).all()  # the tightened grasps hold
    assert env._sanity(ro, start.data.readout).tolist() == [True, True]
    # a clock that did not advance (MuJoCo C's reset of an unstable simulation) is not sane
    assert env._sanity(start.data.readout, start.data.readout).tolist() == [False, False]


def test_termination_ends_a_pushed_refine_and_a_drop_in_hold(env, start):
    ro = start.data.readout
    pushed = ro.obj_pos.at[0, 0].add(0.11)
    readout = dataclasses.replace(ro, obj_pos=pushed)
    sane = jnp.array([True, True])
    refine = env._get_termination(readout, start.info, jnp.array([REFINE, REFINE]), sane)
    assert refine.done.tolist() == [True, False]
    np.testing.assert_allclose(np.asarray(refine.shift), [0.11, 0.0], atol=1e-6)
    # the object on the ground during hold is a drop; a pushed object during lift is not an end
    held = env._get_termination(readout, start.info, jnp.array([LIFT, HOLD]), sane)
    assert held.done.tolist() == [False, True] and not held.off_ground.any()
    raised = dataclasses.replace(
        ro, obj_pos=ro.obj_pos.at[:, 2].add(0.05), obj_ground=jnp.array([False, False])
    )
    up = env._get_termination(raised, start.info, jnp.array([HOLD, HOLD]), jnp.array([True, False]))
    assert up.off_ground.tolist() == [True, True]
    assert up.done.tolist() == [False, True] and up.failed.tolist() == [False, True]


def test_reward_uses_delta_task_during_refine_and_delta_cur_after(env, start):
    averaged = {
        "eps_force": jnp.array([0.2, 0.2]),
        "eps_torque": jnp.array([0.01, 0.01]),
        "delta_task": jnp.array([0.3, 0.3]),
        "delta_cur": jnp.array([0.7, 0.7]),
    }
    stage = jnp.array([REFINE, LIFT])
    end = env._get_termination(start.data.readout, start.info, stage, jnp.array([True, True]))
    terms = env._get_reward(averaged, stage, end)
    expected = fw.reward_terms(
        env.config.reward_framework,
        averaged["eps_force"],
        averaged["eps_torque"],
        jnp.array([0.3, 0.7]),
        jnp.zeros(2),
        env.config.rewards,
    )
    np.testing.assert_allclose(np.asarray(terms["total"]), np.asarray(expected["total"]))
    metrics = env._get_metrics(
        averaged, start.data.readout, stage, terms, end, jnp.array([True, False])
    )
    assert metrics["reward_total"].tolist() == [float(terms["total"][0]), 0.0]
    assert metrics["stage"].tolist() == [REFINE, LIFT]


def test_step_is_its_parts(env, start):
    action = jnp.zeros((2, 9)).at[1, 6:].set(-1.0)
    state = jax.jit(env.step)(start, action)

    @jax.jit
    def parts(state, action):
        stage = env._stage(state.info["step"])
        command, lift = env._command(state.info["command"], env._check_action(action), stage)
        data, averaged = env._simulate(state.data, command, lift, state.info["case"].mass)
        readout = env.physics.sense(data)
        sane = env._sanity(readout, state.data.readout)
        end = env._get_termination(readout, state.info, stage, sane)
        terms = env._get_reward(averaged, stage, end)
        return env._observe(readout, sane), terms["total"], averaged

    obs, reward, averaged = parts(start, action)
    np.testing.assert_array_equal(np.asarray(state.obs), np.asarray(obs))
    np.testing.assert_array_equal(np.asarray(state.reward), np.asarray(reward))
    for name, value in averaged.items():
        np.testing.assert_array_equal(np.asarray(state.metrics[name]), np.asarray(value))


def test_a_case_of_another_type_starts_failed_under_jit(env):
    wrong = dataclasses.replace(ground_truth_cuboids(2), object_type=jnp.array([0, 2], jnp.int32))
    with pytest.raises(ValueError, match="slot types"):
        env.reset_to_case(jax.random.key(0), wrong)
    state = jax.jit(env.reset_to_case)(jax.random.key(0), wrong)
    assert np.asarray(state.info["failed"]).tolist() == [False, True]
    assert np.asarray(state.done).tolist() == [False, True]
    assert not np.asarray(state.obs[1]).any()


def test_physics_gives_an_object_of_another_type_nan_figures_under_jit():
    ph = make_physics(None, 2, "c", types=np.array([0, 2]))
    obj = make_object_params(jnp.array([0, 0]), jnp.array([[0.06, 0.06, 0.18]] * 2), 0.2)
    with pytest.raises(ValueError, match="obj.type must equal Physics.types"):
        ph._check_obj(obj)
    checked = jax.jit(ph._check_obj)(obj)
    assert np.asarray(checked.type).tolist() == [0, 2]
    assert np.isfinite(np.asarray(checked.size[0])).all()
    assert np.isnan(np.asarray(checked.size[1])).all() and np.isnan(float(checked.mass[1]))
