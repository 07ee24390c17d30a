"""Shared helpers of the env tests."""

import jax.numpy as jnp

from mjxgrasp.env import cases as case_lib


def ground_truth_cuboids(n: int) -> case_lib.GraspCase:
    """n identical mid-range cuboids (6 x 6 x 18 cm, 0.2 kg) at the ground-truth wrist pose."""
    return case_lib.GraspCase(
        object_type=jnp.zeros(n, jnp.int32),
        dims=jnp.tile(jnp.array([0.06, 0.06, 0.18]), (n, 1)),
        mass=jnp.full(n, 0.2),
        inertia_scale=jnp.full(n, 10.0),
        wrist_error=jnp.zeros((n, 6)),
        trans_l2_error=jnp.zeros(n),
        rot_l2_error=jnp.zeros(n),
    )
