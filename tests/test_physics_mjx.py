"""Physics tests on the MJX-JAX back-end (CPU) and agreement with the C back-end.

MJX compiles are slow on this CPU (minutes for a 3-type scripted-grasp program), so the
tests share one compiled scripted-grasp program for all 30 envs (closed fingers only: the
open-finger case is a C test), and the single-model tests use a one-type batch (one model to
compile). These are the long physics tests of the suite (marked slow; they still run in CI).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.physics import make_physics
from tests._physics_common import grasp_outcomes, vmap_matches_separate, wrist_motion


@pytest.fixture(scope="module")
def mjx_grasps():
    return grasp_outcomes("mjx", opened=False)


@pytest.fixture(scope="module")
def c_grasps():
    return grasp_outcomes("c", opened=False)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_mjx_batched_steps_do_not_hang_and_hold(mjx_grasps):
    """30 envs x ~330 batched control steps on the CPU finish (the pytest timeout guards the
    batched-Cholesky hang) and the scripted grasp holds."""
    held = mjx_grasps["closed"]["held"]
    types = mjx_grasps["physics"].types
    assert held[types == 0].sum() >= 9
    assert held[types == 1].sum() >= 9
    assert held[types == 2].sum() >= 8
    assert np.isfinite(mjx_grasps["closed"]["obj_z"]).all()


@pytest.mark.slow
def test_backends_agree_on_grasp_outcomes(mjx_grasps, c_grasps):
    # same objects on both sides (same key and schedule)
    np.testing.assert_array_equal(
        np.asarray(mjx_grasps["obj"].size), np.asarray(c_grasps["obj"].size)
    )
    agree = mjx_grasps["closed"]["held"] == c_grasps["closed"]["held"]
    assert agree.sum() >= 28


@pytest.fixture(scope="module")
def box_physics():
    """One-type MJX batch: a single model to compile."""
    return make_physics(None, 2, "mjx", types=np.zeros(2, np.int32))


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mjx_wrist_motion_matches_c(box_physics):
    """1 s contact-free wrist move ends within 1 mm of the target on MJX, and within 1 mm of
    the C back-end's end pose."""
    pose, target = wrist_motion(box_physics)
    assert np.abs(pose[:, :3] - target[:, :3]).max() < 1e-3
    pose_c, _ = wrist_motion(make_physics(None, 2, "c", types=box_physics.types))
    assert np.abs(pose[:, :3] - pose_c[:, :3]).max() < 1e-3
    assert np.abs(pose[:, 3:] - pose_c[:, 3:]).max() < 1e-2


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_mjx_outer_vmap_over_models_equals_separate_calls(box_physics):
    """jit(vmap(...)) over a model axis of 2 matches two separate calls (float32 tolerance)."""
    vm, sep = vmap_matches_separate(box_physics, nsub=2, nctrl=2)
    for i in range(2):
        for a, b in zip(vm[i], sep[i], strict=True):
            if np.issubdtype(a.dtype, np.floating):
                np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
            else:
                np.testing.assert_array_equal(a, b)
    assert not np.allclose(sep[0][0], sep[1][0])
    assert jnp.isfinite(jnp.asarray(vm[0][0])).all()
