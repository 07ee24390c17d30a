"""Physics tests on the MJX-JAX back-end (CPU) and agreement with the C back-end.

MJX compiles are slow on this CPU (minutes for a 3-type scripted-grasp program), so the
tests share one compiled scripted-grasp program for all 30 envs (closed fingers only: the
open-finger case is a C test), and the single-model tests use a one-type batch (one model to
compile). These are the long physics tests of the suite (marked slow; they still run in CI).
"""

from __future__ import annotations

import numpy as np
import pytest

from mjxgrasp.scene.mjcf import SceneConfig
from tests._physics_common import grasp_outcomes

# MJX has no no-slip solver: both back-ends run without it, so they simulate the same model
SAME_PHYSICS = SceneConfig(noslip_iterations=0)


@pytest.fixture(scope="module")
def mjx_grasps():
    return grasp_outcomes("mjx", opened=False, config=SAME_PHYSICS)


@pytest.fixture(scope="module")
def c_grasps():
    return grasp_outcomes("c", opened=False, config=SAME_PHYSICS)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_mjx_batched_steps_do_not_hang_and_hold(mjx_grasps):
    """30 envs x ~200 batched control chunks on the CPU finish (the pytest timeout guards the
    batched-Cholesky hang) and the env's grasp script holds."""
    held = mjx_grasps["closed"]["held"]
    types = mjx_grasps["physics"].types
    # the squeezed reset's grasp script (0.4 rad squeeze; tests/_physics_common.SQUEEZED) drops the largest of these
    # cuboids at zero error, with the no-slip solver or without (tests/test_physics_c.py);
    # without it the spheres creep out of its grip (docs/RESULTS.md, "Spheres"): 5 of 10 held
    # here, the same objects as the C back-end under the same physics (measured: 9 / 10 / 5 on
    # both; test_backends_agree_on_... asks >= 28 of 30 alike)
    assert held[types == 0].sum() >= 9
    assert held[types == 1].sum() >= 9
    assert held[types == 2].sum() >= 5
    assert np.isfinite(mjx_grasps["closed"]["obj_z"]).all()


@pytest.mark.slow
def test_backends_agree_on_grasp_outcomes(mjx_grasps, c_grasps):
    # same objects on both sides (same key and schedule)
    np.testing.assert_array_equal(
        np.asarray(mjx_grasps["obj"].size), np.asarray(c_grasps["obj"].size)
    )
    agree = mjx_grasps["closed"]["held"] == c_grasps["closed"]["held"]
    assert agree.sum() >= 28
