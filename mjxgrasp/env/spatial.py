"""Small rigid-body helpers in JAX: roll-pitch-yaw rotations and pose composition.

Convention (ROS/URDF): rpy = (roll, pitch, yaw) means R = Rz(yaw) @ Ry(pitch) @ Rx(roll), i.e. fixed-axis
x-y-z. A pose is (position (3,), rotation matrix (3, 3)).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def rot_x(angle: jax.Array) -> jax.Array:
    """Rotation matrix about x."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack(
        [jnp.stack([one, zero, zero]), jnp.stack([zero, c, -s]), jnp.stack([zero, s, c])]
    )


def rot_y(angle: jax.Array) -> jax.Array:
    """Rotation matrix about y."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack(
        [jnp.stack([c, zero, s]), jnp.stack([zero, one, zero]), jnp.stack([-s, zero, c])]
    )


def rot_z(angle: jax.Array) -> jax.Array:
    """Rotation matrix about z."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    one, zero = jnp.ones_like(c), jnp.zeros_like(c)
    return jnp.stack(
        [jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]), jnp.stack([zero, zero, one])]
    )


def rpy_to_matrix(rpy: jax.Array) -> jax.Array:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    rpy = jnp.asarray(rpy)
    return rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0])


def matrix_to_rpy(rotation: jax.Array) -> jax.Array:
    """Inverse of rpy_to_matrix (pitch in [-pi/2, pi/2]); finite at the gimbal lock."""
    r = jnp.asarray(rotation)
    pitch = jnp.arcsin(jnp.clip(-r[2, 0], -1.0, 1.0))
    roll = jnp.arctan2(r[2, 1], r[2, 2])
    yaw = jnp.arctan2(r[1, 0], r[0, 0])
    return jnp.stack([roll, pitch, yaw])


def rotation_angle(rotation: jax.Array) -> jax.Array:
    """Angle (rad) of a rotation matrix, in [0, pi]."""
    cos = 0.5 * (jnp.trace(rotation) - 1.0)
    return jnp.arccos(jnp.clip(cos, -1.0, 1.0))


def quat_to_matrix(quat: jax.Array) -> jax.Array:
    """Rotation matrix of a unit quaternion (w, x, y, z), MuJoCo's order."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]),
        ]
    )


def compose(position_a, rotation_a, position_b, rotation_b):
    """Pose a * pose b: b expressed in a's frame, returned in a's parent frame."""
    return position_a + rotation_a @ position_b, rotation_a @ rotation_b
