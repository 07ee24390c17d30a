"""Shared physics checks run on both back-ends (one compiled program per back-end)."""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.env.cases import sample_objects
from mjxgrasp.env.grasp_script import object_ground_truth, scripted_grasp
from mjxgrasp.physics import make_physics, pose_compose
from mjxgrasp.physics.types import full_ctrl
from mjxgrasp.train.config import load_config_file

B = 30  # 10 per type
# the physics tests grip as the project's squeezed reset does (configs/squeezed-reset.toml): a
# firm grip that tests what the contacts can hold; the default reset leaves the grip the contact
# made (tests/test_reset.py compares the two)
SQUEEZED = load_config_file(
    os.path.join(os.path.dirname(__file__), "..", "configs", "squeezed-reset.toml")
).env


def backed_off(goal: jax.Array, distance: float) -> jax.Array:
    """`goal` (B, 6) moved back by `distance` along its approach axis (TCP z), clear of the
    objects."""
    return pose_compose(goal, jnp.broadcast_to(jnp.array([0, 0, -distance, 0, 0, 0.0]), goal.shape))


def grasp_outcomes(
    backend: str,
    seed: int = 1,
    opened: bool = True,
    config=None,
    env_config=SQUEEZED,
    types: np.ndarray | None = None,
) -> dict:
    """Closed (and, if `opened`, open-finger) scripted grasps of random objects (30, a third per
    type, unless `types` gives each slot's type): the grasp script of `env_config` (close until
    contact, then the zero action's lift and hold)."""
    ph = make_physics(config, B if types is None else len(types), backend, types)
    obj = sample_objects(jax.random.PRNGKey(seed), ph.types)
    goal = object_ground_truth(ph, obj)
    run = jax.jit(lambda o, g, c: scripted_grasp(ph, o, g, env_config, close=c))
    _, closed = run(obj, goal, True)
    opened = run(obj, goal, False)[1] if opened else None
    return {
        "physics": ph,
        "obj": obj,
        "closed": jax.tree.map(np.asarray, closed),
        "opened": jax.tree.map(np.asarray, opened) if opened is not None else None,
    }


_ROLLOUTS: dict[tuple[int, int], tuple] = {}


def rollout(ph, nsub: int):
    """jit of (objects, wrist, ctrl, n) -> the state after `ph.init` and n steps of `ctrl`
    (`nsub` substeps each). The step count is traced, so every length is one program per physics
    and `nsub`: the MJX tests compile it once for the wrist motion and the separate calls."""
    key = (id(ph), nsub)
    if key not in _ROLLOUTS:

        def run(obj, wrist, ctrl, n):
            st = ph.init(obj, wrist)
            return jax.lax.fori_loop(0, n, lambda _, s: ph.step(s, ctrl, nsub), st)

        _ROLLOUTS[key] = (ph, jax.jit(run))  # ph kept, so its id is not reused
    return _ROLLOUTS[key][1]


def wrist_motion(ph) -> np.ndarray:
    """1 s contact-free wrist move (hand high above the objects): final TCP error (B,)."""
    obj = sample_objects(jax.random.PRNGKey(3), ph.types)
    start = jnp.tile(jnp.array([0.0, -0.2, 0.45, -np.pi / 2, 0.0, 0.0]), (ph.batch_size, 1))
    target = start + jnp.array([0.05, 0.03, -0.04, 0.1, -0.05, 0.08])
    u = jnp.concatenate([target, jnp.zeros((ph.batch_size, 3))], -1)
    st = rollout(ph, int(round(0.02 / ph.dt)))(obj, start, u, 50)
    ro = ph.sense(st)
    assert not np.asarray(ro.in_contact).any()
    return np.asarray(ro.wrist_pose), np.asarray(target)


def vmap_matches_separate(ph, nsub: int = 2, nctrl: int = 3) -> tuple[list, list]:
    """init + a few steps of two different models' batches, once under jax.vmap over a leading
    model axis of 2 (as jit(vmap(train)) calls the env) and once as two separate calls.
    Returns (vmapped leaves, separate leaves) per model, as numpy arrays."""
    b = ph.batch_size
    key_a, key_b = jax.random.split(jax.random.PRNGKey(11))
    objs = [sample_objects(k, ph.types) for k in (key_a, key_b)]
    goals = [object_ground_truth(ph, o) for o in objs]
    starts = [backed_off(g, 0.03 + 0.02 * i) for i, g in enumerate(goals)]
    ctrls = [jnp.concatenate([g, jnp.full((b, 3), 0.4 + 0.3 * i)], -1) for i, g in enumerate(goals)]

    run = rollout(ph, nsub)
    sep = [
        jax.tree.leaves(run(o, w, u, nctrl)) for o, w, u in zip(objs, starts, ctrls, strict=True)
    ]
    stack = lambda *xs: jax.tree.map(lambda *a: jnp.stack(a), *xs)  # noqa: E731
    vmapped = jax.jit(jax.vmap(run, in_axes=(0, 0, 0, None)))
    out = vmapped(stack(*objs), stack(*starts), stack(*ctrls), nctrl)
    vm = [[np.asarray(x[i]) for x in jax.tree.leaves(out)] for i in range(2)]
    return vm, [[np.asarray(x) for x in s] for s in sep]


def reference_model(ph, obj, i: int):
    """Env i's MjModel with its object's size, mass and inertia, and every constant that depends
    on them recomputed by MuJoCo itself (mj_setConst): the reference for the back-ends'
    per-env object fields."""
    import mujoco

    from mjxgrasp.scene.mjcf import build_mjcf

    t = int(ph.types[i])
    m = mujoco.MjModel.from_xml_string(build_mjcf(t, ph.config, sensors=ph.contact_sensors))
    fields = {k: np.asarray(v, np.float64)[i] for k, v in ph.object_fields(obj).items()}
    g, b = m.geom("object").id, m.body("object").id
    # the object's own inputs only: mj_setConst derives rbound, aabb, invweight0, dof_M0 ...
    m.geom_size[g] = fields["geom_size"]
    m.body_mass[b] = fields["body_mass"]
    m.body_inertia[b] = fields["body_inertia"]
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def squeezed_like_reference(ph, steps: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Objects (random sizes and masses, the slots' types) squeezed by the hand closing on them
    from the grasp pose (contacts push and turn them), stepped by the back-end and by mj_step on
    `reference_model`; returns (back-end qpos, reference qpos) of the object after `steps`."""
    import mujoco

    b = ph.batch_size
    obj = sample_objects(jax.random.PRNGKey(7), ph.types)
    goal = object_ground_truth(ph, obj)
    state = ph.init(obj, goal, finger_pos=jnp.full((b, 3), 0.9))
    ctrl = jnp.concatenate([goal, jnp.full((b, 3), 1.6)], -1)
    qpos0 = np.asarray(ph.host_qpos(state))
    out = jax.jit(lambda s: jax.lax.fori_loop(0, steps, lambda _, x: ph.step(x, ctrl, 1), s))(state)
    got = np.asarray(ph.host_qpos(out))[:, :7]
    ctrl = np.asarray(full_ctrl(ctrl), np.float64)
    want = []
    for i in range(b):
        m = reference_model(ph, obj, i)
        d = mujoco.MjData(m)
        d.qpos[:] = qpos0[i]
        d.ctrl[:] = ctrl[i]
        for _ in range(steps):
            mujoco.mj_step(m, d)
        want.append(d.qpos[:7].copy())
    return got, np.asarray(want)
