"""Scripted grasp: drive in from a retreat, close until contact, tighten, lift, hold.

Pure JAX on top of the Physics interface, so one jitted function runs it on either back-end;
the env's initialisation and the eval baselines reuse the pieces (`retreat_pose`,
`close_until_contact_targets`, `scripted_grasp`).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.physics.base import Physics
from mjxgrasp.physics.types import ContactReadout, PhysState, pose_compose
from mjxgrasp.scene.objects import OBJECT_Y, ObjectParams

GT_ORIENTATION = np.array([-np.pi / 2, 0.0, 0.0])  # rpy of the ground-truth wrist pose
GT_OFFSET = np.array([0.0, -0.05, 0.0])  # TCP = object centre + offset (world)


def ground_truth_pose(obj_pos: jax.Array) -> jax.Array:
    """Ground-truth TCP pose (B, 6): 5 cm in front of the object centre, palm facing +y."""
    b = obj_pos.shape[:-1]
    rpy = jnp.broadcast_to(jnp.asarray(GT_ORIENTATION, jnp.float32), b + (3,))
    return jnp.concatenate([obj_pos + jnp.asarray(GT_OFFSET, jnp.float32), rpy], -1)


def apply_wrist_error(truth: jax.Array, error: jax.Array) -> jax.Array:
    """pose = truth * Trans(e[:3]) * Rot(e[3:]) (error in the TCP frame, SPEC 2)."""
    return pose_compose(truth, error)


def retreat_pose(goal: jax.Array, distance: float = 0.12) -> jax.Array:
    """The goal pose moved back by `distance` along its approach axis (TCP z), where the hand
    is clear of every object; the public code drove in from a waypoint 12-15 cm back."""
    return pose_compose(goal, jnp.broadcast_to(jnp.array([0, 0, -distance, 0, 0, 0.0]), goal.shape))


@dataclass(frozen=True)
class GraspScript:
    """Timing of the scripted grasp (seconds) and finger rates (rad/s, rad)."""

    control_dt: float = 0.02
    approach: float = 1.0
    settle: float = 0.3
    close: float = 1.5
    close_rate: float = 2.0
    finger_limit: float = 3.0
    tighten: float = 0.3
    tighten_delta: float = 0.3
    lift: float = 2.0
    lift_height: float = 0.15
    hold: float = 2.0

    def steps(self, seconds: float) -> int:
        return int(round(seconds / self.control_dt))


def finger_touching(ro: ContactReadout) -> jax.Array:
    """(B, 3) whether finger i's proximal or distal link touches the object."""
    return ro.in_contact[:, 1:4] | ro.in_contact[:, 4:7]


def close_until_contact_targets(
    ro: ContactReadout, target: jax.Array, done: jax.Array, step: float, limit: float
) -> tuple[jax.Array, jax.Array]:
    """One control step of "close until contact": fingers not yet touching advance by `step`;
    a finger stops (for good) once it touches or reaches `limit`. Returns (target, done)."""
    done = done | finger_touching(ro) | (target >= limit)
    return jnp.where(done, target, jnp.minimum(target + step, limit)), done


def scripted_grasp(
    physics: Physics,
    obj: ObjectParams,
    goal: jax.Array,
    close: bool = True,
    script: GraspScript = GraspScript(),
    obj_pos: jax.Array | None = None,
) -> tuple[PhysState, dict[str, jax.Array]]:
    """Run the whole script from the retreat of `goal` (B, 6); jit it with `physics` static.

    Returns the final state and a per-control-step trace (obj_z, obj_ground, obj_mount, ...),
    plus "held": off ground and mount and raised by more than half the lift at the end.
    """
    b = physics.batch_size
    nsub = int(round(script.control_dt / physics.dt))
    if abs(nsub * physics.dt - script.control_dt) > 1e-9:
        raise ValueError(
            f"control_dt {script.control_dt} must be a multiple of the timestep {physics.dt}"
        )
    start = retreat_pose(goal)
    state = physics.init(obj, start, obj_pos=obj_pos)
    z0 = physics.sense(state).obj_pos[:, 2]
    n_app, n_set = script.steps(script.approach), script.steps(script.settle)
    n_close, n_tight = script.steps(script.close), script.steps(script.tighten)
    n_lift, n_hold = script.steps(script.lift), script.steps(script.hold)
    t_close = n_app + n_set
    t_tight = t_close + n_close
    t_lift = t_tight + n_tight
    total = t_lift + n_lift + n_hold
    dq = script.close_rate * script.control_dt

    def body(carry, k):
        st, finger, done, base = carry
        ro = physics.sense(st)
        a = jnp.clip((k + 1) / n_app, 0.0, 1.0)
        wrist = start + a * (goal - start)
        closing = close & (k >= t_close) & (k < t_tight)
        f_new, d_new = close_until_contact_targets(ro, finger, done, dq, script.finger_limit)
        finger = jnp.where(closing, f_new, finger)
        done = jnp.where(closing, d_new, done)
        # tighten: one increment at the start of the phase, from the closing targets
        base = jnp.where(k == t_tight, finger, base)
        tight = close & (k >= t_tight)
        fcmd = jnp.where(
            tight, jnp.minimum(base + script.tighten_delta, script.finger_limit), finger
        )
        lift = jnp.clip((k - t_lift + 1) / n_lift, 0.0, 1.0) * script.lift_height
        wrist = wrist.at[:, 2].add(jnp.where(k >= t_lift, lift, 0.0))
        ctrl = jnp.concatenate([wrist, fcmd], -1)
        st = physics.step(st, ctrl, nsub)
        r = physics.sense(st)
        out = {
            "obj_z": r.obj_pos[:, 2],
            "obj_ground": r.obj_ground,
            "obj_mount": r.obj_mount,
            "fingers": r.joint_pos[:, :3],
            "normal_force": jnp.sum(r.force_contact[..., 0], -1),
        }
        return (st, finger, done, base), out

    zeros = jnp.zeros((b, 3))
    carry = (state, zeros, jnp.zeros((b, 3), bool), zeros)
    (state, _, _, _), trace = jax.lax.scan(body, carry, jnp.arange(total))
    ro = physics.sense(state)
    held = ~ro.obj_ground & ~ro.obj_mount & (ro.obj_pos[:, 2] - z0 > 0.5 * script.lift_height)
    trace = {k: jnp.swapaxes(v, 0, 1) for k, v in trace.items()}
    trace["held"] = held
    trace["z0"] = z0
    return state, trace


def object_ground_truth(physics: Physics, obj: ObjectParams) -> jax.Array:
    """Ground-truth pose for objects at their spawn position."""
    p = physics.spawn_position(obj)
    return ground_truth_pose(p.at[:, 1].set(OBJECT_Y))
