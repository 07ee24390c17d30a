"""Back-end independent state, readout and the shared contact aggregation.

Both back-ends turn their raw contacts into per-slot arrays (active flag, force the hand link
applies to the object in the world, position, unit normal from hand into object) with a static
slot -> link map; `aggregate_readout` makes the fixed-shape ContactReadout from them, so the
two back-ends share every formula above the raw contact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.constants import FLEX_RATIO, NUM_LINKS, TCP_IN_SHELL
from mjxgrasp.metrics.cones import tangent_basis
from mjxgrasp.scene.mjcf import QPOS_INDEX
from mjxgrasp.scene.objects import ObjectParams


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ContactReadout:
    """Fixed-shape per-env sensing (leading batch axis B). Links: palm, proximal 1-3, distal 1-3.

    Contact figures aggregate a link's hand-object contact points: force = sum of the forces
    the link applies to the object; position and normal = normal-force-weighted means (the
    normal renormalised; uniform weights if all normal forces are 0). A link without contact
    reads 0 everywhere. Hand frame = the "shell" frame. force_contact = (F.n, F.t1, F.t2) with
    the metrics' tangent basis (ref = e_z if |n_z| < 0.9 else e_x). Contact data describe the
    state at the start of the last substep (as mj_step's own contact data do).
    """

    in_contact: jax.Array  # (B, 7) bool
    num_contacts: jax.Array  # (B, 7) int32, active contact points per link
    pos_world: jax.Array  # (B, 7, 3)
    normal_world: jax.Array  # (B, 7, 3), unit, hand into object
    force_world: jax.Array  # (B, 7, 3), force on the object, N
    pos_hand: jax.Array  # (B, 7, 3)
    normal_hand: jax.Array  # (B, 7, 3)
    force_hand: jax.Array  # (B, 7, 3)
    force_contact: jax.Array  # (B, 7, 3) (normal, t1, t2)
    obj_pos: jax.Array  # (B, 3) world
    obj_quat: jax.Array  # (B, 4) world, (w, x, y, z)
    obj_linvel: jax.Array  # (B, 3) world
    obj_angvel: jax.Array  # (B, 3) world
    joint_pos: jax.Array  # (B, 7): proximal 1-3, distal 1-3 (sum of both flexures), preshape
    flex_pos: jax.Array  # (B, 6): flexure hinges (a, b) of fingers 1-3
    wrist_pose: jax.Array  # (B, 6) TCP x, y, z, roll, pitch, yaw in the world
    hand_pos: jax.Array  # (B, 3) shell origin in the world
    hand_rot: jax.Array  # (B, 3, 3) shell rotation (columns = shell axes in the world)
    obj_ground: jax.Array  # (B,) bool, object touches the ground
    obj_mount: jax.Array  # (B,) bool, object touches the mount (spheres only)
    time: jax.Array  # (B,) s


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PhysState:
    """Opaque per-env state (every leaf has leading axis B, so jnp.where per env works).

    core: the back-end's integration state (mjx: qpos, qvel, qacc_warmstart, time in float32;
    c: MuJoCo's mjSTATE_INTEGRATION rows in float64, carried losslessly as uint32 pairs).
    ctrl: the last 9-dim command; obj: object parameters; readout: sensing after the last step.
    """

    core: Any
    ctrl: jax.Array
    obj: ObjectParams
    readout: ContactReadout


def rpy_to_mat(rpy: jax.Array) -> jax.Array:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF/ROS rpy) for (..., 3) -> (..., 3, 3)."""
    r, p, y = rpy[..., 0], rpy[..., 1], rpy[..., 2]
    cr, sr, cp, sp, cy, sy = jnp.cos(r), jnp.sin(r), jnp.cos(p), jnp.sin(p), jnp.cos(y), jnp.sin(y)
    row0 = jnp.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1)
    row1 = jnp.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1)
    row2 = jnp.stack([-sp, cp * sr, cp * cr], -1)
    return jnp.stack([row0, row1, row2], -2)


def mat_to_rpy(m: jax.Array) -> jax.Array:
    """Inverse of rpy_to_mat away from pitch = +-pi/2."""
    roll = jnp.arctan2(m[..., 2, 1], m[..., 2, 2])
    pitch = jnp.arcsin(jnp.clip(-m[..., 2, 0], -1.0, 1.0))
    yaw = jnp.arctan2(m[..., 1, 0], m[..., 0, 0])
    return jnp.stack([roll, pitch, yaw], -1)


def quat_to_mat(q: jax.Array) -> jax.Array:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def pose_compose(pose: jax.Array, delta: jax.Array) -> jax.Array:
    """pose * Trans(delta[:3]) * Rot(delta[3:]) for (x, y, z, roll, pitch, yaw) poses."""
    rot = rpy_to_mat(pose[..., 3:])
    pos = pose[..., :3] + jnp.einsum("...ij,...j->...i", rot, delta[..., :3])
    return jnp.concatenate([pos, mat_to_rpy(rot @ rpy_to_mat(delta[..., 3:]))], -1)


def full_ctrl(ctrl: jax.Array) -> jax.Array:
    """9-dim command -> 17 actuator targets: flexures at 20 % of the proximal command, preshape 0."""
    prox = ctrl[..., 6:9]
    flex = jnp.repeat(prox * FLEX_RATIO, 2, axis=-1)  # a1 b1 a2 b2 a3 b3
    zero = jnp.zeros(ctrl.shape[:-1] + (2,), ctrl.dtype)
    return jnp.concatenate([ctrl[..., :6], prox, flex, zero], -1)


def aggregate_readout(
    slot_link: np.ndarray,
    active: jax.Array,
    force: jax.Array,
    pos: jax.Array,
    normal: jax.Array,
    qpos: jax.Array,
    qvel: jax.Array,
    obj_ground: jax.Array,
    obj_mount: jax.Array,
    time: jax.Array,
) -> ContactReadout:
    """Per-env readout from raw slots (S,) / (S, 3) and the joint state (unbatched; vmap it).

    slot_link: static (S,) link index of each slot. qpos layout: object free joint (7), wrist
    (x, y, z, yaw, pitch, roll), proximal/flex a/flex b per finger with preshape before fingers
    1 and 2 (see Physics.qpos_index).
    """
    onehot = jnp.asarray(np.eye(NUM_LINKS, dtype=np.float32)[slot_link])  # (S, 7)
    act = active.astype(force.dtype)
    fn = jnp.maximum(jnp.sum(force * normal, -1), 0.0) * act
    count = act @ onehot
    wsum = fn @ onehot
    # uniform weights for a link whose active points carry no normal force
    w = jnp.where((wsum @ onehot.T) > 0, fn, act)
    wl = w @ onehot
    safe = jnp.where(wl > 0, wl, 1.0)[:, None]
    pos_w = (onehot * w[:, None]).T @ pos / safe
    nsum = (onehot * w[:, None]).T @ normal
    nrm = jnp.linalg.norm(nsum, axis=-1, keepdims=True)
    normal_w = jnp.where(nrm > 1e-9, nsum / jnp.maximum(nrm, 1e-9), 0.0)
    force_w = (onehot * act[:, None]).T @ force
    has = count > 0
    pos_w = jnp.where(has[:, None], pos_w, 0.0)

    wrist = jnp.stack([qpos[7], qpos[8], qpos[9], qpos[12], qpos[11], qpos[10]])
    rot = rpy_to_mat(wrist[3:])
    hand_pos = wrist[:3] - rot @ jnp.asarray(TCP_IN_SHELL, rot.dtype)
    pos_h = jnp.where(has[:, None], (pos_w - hand_pos) @ rot, 0.0)
    normal_h = normal_w @ rot
    force_h = force_w @ rot
    t1, t2 = tangent_basis(normal_w)
    force_c = jnp.stack(
        [jnp.sum(force_w * normal_w, -1), jnp.sum(force_w * t1, -1), jnp.sum(force_w * t2, -1)], -1
    )
    force_c = jnp.where(has[:, None], force_c, 0.0)
    q = QPOS_INDEX
    joint = jnp.stack(
        [
            qpos[q["proximal_1"]],
            qpos[q["proximal_2"]],
            qpos[q["proximal_3"]],
            qpos[q["flex_a_1"]] + qpos[q["flex_b_1"]],
            qpos[q["flex_a_2"]] + qpos[q["flex_b_2"]],
            qpos[q["flex_a_3"]] + qpos[q["flex_b_3"]],
            qpos[q["preshape_1"]],
        ]
    )
    flex = jnp.stack([qpos[q[f"flex_{ab}_{i}"]] for i in (1, 2, 3) for ab in ("a", "b")])
    return ContactReadout(
        in_contact=has,
        num_contacts=count.astype(jnp.int32),
        pos_world=pos_w,
        normal_world=normal_w,
        force_world=force_w,
        pos_hand=pos_h,
        normal_hand=normal_h,
        force_hand=force_h,
        force_contact=force_c,
        obj_pos=qpos[0:3],
        obj_quat=qpos[3:7],
        obj_linvel=qvel[0:3],
        obj_angvel=quat_to_mat(qpos[3:7]) @ qvel[3:6],  # free-joint angvel is body-local
        joint_pos=joint,
        flex_pos=flex,
        wrist_pose=wrist,
        hand_pos=hand_pos,
        hand_rot=rot,
        obj_ground=obj_ground,
        obj_mount=obj_mount,
        time=time,
    )
