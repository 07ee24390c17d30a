"""Physics tests on the MuJoCo C back-end (mujoco.batch through jax.pure_callback)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.constants import SPHERE
from mjxgrasp.env.cases import sample_objects
from mjxgrasp.env.grasp_script import object_ground_truth, scripted_grasp
from mjxgrasp.physics import make_physics, resolve_backend
from mjxgrasp.scene import make_object_params
from tests._physics_common import (
    SQUEEZED,
    backed_off,
    grasp_outcomes,
    vmap_matches_separate,
    wrist_motion,
)

BACKEND = "c"


@pytest.fixture(scope="module")
def grasps():
    return grasp_outcomes(BACKEND)


def test_scripted_grasp_holds(grasps):
    """The squeezed reset's grasp script at zero wrist error, then the zero action's lift and
    hold."""
    held = grasps["closed"]["held"]
    types = grasps["physics"].types
    # the 9.8 x 9.9 x 16.5 cm, 0.21 kg cuboid drops: the largest boxes of the training ranges
    # are the zero action's one miss at zero error (1 of 300 in
    # studies/squeezed-40/zero_error_sweep.py; the grip's 0.4 rad squeeze, issue 19: at 0.2 the
    # 4.1 x 4.7 x 21.3 cm one dropped too)
    assert held[types == 0].sum() >= 9
    assert held[types == 1].sum() >= 9
    assert held[types == 2].sum() >= 8


def test_open_fingers_object_stays_down(grasps):
    assert not grasps["opened"]["held"].any()
    lifted = grasps["opened"]["obj_z"][:, -1] - grasps["opened"]["z0"]
    assert (lifted < 0.02).all()


def test_held_force_balances_weight():
    """Held cuboids: the links' sensed total force on the object is Newton's m (a - g) over a
    physics step, and in the hold it carries the weight (vertical = m g within 5 %)."""
    ph = make_physics(None, 6, BACKEND, types=np.zeros(6, np.int32))
    obj = sample_objects(jax.random.PRNGKey(5), ph.types)
    grasp = jax.jit(lambda o, g: scripted_grasp(ph, o, g, SQUEEZED))
    held, tr = grasp(obj, object_ground_truth(ph, obj))
    assert np.asarray(tr["held"]).all()
    # the readout's contact data are those of the step's start, so they make that step's
    # change of the object's velocity
    st = ph.step(held, held.ctrl, 1)
    ro = ph.sense(st)
    m = np.asarray(obj.mass)
    accel = (np.asarray(ro.obj_linvel) - np.asarray(ph.sense(held).obj_linvel)) / ph.dt
    f = np.asarray(ro.force_world.sum(1))
    mg = m * 9.81
    np.testing.assert_allclose(
        f, m[:, None] * accel + np.outer(mg, [0, 0, 1]), atol=1e-4 * mg.min()
    )
    np.testing.assert_allclose(f[:, 2], mg, rtol=0.05)
    # contact-frame normal components are compressive, normals unit length where in contact
    fc = np.asarray(ro.force_contact)
    inc = np.asarray(ro.in_contact)
    assert (fc[..., 0][inc] > 0).all()
    np.testing.assert_allclose(np.linalg.norm(np.asarray(ro.normal_world)[inc], axis=-1), 1, 1e-5)
    # hand-frame figures are the world ones rotated into the shell frame
    rot = np.asarray(ro.hand_rot)
    np.testing.assert_allclose(
        np.einsum("bji,blj->bli", rot, np.asarray(ro.force_world)), ro.force_hand, atol=1e-4
    )


def test_resting_object_normal_force_equals_weight():
    """Object on the ground (hand far away): summed ground normal force = m g within 5 %."""
    import mujoco

    ph = make_physics(None, 4, BACKEND, types=np.array([0, 0, 1, 1]))
    obj = make_object_params(
        ph.types, [[0.06, 0.05, 0.15]] * 2 + [[0.04, 0.2, 0]] * 2, [0.1, 0.4, 0.2, 0.35]
    )
    far = jnp.tile(jnp.array([0.0, -0.3, 0.4, -np.pi / 2, 0, 0]), (4, 1))
    st = ph.init(obj, far)
    u = jnp.concatenate([far, jnp.zeros((4, 3))], -1)
    for _ in range(20):
        st = ph.step(st, u, 10)
    ro = ph.sense(st)
    assert np.asarray(ro.obj_ground).all()
    # independent reference: mj_contactForce on each env's own MjData
    for t, bt in ph.batches.items():
        for k, env in enumerate(ph.slots[t]):
            m = bt.get_model(k)
            d = bt.get_data(k)
            mujoco.mj_forward(m, d)
            fn = 0.0
            for c in range(d.ncon):
                f6 = np.zeros(6)
                mujoco.mj_contactForce(m, d, c, f6)
                fn += f6[0] * abs(d.contact[c].frame[2])
            np.testing.assert_allclose(fn, obj.mass[env] * 9.81, rtol=0.05)
            np.testing.assert_allclose(m.body_mass[ph.obj_body[t]], obj.mass[env], rtol=1e-6)


def test_random_actions_no_nan_and_sphere_stays():
    ph = make_physics(None, 6, BACKEND)
    obj = sample_objects(jax.random.PRNGKey(7), ph.types)
    goal = object_ground_truth(ph, obj)
    start = backed_off(goal, 0.15)
    st = ph.init(obj, start)
    sphere = ph.types == SPHERE

    def body(carry, key):
        s, u = carry
        du = jax.random.uniform(key, (6, 9), minval=-1, maxval=1)
        u = u + du * jnp.array([0.005] * 3 + [0.0087] * 3 + [0.14] * 3)
        u = u.at[:, 6:].set(jnp.clip(u[:, 6:], 0, 3))
        # keep the sphere envs' wrists still so that their spheres stay untouched
        u = jnp.where(sphere[:, None], jnp.concatenate([start, jnp.zeros((6, 3))], -1), u)
        s = ph.step(s, u, 1)
        return (s, u), ph.sense(s).obj_pos

    u0 = jnp.concatenate([start, jnp.zeros((6, 3))], -1)
    keys = jax.random.split(jax.random.PRNGKey(8), 1000)
    (st, _), pos = jax.jit(lambda s: jax.lax.scan(body, (s, u0), keys))(st)
    leaves = jax.tree.leaves(ph.sense(st))
    assert all(np.isfinite(np.asarray(x, float)).all() for x in leaves)
    ro = ph.sense(st)
    assert np.asarray(ro.obj_mount)[sphere].all()
    assert np.abs(np.asarray(pos)[:, sphere, :2] - np.array([0, 0.2])).max() < 2e-3


def test_wrist_motion_reaches_target():
    pose, target = wrist_motion(make_physics(None, 3, BACKEND))
    assert np.abs(pose[:, :3] - target[:, :3]).max() < 1e-3


def test_step_is_pure_and_deterministic():
    ph = make_physics(None, 3, BACKEND)
    obj = sample_objects(jax.random.PRNGKey(2), ph.types)
    goal = object_ground_truth(ph, obj)
    st0 = ph.init(obj, goal)
    u = jnp.concatenate([goal, jnp.full((3, 3), 1.0)], -1)
    a = ph.step(ph.step(st0, u, 5), u, 5)
    b = ph.step(ph.step(st0, u, 5), u, 5)
    np.testing.assert_array_equal(np.asarray(a.core), np.asarray(b.core))


def test_bad_input_errors():
    ph = make_physics(None, 3, BACKEND)
    obj = sample_objects(jax.random.PRNGKey(0), ph.types)
    with pytest.raises(ValueError, match="wrist_pose"):
        ph.init(obj, jnp.zeros((2, 6)))
    st = ph.init(obj, jnp.zeros((3, 6)).at[:, 2].set(0.5))
    with pytest.raises(ValueError, match="ctrl"):
        ph.step(st, jnp.zeros((3, 8)))
    with pytest.raises(ValueError, match="obj.type"):
        ph.init(sample_objects(jax.random.PRNGKey(0), np.array([2, 2, 2])), jnp.zeros((3, 6)))
    with pytest.raises(ValueError, match="physics"):
        resolve_backend("gpu")


def test_outer_vmap_over_models_equals_separate_calls():
    """jit(vmap(...)) over a model axis of 2 (the training code's layout) gives bit-identical
    states and readouts to two separate calls: the callback flattens the axis into 2 x B sims."""
    ph = make_physics(None, 3, BACKEND)
    vm, sep = vmap_matches_separate(ph)
    for i in range(2):
        for a, b in zip(vm[i], sep[i], strict=True):
            np.testing.assert_array_equal(a, b)
    # the two models really differ (different objects and commands)
    assert not np.array_equal(sep[0][0], sep[1][0])


def test_harder_contact_impedance_penetrates_less():
    """A 0.4 kg box resting on the ground sinks less with contact_solimp (0.97, 0.995, .)."""
    import mujoco

    from mjxgrasp.scene.mjcf import SceneConfig, build_mjcf

    def rest_penetration(solimp):
        m = mujoco.MjModel.from_xml_string(
            build_mjcf(0, SceneConfig(contact_solimp=solimp), sensors=False)
        )
        m.body_mass[m.body("object").id] = 0.4
        d = mujoco.MjData(m)
        d.qpos[m.joint("wrist_z").qposadr[0]] = 0.6  # hand well above the object
        d.ctrl[m.actuator("wrist_z").id] = 0.6
        for _ in range(300):
            mujoco.mj_step(m, d)
        ground = m.geom("ground").id
        return -min(d.contact[i].dist for i in range(d.ncon) if ground in d.contact[i].geom)

    soft, hard = rest_penetration((0.9, 0.95, 0.001)), rest_penetration((0.97, 0.995, 0.001))
    assert 0 < hard < 0.5 * soft
    with pytest.raises(ValueError, match="contact_solimp"):
        SceneConfig(contact_solimp=(0.9, 1.2, 0.001))
    with pytest.raises(ValueError, match="contact_solimp"):
        SceneConfig(contact_solimp=(0.9, 0.95))


# fields mj_setConst also derives from the object that no step reads: a light's rest position
# and dof_length (scaling of the rotational dofs for sleeping and statistics)
_NOT_DYNAMICS = {"light_poscom0", "dof_length"}


def test_object_fields_equal_mj_setconst():
    """Every model constant that MuJoCo derives from the object's size, mass and inertia is
    written per simulation, for every object type of a mixed batch, with MuJoCo's own value
    (a stale dof_M0 once made every object move with the MJCF's default mass and inertia, and
    the spheres' fields once went to the mount, body 1 of their model)."""
    from tests._physics_common import reference_model

    ph = make_physics(None, 6, BACKEND)
    obj = sample_objects(jax.random.PRNGKey(3), ph.types)
    fields = {k: np.asarray(v, np.float64) for k, v in ph.object_fields(obj).items()}
    for t in ph.present:
        ph._write_objects(t, fields)
        default = ph.models[t]
        for k, i in enumerate(ph.slots[t]):
            ref = reference_model(ph, obj, i)
            derived = {
                name
                for name in dir(ref)
                if not name.startswith("_")
                and isinstance(getattr(ref, name), np.ndarray)
                and getattr(ref, name).dtype.kind == "f"
                and not np.array_equal(getattr(ref, name), getattr(default, name))
            }
            missing = derived - set(ph.expanded[t]) - _NOT_DYNAMICS
            assert not missing, f"type {t}: not written per simulation: {sorted(missing)}"
            for name, values in ph.expanded[t].items():
                np.testing.assert_allclose(
                    values[k], getattr(ref, name), rtol=1e-6, atol=1e-9, err_msg=f"{t} {name}"
                )


def test_squeezed_objects_move_as_mujoco_with_their_own_mass():
    from tests._physics_common import squeezed_like_reference

    got, want = squeezed_like_reference(make_physics(None, 6, BACKEND))
    # the stale mass matrix put these 0.01-0.1 apart; float64 round-off differs by < 1e-6
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_mujoco_warnings_go_to_the_runs_log_and_are_counted(tmp_path, capfd, monkeypatch):
    """MuJoCo's "Nan, Inf or huge value" warnings once reached the terminal and a
    MUJOCO_LOG.TXT in the working directory."""
    import os

    import mujoco

    monkeypatch.chdir(tmp_path)
    from mjxgrasp.physics.mujoco_log import mujoco_log_to

    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    before = mujoco.MjLogConfig.get().logfile
    with mujoco_log_to(tmp_path / "run" / "mujoco.log") as warnings:
        d.qvel[:] = np.nan
        mujoco.mj_step(m, d)
    assert warnings.count == 1
    assert "QVEL" in (tmp_path / "run" / "mujoco.log").read_text()
    assert "QVEL" not in capfd.readouterr().err
    assert mujoco.MjLogConfig.get().logfile == before
    assert not os.path.exists("MUJOCO_LOG.TXT")
