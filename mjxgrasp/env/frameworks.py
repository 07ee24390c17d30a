"""Contact frameworks (what the policy observes) and reward frameworks (what it is paid), SPEC 3-4.

Both are pure functions of named arrays, so they are tested directly against their formulas.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.constants import NUM_JOINT_INPUTS, NUM_LINKS

CONTACT_FRAMEWORKS: tuple[str, ...] = ("full", "normal", "binary", "none")
REWARD_FRAMEWORKS: tuple[str, ...] = ("epsdelta", "delta", "eps", "binary")
FORCE_INPUTS = {"full": 3, "normal": 1, "binary": 1, "none": 0}


def observation_size(contact_framework: str) -> int:
    """70 (full), 56 (normal, binary) or 7 (none)."""
    check_contact_framework(contact_framework)
    if contact_framework == "none":
        return NUM_JOINT_INPUTS
    return NUM_JOINT_INPUTS + NUM_LINKS * (6 + FORCE_INPUTS[contact_framework])


def check_contact_framework(name: str) -> None:
    if name not in CONTACT_FRAMEWORKS:
        raise ValueError(f"unknown contact framework {name!r}; valid: {list(CONTACT_FRAMEWORKS)}")


def check_reward_framework(name: str) -> None:
    if name not in REWARD_FRAMEWORKS:
        raise ValueError(f"unknown reward framework {name!r}; valid: {list(REWARD_FRAMEWORKS)}")


@dataclasses.dataclass(frozen=True)
class ObservationBounds:
    """Fixed scaling bounds of the public code (SPEC section 3); every input maps to [0, 1]."""

    proximal: tuple[float, float] = (-0.01, 3.0)
    distal: tuple[float, float] = (-0.01, 0.6)
    preshape: tuple[float, float] = (0.0, math.pi / 2)
    finger_position_low: tuple[float, float, float] = (-0.2, -0.3, 0.05)
    finger_position_high: tuple[float, float, float] = (0.2, 0.3, 0.3)
    palm_position_low: tuple[float, float, float] = (-0.095, -0.072, 0.04)
    palm_position_high: tuple[float, float, float] = (0.095, 0.072, 0.1)
    normal_low: tuple[float, float, float] = (-1.0, -1.0, -1.0)
    normal_high: tuple[float, float, float] = (1.0, 1.0, 1.0)
    palm_normal_low: tuple[float, float, float] = (-1.0, -1.0, 0.0)
    force: tuple[float, float] = (-20.0, 20.0)

    def arrays(self) -> dict[str, np.ndarray]:
        """Per-input (low, high) arrays, built once with numpy so they are constants under jit."""
        joints_low = np.array([self.proximal[0]] * 3 + [self.distal[0]] * 3 + [self.preshape[0]])
        joints_high = np.array([self.proximal[1]] * 3 + [self.distal[1]] * 3 + [self.preshape[1]])
        position_low = np.array([self.palm_position_low] + [self.finger_position_low] * 6)
        position_high = np.array([self.palm_position_high] + [self.finger_position_high] * 6)
        normal_low = np.array([self.palm_normal_low] + [self.normal_low] * 6)
        normal_high = np.array([self.normal_high] * 7)
        return {
            "joints": (joints_low, joints_high),
            "position": (position_low, position_high),
            "normal": (normal_low, normal_high),
            "force": (np.full((7, 3), self.force[0]), np.full((7, 3), self.force[1])),
        }


def _scale(value, low, high):
    return jnp.clip((value - low) / (high - low), 0.0, 1.0)


def make_observation(
    contact_framework: str,
    joints: jax.Array,
    in_contact: jax.Array,
    position_hand: jax.Array,
    normal_hand: jax.Array,
    force_contact: jax.Array,
    bounds: ObservationBounds = ObservationBounds(),
) -> jax.Array:
    """The policy input of one env, scaled to [0, 1].

    joints (7,): proximal 1-3, distal 1-3 (flexure angle), preshape. Per link (7 links: palm, proximal 1-3,
    distal 1-3): in_contact (7,) bool, position_hand and normal_hand (7, 3) in the hand frame,
    force_contact (7, 3) in the contact frame (normal, t1, t2). Layout: joints, then per link normal (3),
    position (3), force (3 full | 1 normal | 1 binary | 0 none). A link without contact reads 0.
    """
    check_contact_framework(contact_framework)
    b = bounds.arrays()
    scaled_joints = _scale(joints, *b["joints"])
    if contact_framework == "none":
        return scaled_joints
    contact = in_contact.astype(joints.dtype)[:, None]
    normal = _scale(normal_hand, *b["normal"]) * contact
    position = _scale(position_hand, *b["position"]) * contact
    force = _scale(force_contact, *b["force"]) * contact
    if contact_framework == "full":
        force_inputs = force
    elif contact_framework == "normal":
        force_inputs = force[:, :1]
    else:
        force_inputs = contact
    per_link = jnp.concatenate([normal, position, force_inputs], axis=1)
    return jnp.concatenate([scaled_joints, per_link.reshape(-1)])


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Normalisation and weights of the public code (SPEC section 4); all configurable."""

    eps_force_scale: float = 0.7
    eps_torque_scale: float = 0.03
    delta_clip: float = 12.0
    eps_torque_weight: float = 5.0  # alpha_1: eps = combine(eps_f, eps_tau, 5)
    delta_weight: float = 0.5  # alpha_2: epsdelta = combine(eps, delta, 0.5)
    # not the thesis's (0 = off): paid per lift or hold step while the object is off the ground,
    # on top of any framework's total, so that a grasp is paid for holding, not only for its metrics
    holding_weight: float = 0.0

    def __post_init__(self) -> None:
        if self.holding_weight < 0:
            raise ValueError(f"holding_weight must be >= 0, got {self.holding_weight}")


def combine(a: jax.Array, b: jax.Array, weight: float) -> jax.Array:
    """(a + w b) / (1 + w): the public code's weighted mean of two normalised metrics."""
    return (a + weight * b) / (1.0 + weight)


def reward_terms(
    reward_framework: str,
    eps_force: jax.Array,
    eps_torque: jax.Array,
    delta: jax.Array,
    success_at_end: jax.Array,
    config: RewardConfig = RewardConfig(),
    holding: jax.Array | float = 0.0,
) -> dict[str, jax.Array]:
    """Named reward terms, the total for `reward_framework`, and `framework_<name>` for all four.

    delta is delta_task during refine and delta_cur after (the caller picks). success_at_end is 1 on the
    last step of an episode that ended with sustained holding, else 0 (used by `binary` only). holding
    is 1 on a lift or hold step that ends with the object off the ground, else 0; it adds
    `holding_weight * holding` to every framework's total (nothing at the thesis's weight 0).
    """
    check_reward_framework(reward_framework)
    eps_f = jnp.asarray(eps_force) / config.eps_force_scale
    eps_tau = eps_torque / config.eps_torque_scale
    eps = combine(eps_f, eps_tau, config.eps_torque_weight)
    delta_n = jnp.clip(delta, 0.0, config.delta_clip) / config.delta_clip
    holding_term = config.holding_weight * jnp.asarray(holding, eps.dtype)
    totals = {
        "epsdelta": combine(eps, delta_n, config.delta_weight),
        "delta": delta_n,
        "eps": eps,
        "binary": jnp.broadcast_to(jnp.asarray(success_at_end, eps.dtype), eps.shape),
    }
    totals = {name: value + holding_term for name, value in totals.items()}
    terms = {
        "eps_force_normalised": eps_f,
        "eps_torque_normalised": eps_tau,
        "eps_combined": eps,
        "delta_normalised": delta_n,
        "holding": jnp.broadcast_to(holding_term, eps.shape),
        "total": totals[reward_framework],
    }
    # what every framework would pay for this step, so runs can compare them in their logs
    terms.update({f"framework_{name}": value for name, value in totals.items()})
    return terms
