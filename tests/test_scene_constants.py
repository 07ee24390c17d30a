"""constants.py is the one home of the scene's figures: the MJCF, the spawn pose, the flexures'
start and gravity follow it."""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp import constants
from mjxgrasp.constants import FLEX_RATIO, GRAVITY, SPHERE
from mjxgrasp.physics import make_physics
from mjxgrasp.scene import make_object_params
from mjxgrasp.scene.mjcf import QPOS_INDEX, build_mjcf

# the open hand, well away from the object
AWAY = jnp.array([[0.0, -0.25, 0.3, -np.pi / 2, 0.0, 0.0]])


def test_a_moved_object_y_keeps_the_sphere_on_its_mount(monkeypatch):
    monkeypatch.setattr(constants, "OBJECT_Y", 0.35)
    model = mujoco.MjModel.from_xml_string(build_mjcf(SPHERE))
    assert model.body("mount").pos.tolist() == [0.0, 0.35, 0.0]
    assert model.body("object").pos[1] == 0.35
    ph = make_physics(None, 1, "c", types=np.array([SPHERE]))
    obj = make_object_params(jnp.array([SPHERE]), jnp.array([[0.07, 0.07, 0.07]]), 0.2)
    np.testing.assert_allclose(np.asarray(ph.spawn_position(obj))[0, :2], [0.0, 0.35])
    state = ph.init(obj, AWAY)
    state = ph.step(state, jnp.concatenate([AWAY, jnp.zeros((1, 3))], -1), 100)  # 1 s
    ro = ph.sense(state)
    assert bool(ro.obj_mount[0]) and not bool(ro.obj_ground[0])
    np.testing.assert_allclose(np.asarray(ro.obj_pos)[0, :2], [0.0, 0.35], atol=2e-3)
    assert float(jnp.linalg.norm(ro.obj_linvel[0])) < 1e-2


def test_gravity_and_the_flexures_start_come_from_constants():
    model = mujoco.MjModel.from_xml_string(build_mjcf(0))
    assert model.opt.gravity.tolist() == [0.0, 0.0, -GRAVITY]
    ph = make_physics(None, 1, "c", types=np.array([0]))
    finger = jnp.array([[0.5, 1.0, 1.5]])
    qpos = np.asarray(ph._qpos(jnp.zeros((1, 3)), AWAY, finger))[0]
    for i in range(3):
        for ab in "ab":
            assert qpos[QPOS_INDEX[f"flex_{ab}_{i + 1}"]] == np.float32(FLEX_RATIO * finger[0, i])
