"""Shared physics checks run on both back-ends (one compiled program per back-end)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.physics import make_physics
from mjxgrasp.physics.scripted import object_ground_truth, retreat_pose, scripted_grasp
from mjxgrasp.scene import sample_object_params

B = 30  # 10 per type


def grasp_outcomes(backend: str, seed: int = 1, opened: bool = True, config=None) -> dict:
    """Closed (and, if `opened`, open-finger) scripted grasps of 30 random objects."""
    ph = make_physics(config, B, backend)
    obj = sample_object_params(jax.random.PRNGKey(seed), ph.types)
    goal = object_ground_truth(ph, obj)
    run = jax.jit(lambda o, g, c: scripted_grasp(ph, o, g, close=c))
    _, closed = run(obj, goal, True)
    opened = run(obj, goal, False)[1] if opened else None
    return {
        "physics": ph,
        "obj": obj,
        "closed": jax.tree.map(np.asarray, closed),
        "opened": jax.tree.map(np.asarray, opened) if opened is not None else None,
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


def vmap_matches_separate(ph, nsub: int = 2, nctrl: int = 3) -> tuple[list, list]:
    """init + a few steps of two different models' batches, once under jax.vmap over a leading
    model axis of 2 (as jit(vmap(train)) calls the env) and once as two separate calls.
    Returns (vmapped leaves, separate leaves) per model, as numpy arrays."""
    b = ph.batch_size
    key_a, key_b = jax.random.split(jax.random.PRNGKey(11))
    objs = [sample_object_params(k, ph.types) for k in (key_a, key_b)]
    goals = [object_ground_truth(ph, o) for o in objs]
    starts = [retreat_pose(g, 0.03 + 0.02 * i) for i, g in enumerate(goals)]
    ctrls = [jnp.concatenate([g, jnp.full((b, 3), 0.4 + 0.3 * i)], -1) for i, g in enumerate(goals)]

    def run(o, w, u):
        st = ph.init(o, w)
        return jax.lax.fori_loop(0, nctrl, lambda _, s: ph.step(s, u, nsub), st)

    sep = [
        jax.tree.leaves(jax.jit(run)(o, w, u)) for o, w, u in zip(objs, starts, ctrls, strict=True)
    ]
    stack = lambda *xs: jax.tree.map(lambda *a: jnp.stack(a), *xs)  # noqa: E731
    out = jax.jit(jax.vmap(run))(stack(*objs), stack(*starts), stack(*ctrls))
    vm = [[np.asarray(x[i]) for x in jax.tree.leaves(out)] for i in range(2)]
    return vm, [[np.asarray(x) for x in s] for s in sep]
