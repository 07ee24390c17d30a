"""Contact frameworks give the thesis's input sizes and scaling; reward frameworks equal their formulas."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.env import frameworks as F
from mjxgrasp.physics.types import mat_to_rpy, pose_compose, quat_to_mat, rpy_to_mat


def _readout(seed=0, contacts=(True, False, True, True, False, False, True)):
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(7, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return dict(
        joints=jnp.asarray(rng.uniform(0, 1, 7), jnp.float32),
        in_contact=jnp.asarray(contacts),
        position_hand=jnp.asarray(rng.uniform(-0.1, 0.2, (7, 3)), jnp.float32),
        normal_hand=jnp.asarray(normals, jnp.float32),
        force_contact=jnp.asarray(rng.uniform(-25, 25, (7, 3)), jnp.float32),
    )


@pytest.mark.parametrize(
    ("name", "size"), [("full", 70), ("normal", 56), ("binary", 56), ("none", 7)]
)
def test_observation_sizes(name, size):
    assert F.observation_size(name) == size
    obs = jax.jit(F.make_observation, static_argnums=0)(name, **_readout())
    assert obs.shape == (size,) and obs.dtype == jnp.float32
    assert float(obs.min()) >= 0.0 and float(obs.max()) <= 1.0


def test_full_layout_scaling_and_zero_without_contact():
    r = _readout()
    obs = np.asarray(F.make_observation("full", **r))
    b = F.ObservationBounds()
    np.testing.assert_allclose(obs[0], (float(r["joints"][0]) + 0.01) / 3.01, rtol=1e-6)
    np.testing.assert_allclose(obs[3], min((float(r["joints"][3]) + 0.01) / 0.61, 1.0), rtol=1e-6)
    links = obs[7:].reshape(7, 9)
    assert np.all(links[1] == 0) and np.all(links[4] == 0) and np.all(links[5] == 0)
    # link 2 (proximal 2) in contact: normal, position, force each scaled by its bounds
    low, high = np.array(b.finger_position_low), np.array(b.finger_position_high)
    expected_pos = np.clip((np.asarray(r["position_hand"][2]) - low) / (high - low), 0, 1)
    np.testing.assert_allclose(links[2, 3:6], expected_pos, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(links[2, :3], (np.asarray(r["normal_hand"][2]) + 1) / 2, rtol=1e-5)
    expected_force = np.clip((np.asarray(r["force_contact"][2]) + 20) / 40, 0, 1)
    np.testing.assert_allclose(links[2, 6:], expected_force, rtol=1e-5, atol=1e-6)
    # the palm's normal z is scaled on [0, 1]
    np.testing.assert_allclose(links[0, 2], np.clip(float(r["normal_hand"][0, 2]), 0, 1), atol=1e-6)


def test_normal_and_binary_keep_one_force_input():
    r = _readout()
    normal = np.asarray(F.make_observation("normal", **r))[7:].reshape(7, 7)
    binary = np.asarray(F.make_observation("binary", **r))[7:].reshape(7, 7)
    full = np.asarray(F.make_observation("full", **r))[7:].reshape(7, 9)
    np.testing.assert_allclose(normal[:, 6], full[:, 6])
    np.testing.assert_array_equal(binary[:, 6], np.asarray(r["in_contact"], np.float32))
    np.testing.assert_allclose(binary[:, :6], full[:, :6])


def test_unknown_frameworks_are_rejected_with_the_valid_names():
    with pytest.raises(ValueError, match=r"unknown contact framework 'tactile'.*full"):
        F.observation_size("tactile")
    with pytest.raises(ValueError, match=r"unknown reward framework 'dense'.*epsdelta"):
        F.reward_terms("dense", 0.1, 0.01, 1.0, 0.0)


def test_reward_frameworks_equal_their_formulas():
    eps_f, eps_tau, delta = 0.35, 0.012, 6.0
    eps = (eps_f / 0.7 + 5 * eps_tau / 0.03) / 6
    delta_n = delta / 12
    expected = {
        "epsdelta": (eps + 0.5 * delta_n) / 1.5,
        "delta": delta_n,
        "eps": eps,
        "binary": 0.0,
    }
    for name, value in expected.items():
        terms = F.reward_terms(name, eps_f, eps_tau, delta, 0.0)
        np.testing.assert_allclose(float(terms["total"]), value, rtol=1e-6)
    assert float(F.reward_terms("binary", eps_f, eps_tau, delta, 1.0)["total"]) == 1.0
    # delta is clipped to [0, 12] before it is normalised
    assert float(F.reward_terms("delta", 0, 0, 30.0, 0)["total"]) == 1.0
    assert float(F.reward_terms("delta", 0, 0, -3.0, 0)["total"]) == 0.0


def test_holding_term_adds_to_every_framework_only_when_weighted():
    eps_f, eps_tau, delta = 0.35, 0.012, 6.0
    weighted = F.RewardConfig(holding_weight=0.8)
    for name in F.REWARD_FRAMEWORKS:
        plain = float(F.reward_terms(name, eps_f, eps_tau, delta, 0.0)["total"])
        # the thesis's weight 0 pays nothing for holding
        held = F.reward_terms(name, eps_f, eps_tau, delta, 0.0, holding=1.0)
        assert float(held["total"]) == pytest.approx(plain)
        terms = F.reward_terms(name, eps_f, eps_tau, delta, 0.0, weighted, holding=1.0)
        assert float(terms["total"]) == pytest.approx(plain + 0.8)
        assert float(terms["holding"]) == pytest.approx(0.8)
        dropped = F.reward_terms(name, eps_f, eps_tau, delta, 0.0, weighted, holding=0.0)
        assert float(dropped["total"]) == pytest.approx(plain)
    with pytest.raises(ValueError, match="holding_weight must be >= 0"):
        F.RewardConfig(holding_weight=-1.0)


def test_rpy_round_trip_and_composition():
    """The env composes wrist poses with the physics package's rotation helpers."""
    rpy = jnp.array([0.3, -0.4, 1.2])
    r = rpy_to_mat(rpy)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-6)
    np.testing.assert_allclose(mat_to_rpy(r), rpy, atol=1e-6)
    # fixed-axis x-y-z: a pure yaw turns x into y
    np.testing.assert_allclose(
        rpy_to_mat(jnp.array([0, 0, np.pi / 2])) @ jnp.array([1.0, 0, 0]), [0, 1, 0], atol=1e-6
    )
    roll = rpy_to_mat(jnp.array([0.7, 0.0, 0.0]))
    np.testing.assert_allclose(float(jnp.arccos((jnp.trace(roll) - 1) / 2)), 0.7, atol=1e-5)
    q = jnp.array([np.cos(0.35), np.sin(0.35), 0.0, 0.0])
    np.testing.assert_allclose(quat_to_mat(q), roll, atol=1e-6)
    # pose * Trans * Rot: a translation along the TCP z of the ground-truth pose points to +y
    truth = jnp.array([0.0, 0.15, 0.1, -np.pi / 2, 0.0, 0.0])
    moved = pose_compose(truth, jnp.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(moved[:3], [0.0, 0.17, 0.1], atol=1e-6)
