"""MJX-JAX physics tests on a one-type batch (one model to compile): wrist motion against the C
back-end and the outer vmap over models. Split from test_physics_mjx.py so that the two
compile-bound files run on different test workers."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.physics import make_physics
from tests._physics_common import vmap_matches_separate, wrist_motion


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


def test_mjx_says_it_ignores_the_no_slip_solver():
    import warnings

    from mjxgrasp.scene.mjcf import SceneConfig

    with pytest.warns(UserWarning, match="noslip_iterations=3 is ignored by MJX"):
        make_physics(None, 2, "mjx", types=np.zeros(2, np.int32))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_physics(SceneConfig(noslip_iterations=0), 2, "mjx", types=np.zeros(2, np.int32))
