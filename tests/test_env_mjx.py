"""The env's physics-outcome and containment tests on the MJX-JAX back-end.

One compile of reset and step (minutes on a CPU) is shared by the tests of this module.
"""

import jax
import numpy as np
import pytest
from _env_common import check_blown_up_env_is_contained, ground_truth_cuboids, tighten_vs_open

from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv


@pytest.fixture(scope="module")
def env():
    mjx_env = GraspRefineEnv(EnvConfig(num_envs=2, physics="mjx"), types=np.array([0, 0]))
    assert mjx_env.backend == "mjx"
    return mjx_env, jax.jit(mjx_env.reset_to_case), jax.jit(mjx_env.step)


def test_mjx_a_tightened_grip_lifts_and_opening_drops_and_is_deterministic(env):
    mjx_env, reset_to_case, step = env
    state = reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    again = reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    np.testing.assert_array_equal(np.asarray(state.obs), np.asarray(again.obs))
    for i in range(mjx_env.config.episode_length):
        state = step(state, tighten_vs_open(i))
        assert np.all(np.isfinite(np.asarray(state.obs)))
    assert np.asarray(state.info["sustained_holding"]).tolist() == [True, False]
    assert np.asarray(state.info["step"]).tolist() == [27, 21]


def test_mjx_blown_up_simulation_is_contained(env):
    _, reset_to_case, step = env
    check_blown_up_env_is_contained(reset_to_case, step)
