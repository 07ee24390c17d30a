"""The env and physics on the MJX-Warp back-end (MuJoCo Warp with no-slip, here on the CPU).

Kept small: Warp compiles its kernels once per machine (cached in ~/.cache/warp) and runs slowly
on a CPU, so one env of 2 cuboids is compiled once (reset and step) and shared by the module.
"""

import jax
import numpy as np
import pytest
from _env_common import check_blown_up_env_is_contained, ground_truth_cuboids, tighten_vs_open

from mjxgrasp.env.cases import sample_objects
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv
from mjxgrasp.env.grasp_script import object_ground_truth
from mjxgrasp.physics import make_physics, resolve_backend, warp_backend
from tests._physics_common import backed_off, vmap_matches_separate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def env():
    warp_env = GraspRefineEnv(EnvConfig(num_envs=2, physics="warp"), types=np.array([0, 0]))
    assert warp_env.backend == "warp"
    return warp_env, jax.jit(warp_env.reset_to_case), jax.jit(warp_env.step)


def test_warp_ground_truth_cuboid_tightened_is_held_and_opening_drops(env):
    warp_env, reset_to_case, step = env
    assert warp_env.physics.config.noslip_iterations == 3
    assert (
        warp_env.physics.mx[0].opt._impl.noslip_iterations == 3
    )  # the scene's setting reaches Warp
    state = reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    again = reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    np.testing.assert_array_equal(np.asarray(state.obs), np.asarray(again.obs))
    assert np.asarray(state.info["reset_unstable"]).tolist() == [False, False]
    z0 = np.asarray(state.data.readout.obj_pos[:, 2])
    for i in range(warp_env.config.episode_length):
        state = step(state, tighten_vs_open(i))
        assert np.all(np.isfinite(np.asarray(state.obs)))
    assert np.asarray(state.info["sustained_holding"]).tolist() == [True, False]
    assert np.asarray(state.info["step"]).tolist() == [27, 21]
    # the held cuboid went up with the lift (0.15 m), the released one fell back down
    rise = np.asarray(state.data.readout.obj_pos[:, 2]) - z0
    assert rise[0] > 0.12, rise


def test_warp_blown_up_simulation_is_contained(env):
    _, reset_to_case, step = env
    check_blown_up_env_is_contained(reset_to_case, step)


def test_warp_outer_vmap_folds_into_worlds_and_matches_separate_calls():
    """Under an outer jax.vmap (models) the worlds of all copies run in one Warp call whose
    contact buffer is sized for all of them, and each copy's result equals its own call's."""
    ph = make_physics(None, 3, "warp")
    vmapped, separate = vmap_matches_separate(ph, nsub=1, nctrl=2)
    for model in range(2):
        for a, b in zip(vmapped[model], separate[model], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    # one world per slot type alone, two under the vmap over 2 models
    assert sorted(ph._templates) == [(t, n) for t in (0, 1, 2) for n in (1, 2)]


def test_warp_contact_overflow_marks_the_world_blown_up(monkeypatch):
    """Worlds whose contacts do not fit the shared buffer read as blown up (NaN), not as a
    quietly wrong grasp."""
    monkeypatch.setattr(warp_backend, "CONTACTS_PER_WORLD", 1)
    ph = make_physics(None, 2, "warp", types=np.array([0, 0]))
    obj = sample_objects(jax.random.PRNGKey(0), ph.types)
    goal = object_ground_truth(ph, obj)
    # the cuboids drop the spawn clearance (1 cm) onto the ground: 4 box-plane contacts each
    state = ph.init(obj, backed_off(goal, 0.12))
    state = jax.jit(lambda s: jax.lax.fori_loop(0, 20, lambda _, x: ph.step(x, x.ctrl, 1), s))(
        state
    )
    assert not np.isfinite(np.asarray(ph.sense(state).obj_pos)).any()


def test_auto_is_c_without_a_gpu_and_unknown_physics_is_named():
    assert jax.default_backend() == "cpu"
    assert resolve_backend("auto") == "c"
    with pytest.raises(ValueError, match="'warp'"):
        EnvConfig(physics="wrap")


def test_warp_squeezed_objects_move_as_mujoco_with_their_own_mass():
    """Warp's per-world object fields give MuJoCo's own dynamics in a mixed batch (float32:
    within 1e-3; the stale fields put them 0.008-0.1 apart)."""
    from tests._physics_common import squeezed_like_reference

    got, want = squeezed_like_reference(make_physics(None, 6, "warp"))
    np.testing.assert_allclose(got, want, atol=1e-3)
