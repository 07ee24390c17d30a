"""GraspRefineEnv: episode logic, observations, rewards and containment, on the MuJoCo C back-end.

The MJX back-end runs the same physics-outcome tests in tests/test_env_mjx.py (slow compiles).
"""

import dataclasses
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _env_common import ground_truth_cuboids, tighten_vs_open

from mjxgrasp import metrics
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env import frameworks as fw
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv
from mjxgrasp.env.grasp_script import ApproachVariation, approach_pose
from tests._physics_common import SQUEEZED

PAPER = (
    pathlib.Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper_test_cases.csv"
)


class Jitted:
    """An env with its reset/step compiled once per test module (compiles dominate test time)."""

    def __init__(self, env):
        self.env = env
        self.reset = jax.jit(env.reset)
        self.reset_to_case = jax.jit(env.reset_to_case)
        self.step = jax.jit(env.step)


@pytest.fixture(scope="module")
def cuboid_env():
    # two metric samples per step, the reward from the last: the reward then is a function of
    # the final readout, so test_each_reward_framework_... can recompute it exactly
    config = EnvConfig(num_envs=2, physics="c", chunks_per_step=2, reward_chunks=1)
    return Jitted(GraspRefineEnv(config, types=np.array([0, 0])))


@pytest.fixture(scope="module")
def mixed_env():
    return Jitted(GraspRefineEnv(EnvConfig(num_envs=3, physics="c")))


@pytest.fixture(scope="module")
def zero_vs_open(cuboid_env):
    """Episode on 2 ground-truth cuboids: env 0 tightens, then acts 0; env 1 opens its
    fingers every step (`tighten_vs_open`)."""
    state = cuboid_env.reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    rewards, done, obs, framework_rewards = [], [], [], []
    for step in range(cuboid_env.env.config.episode_length):
        state = cuboid_env.step(state, tighten_vs_open(step))
        rewards.append(np.asarray(state.reward))
        done.append(np.asarray(state.done))
        obs.append(np.asarray(state.obs))
        framework_rewards.append(
            {n: np.asarray(state.metrics[f"reward_framework_{n}"]) for n in fw.REWARD_FRAMEWORKS}
        )
    return state, (np.array(rewards), np.array(done), np.array(obs)), framework_rewards


def test_a_tightened_grip_lifts_a_cuboid_and_opening_the_fingers_drops_it(zero_vs_open):
    state, (rewards, done, obs), _ = zero_vs_open
    holding = np.asarray(state.info["sustained_holding"])
    lifting = np.asarray(state.info["sustained_lifting"])
    assert holding.tolist() == [True, False], holding
    assert lifting.tolist() == [True, False]
    # the opening hand's episode ended right after the lift (a drop), the holder ran all 27 steps
    assert np.asarray(state.info["step"]).tolist() == [27, 21]
    assert np.all(np.isfinite(np.asarray(rewards))) and np.all(np.isfinite(np.asarray(obs)))
    assert float(rewards[:15, 0].mean()) > float(rewards[:15, 1].mean())
    assert not np.asarray(state.info["failed"]).any()


def test_determinism_under_a_key_and_different_keys_differ(mixed_env):
    env = mixed_env
    actions = jax.random.uniform(jax.random.key(5), (3, env.env.num_envs, 9), minval=-1, maxval=1)

    def rollout(key):
        state = env.reset(key)
        out = []
        for a in actions:
            state = env.step(state, a)
            out.append(state.obs)
        return state.obs, state.reward, out, state.info["case"].wrist_error

    a, b, c = rollout(jax.random.key(1)), rollout(jax.random.key(1)), rollout(jax.random.key(2))
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert not np.allclose(np.asarray(a[3]), np.asarray(c[3]))
    assert not np.allclose(np.asarray(a[0]), np.asarray(c[0]))


def test_observation_sizes_per_contact_framework():
    for name, size in (("full", 70), ("normal", 56), ("binary", 56), ("none", 7)):
        env = GraspRefineEnv(EnvConfig(num_envs=3, physics="c", contact_framework=name))
        assert env.observation_size == size and env.action_size == 9
        shape = jax.eval_shape(env.reset, jax.random.key(0))
        assert shape.obs.shape == (3, size) and shape.obs.dtype == jnp.float32


def test_resets_draw_fresh_objects_and_errors_within_the_ranges(mixed_env):
    state = mixed_env.reset(jax.random.key(3))
    case = jax.tree_util.tree_map(np.asarray, state.info["case"])
    assert case.object_type.tolist() == mixed_env.env.types.tolist()
    assert np.abs(case.wrist_error[:, :3]).max() <= 0.05 + 1e-6
    assert np.abs(case.wrist_error[:, 3:]).max() <= math.radians(10) + 1e-6
    height = case_lib.object_height(case.object_type, case.dims)
    assert np.all(case_lib.ground_clearance(height, case.wrist_error[:, 1]) >= 0.02 - 1e-6)
    obs = np.asarray(state.obs)
    assert np.all((obs >= 0) & (obs <= 1)) and not np.asarray(state.done).any()
    assert np.all(np.asarray(state.info["reset_tries"]) >= 1)


def test_pushing_the_object_11_cm_during_refine_ends_the_episode(cuboid_env):
    env = cuboid_env
    state = env.reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    # env 0's object now reads 11 cm away from where the episode started; env 1 is untouched
    moved = state.info["object_start_pos"].at[0, 0].add(0.11)
    state = state.replace(info={**state.info, "object_start_pos": moved})
    state = env.step(state, jnp.zeros((2, 9)))
    assert np.asarray(state.done).tolist() == [True, False]
    assert float(state.metrics["object_shift"][0]) > 0.10
    assert float(state.metrics["stage"][0]) == 0.0  # ended during refine
    # a frozen env keeps its state: stepping again changes nothing for env 0
    again = env.step(state, jnp.ones((2, 9)))
    np.testing.assert_array_equal(np.asarray(again.obs[0]), np.asarray(state.obs[0]))
    assert float(again.reward[0]) == 0.0 and int(again.info["step"][0]) == 1


def test_each_reward_framework_equals_its_formula_on_a_recorded_state(cuboid_env):
    """The reward of the last metric sample is the formula applied to the final readout."""
    env = cuboid_env
    state = env.reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    # both tighten: the default reset leaves the grip the contact made, no force closure yet
    state = env.step(state, jnp.zeros((2, 9)).at[:, 6:].set(1.0))
    ro = jax.tree_util.tree_map(np.asarray, state.data.readout)
    for i in range(2):
        mask = ro.in_contact[i]
        com = ro.obj_pos[i]
        eps_f = float(metrics.epsilon_force(ro.normal_world[i], mask))
        eps_tau = float(metrics.epsilon_torque(ro.pos_world[i], ro.normal_world[i], com, mask))
        wrench = np.array([[0.0, 0.0, 0.2 * 9.81, 0.0, 0.0, 0.0]])
        d_task = float(
            metrics.delta_task(
                ro.force_world[i], ro.pos_world[i], ro.normal_world[i], com, mask, wrench
            )
        )
        assert eps_f > 0.0  # the recorded grasp is a real one
        np.testing.assert_allclose(float(state.metrics["eps_force"][i]), eps_f, atol=1e-5)
        np.testing.assert_allclose(float(state.metrics["eps_torque"][i]), eps_tau, atol=1e-5)
        np.testing.assert_allclose(
            float(state.metrics["delta_task"][i]), d_task, rtol=1e-4, atol=1e-4
        )
        eps = (eps_f / 0.7 + 5.0 * eps_tau / 0.03) / 6.0
        delta = min(max(d_task, 0.0), 12.0) / 12.0  # delta_task during refine
        expected = {
            "epsdelta": (eps + 0.5 * delta) / 1.5,
            "delta": delta,
            "eps": eps,
            "binary": 0.0,  # nothing before the end of the episode
        }
        for name, value in expected.items():
            got = float(state.metrics[f"reward_framework_{name}"][i])
            np.testing.assert_allclose(got, value, rtol=1e-4, atol=1e-5, err_msg=name)
        # the env pays its configured framework (epsdelta)
        assert float(state.reward[i]) == float(state.metrics["reward_framework_epsdelta"][i])


def test_binary_reward_pays_one_at_the_end_of_a_held_episode(zero_vs_open):
    _, _, framework_rewards = zero_vs_open
    binary = np.array([r["binary"] for r in framework_rewards])
    assert binary[:, 0].tolist() == [0.0] * 26 + [1.0]
    assert np.all(binary[:, 1] == 0.0)


def test_holding_weight_pays_each_lift_and_hold_step_the_object_is_up():
    """The reward added for holding (not the thesis's): nothing in refine or after a drop."""
    rewards = fw.RewardConfig(holding_weight=0.5)
    config = EnvConfig(num_envs=2, physics="c", rewards=rewards)
    env = Jitted(GraspRefineEnv(config, types=np.array([0, 0])))
    state = env.reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    holding, total, epsdelta = [], [], []
    for step in range(config.episode_length):
        state = env.step(state, tighten_vs_open(step))
        holding.append(np.asarray(state.metrics["reward_holding"]))
        total.append(np.asarray(state.reward))
        epsdelta.append(np.asarray(state.metrics["reward_framework_epsdelta"]))
    holding, total = np.array(holding), np.array(total)
    assert np.asarray(state.info["sustained_holding"]).tolist() == [True, False]
    assert np.all(holding[: config.refine_steps] == 0.0)
    # the holder is up from early in the lift to the end; the opened hand never lifts it
    assert np.all(holding[-config.hold_steps - 2 :, 0] == 0.5)
    assert np.all(holding[:, 1] == 0.0)
    np.testing.assert_allclose(total, np.array(epsdelta), rtol=1e-6)
    eps = np.array(epsdelta) - holding
    assert np.all(eps[-config.hold_steps :, 0] > 0.0)  # the metrics' part is still paid


def test_blown_up_simulation_is_contained(cuboid_env):
    """A NaN in env 0's physics state: no NaN reaches obs or reward, env 0 is marked failed."""
    env = cuboid_env
    state = env.reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    rows = np.asarray(state.data.core).copy().view(np.float64)
    rows[0, 1:4] = np.nan  # object position in MuJoCo's state row (time, qpos, ...)
    data = dataclasses.replace(state.data, core=jnp.asarray(rows.view(np.uint32)))
    state = env.step(state.replace(data=data), jnp.zeros((2, 9)))
    assert np.all(np.isfinite(np.asarray(state.obs))) and np.all(
        np.isfinite(np.asarray(state.reward))
    )
    assert np.asarray(state.info["failed"]).tolist() == [True, False]
    assert np.asarray(state.done).tolist() == [True, False]
    assert float(state.reward[0]) == 0.0 and float(state.metrics["failed"][0]) == 1.0


def test_paper_cases_load_and_run(mixed_env):
    if not PAPER.exists():
        pytest.skip(f"reference file not present at {PAPER}")
    cases = case_lib.load_cases(PAPER)
    # one case of each type, case H (the largest wrist error)
    pick = [
        int(np.flatnonzero((cases.object_type == t) & (cases.trans_l2_error > 0.065))[0])
        for t in (0, 1, 2)
    ]
    chosen = case_lib.to_jax(cases.take(np.array(pick)))
    env = GraspRefineEnv(EnvConfig(num_envs=3, physics="c"), types=np.asarray(chosen.object_type))
    state = jax.jit(env.reset_to_case)(jax.random.key(0), chosen)
    used = np.asarray(state.info["case"].wrist_error)
    # a case the reset left standing keeps its error; a knocked one ran a redraw of its norms
    kept = np.asarray(state.info["reset_tries"]) == 1
    np.testing.assert_allclose(used[kept], np.asarray(chosen.wrist_error)[kept])
    for part, norm in ((slice(0, 3), chosen.trans_l2_error), (slice(3, 6), chosen.rot_l2_error)):
        np.testing.assert_allclose(np.linalg.norm(used[:, part], axis=1), norm, atol=1e-6)
    state = jax.jit(env.step)(state, jnp.zeros((3, 9)))
    assert np.all(np.isfinite(np.asarray(state.obs)))


def test_bad_input_is_rejected_clearly(cuboid_env):
    cuboid_env = cuboid_env.env
    with pytest.raises(ValueError, match=r"action must have shape \(2, 9\)"):
        cuboid_env.step(None, jnp.zeros((3, 9)))
    with pytest.raises(ValueError, match=r"unknown contact framework 'skin'.*full"):
        EnvConfig(contact_framework="skin")
    with pytest.raises(ValueError, match=r"unknown reward framework"):
        EnvConfig(reward_framework="dense")
    with pytest.raises(ValueError, match="physics must be one of"):
        EnvConfig(physics="gazebo")
    wrong = ground_truth_cuboids(2)
    wrong = dataclasses.replace(wrong, object_type=jnp.array([0, 2], jnp.int32))
    with pytest.raises(ValueError, match="slot types"):
        cuboid_env.reset_to_case(jax.random.key(0), wrong)


def test_approach_pose_bows_and_paces_between_the_same_ends():
    retreat = jnp.array([[0.0, 0.0, 0.12, 0.1, 0.2, 0.3]] * 2)
    target = jnp.array([[0.1, 0.2, 0.05, 0.1, 0.2, 0.3], [0.0, 0.1, 0.1, -0.1, 0.0, 0.2]])
    straight = ApproachVariation.none(2)
    for time_fraction in (0.0, 0.3, 1.0, 1.5):
        np.testing.assert_array_equal(
            approach_pose(retreat, target, time_fraction, straight),
            approach_pose(retreat, target, time_fraction),
        )
    np.testing.assert_allclose(approach_pose(retreat, target, 0.5), (retreat + target) / 2)
    bow = jnp.array([[0.01, -0.01, 0.005], [-0.004, 0.0, 0.008]])
    varied = ApproachVariation(bow=bow, pace=jnp.array([0.5, 0.8]))
    # a quarter of the approach time is halfway along the first env's path: its full bow
    mid = approach_pose(retreat, target, 0.25, varied)
    np.testing.assert_allclose(mid[0, :3], (retreat[0, :3] + target[0, :3]) / 2 + bow[0], atol=1e-7)
    np.testing.assert_allclose(mid[0, 3:], target[0, 3:], atol=1e-7)
    fraction = 0.25 / 0.8
    expected = retreat[1] + fraction * (target[1] - retreat[1])
    expected = expected.at[:3].add(math.sin(math.pi * fraction) * bow[1])
    np.testing.assert_allclose(mid[1], expected, atol=1e-7)
    # done at its pace, and still there after
    for time_fraction in (0.8, 1.0, 2.0):
        np.testing.assert_allclose(approach_pose(retreat, target, time_fraction, varied), target)
    draws = ApproachVariation.draw(jax.random.key(0), 500, 0.01, 0.6)
    assert float(jnp.abs(draws.bow).max()) <= 0.01 and float(jnp.abs(draws.bow).min()) < 1e-4
    assert 0.6 <= float(draws.pace.min()) < 0.61 and 0.99 < float(draws.pace.max()) <= 1.0


def test_a_knocked_over_test_case_is_retried_along_varied_approaches_keeping_its_error():
    # the squeezed reset's retry (case_retry "approach", configs/squeezed-reset.toml)
    # the thesis's case 164: a cuboid the straight approach knocks over (its error drives the
    # hand 2.6 cm towards the box); 44 % of varied approaches leave it standing (measured over
    # 48 draws). Case 160, the same box at a smaller error, stands on the first try.
    rows = np.array([164, 160])
    cases = jax.tree_util.tree_map(lambda x: np.asarray(x)[rows], case_lib.load_cases(PAPER))
    types = np.asarray(cases.object_type, np.int32)
    outcome = {}
    straight = {"retry_max_bow": 0.0, "retry_min_pace": 1.0}
    for name, changes in (("varied", {}), ("straight", straight)):
        config = dataclasses.replace(SQUEEZED, num_envs=2, physics="c", **changes)
        env = GraspRefineEnv(config, types=types)
        state = jax.jit(env.reset_to_case)(jax.random.key(0), case_lib.to_jax(cases))
        outcome[name] = (
            np.asarray(state.info["reset_tries"]).tolist(),
            np.asarray(state.info["reset_unstable"]).tolist(),
        )
        np.testing.assert_allclose(
            np.asarray(state.info["case"].wrist_error), cases.wrist_error, atol=1e-7
        )
    tries, unstable = outcome["varied"]
    assert 2 <= tries[0] < 8 and tries[1] == 1 and unstable == [False, False], outcome
    # the same physics along the same path knocks it over every time (the retry before issue 19)
    assert outcome["straight"] == ([8, 1], [True, False]), outcome


def test_bad_retry_settings_are_rejected():
    with pytest.raises(ValueError, match="retry_min_pace"):
        EnvConfig(retry_min_pace=0.0)
    with pytest.raises(ValueError, match="case_reset_tries"):
        EnvConfig(case_reset_tries=0)
