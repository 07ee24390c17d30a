"""Shared physics checks run on both back-ends (one compiled program per back-end)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.physics import make_physics
from mjxgrasp.physics.scripted import object_ground_truth, scripted_grasp
from mjxgrasp.scene import sample_object_params

B = 30  # 10 per type


def grasp_outcomes(backend: str, seed: int = 1) -> dict:
    """Closed and open-finger scripted grasps of 30 random objects, plus a free wrist move."""
    ph = make_physics(None, B, backend)
    obj = sample_object_params(jax.random.PRNGKey(seed), ph.types)
    goal = object_ground_truth(ph, obj)
    run = jax.jit(lambda o, g, c: scripted_grasp(ph, o, g, close=c))
    _, closed = run(obj, goal, True)
    _, opened = run(obj, goal, False)
    return {
        "physics": ph,
        "obj": obj,
        "closed": jax.tree.map(np.asarray, closed),
        "opened": jax.tree.map(np.asarray, opened),
    }


def wrist_motion(ph) -> np.ndarray:
    """1 s contact-free wrist move (hand high above the objects): final TCP error (B,)."""
    obj = sample_object_params(jax.random.PRNGKey(3), ph.types)
    start = jnp.tile(jnp.array([0.0, -0.2, 0.45, -np.pi / 2, 0.0, 0.0]), (ph.batch_size, 1))
    target = start + jnp.array([0.05, 0.03, -0.04, 0.1, -0.05, 0.08])
    st = ph.init(obj, start)
    u = jnp.concatenate([target, jnp.zeros((ph.batch_size, 3))], -1)
    nsub = int(round(0.02 / ph.dt))
    st = jax.jit(lambda s: jax.lax.fori_loop(0, 50, lambda _, x: ph.step(x, u, nsub), s))(st)
    ro = ph.sense(st)
    assert not np.asarray(ro.in_contact).any()
    return np.asarray(ro.wrist_pose), np.asarray(target)
