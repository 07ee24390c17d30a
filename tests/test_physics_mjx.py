"""Physics tests on the MJX-JAX back-end (CPU) and agreement with the C back-end.

MJX compiles one sub-program per object type, and each takes minutes on this CPU, so these
tests grip one type: 10 spheres, the type whose outcomes are closest to the edge (about half
held) and the only one with a mount, so agreement on each object's outcome is the sharpest
check. The cuboid is gripped on MJX by tests/test_env_mjx.py and moved by
tests/test_physics_mjx_single.py; every type is gripped on C (tests/test_physics_c.py) and warp
(tests/test_env_warp.py). Closed fingers only: the open-finger case is a C test. Marked slow;
they still run in CI.
"""

from __future__ import annotations

import numpy as np
import pytest

from mjxgrasp.constants import SPHERE
from mjxgrasp.scene.mjcf import SceneConfig
from tests._physics_common import grasp_outcomes

# MJX has no no-slip solver: both back-ends run without it, so they simulate the same model
SAME_PHYSICS = SceneConfig(noslip_iterations=0)
SPHERES = np.full(10, SPHERE)


@pytest.fixture(scope="module")
def mjx_grasps():
    return grasp_outcomes("mjx", opened=False, config=SAME_PHYSICS, types=SPHERES)


@pytest.fixture(scope="module")
def c_grasps():
    return grasp_outcomes("c", opened=False, config=SAME_PHYSICS, types=SPHERES)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_mjx_batched_steps_do_not_hang_and_hold(mjx_grasps):
    """10 envs x ~200 batched control chunks on the CPU finish (the pytest timeout guards the
    batched-Cholesky hang) and the env's grasp script holds some of the spheres."""
    held = mjx_grasps["closed"]["held"]
    # without the no-slip solver the spheres creep out of the squeezed reset's grip
    # (tests/_physics_common.SQUEEZED; docs/RESULTS.md, "Spheres"): measured 4 of these 10 held,
    # the same 4 on both back-ends
    assert 3 <= held.sum() <= 7
    assert np.isfinite(mjx_grasps["closed"]["obj_z"]).all()


@pytest.mark.slow
def test_backends_agree_on_grasp_outcomes(mjx_grasps, c_grasps):
    # same objects on both sides (same key and schedule)
    np.testing.assert_array_equal(
        np.asarray(mjx_grasps["obj"].size), np.asarray(c_grasps["obj"].size)
    )
    agree = mjx_grasps["closed"]["held"] == c_grasps["closed"]["held"]
    assert agree.sum() >= 9
