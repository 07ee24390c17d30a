"""The grasp script: the env's one "close until contact" routine, and its scripted lift and hold.

`close_until_contact` is the env's initialisation (thesis 4.2.1): the open hand drives in from
the retreat waypoint to the (erroneous) wrist pose, waits, closes the fingers until each touches
the object or reaches its limit, and settles. Two close rules (`CLOSE_RULES`):

- "measured" (the default, the public code's `HandCommand::callbackCloseUntilContact`): every
  close chunk commands each finger to its *measured* angle plus an increment, the increment 0
  once the finger has touched or its command reached the limit; the close stops when every finger
  has touched, or all touch at once, or every finger has touched or reached its limit. The
  commands then stay where they were (no squeeze), so the grip is what the contact left.
- "squeeze" (the project's variant): each finger's command advances by the increment until it
  touches, then the touching fingers' commands get `contact_squeeze` more, a firm grip.

`scripted_grasp` runs it and then what the env's zero action does: the scripted lift and the
hold. The physics tests and benchmarks run the same routine with an `EnvConfig`'s settings, so
they test and time what the env runs. Pure JAX on the Physics interface: one jitted function runs it on
every back-end.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from mjxgrasp.constants import GT_OFFSET, GT_ORIENTATION
from mjxgrasp.env.config import CLOSE_RULES
from mjxgrasp.physics import Physics, PhysState
from mjxgrasp.physics.types import ContactReadout
from mjxgrasp.scene.objects import ObjectParams

if TYPE_CHECKING:
    from mjxgrasp.env.config import EnvConfig


def check_close_rule(rule: str) -> None:
    """ValueError naming the valid close rules unless `rule` is one."""
    if rule not in CLOSE_RULES:
        raise ValueError(f"unknown close_rule {rule!r}; valid: {', '.join(CLOSE_RULES)}")


def ground_truth_pose(obj_pos: jax.Array) -> jax.Array:
    """Ground-truth TCP pose (..., 6) of objects centred at `obj_pos` (..., 3): 5 cm in front
    of the centre, palm facing +y (constants.GT_OFFSET, GT_ORIENTATION)."""
    rpy = jnp.broadcast_to(jnp.asarray(GT_ORIENTATION, jnp.float32), obj_pos.shape[:-1] + (3,))
    return jnp.concatenate([obj_pos + jnp.asarray(GT_OFFSET, jnp.float32), rpy], -1)


def finger_touching(readout: ContactReadout) -> jax.Array:
    """(B, 3) whether finger i's proximal or distal link touches the object."""
    return readout.in_contact[:, 1:4] | readout.in_contact[:, 4:7]


def retreat_pose(target: jax.Array, retreat_position) -> jax.Array:
    """The open hand's start: at the retreat waypoint (world), already at the target's rpy."""
    position = jnp.broadcast_to(jnp.asarray(retreat_position), target[..., :3].shape)
    return jnp.concatenate([position, target[..., 3:]], -1)


def step_chunk_substeps(config: EnvConfig, dt: float) -> int:
    """Physics steps per chunk of a policy step (a step is `config.chunks_per_step` chunks, the
    reward's sample points) on a timestep `dt`."""
    return max(1, round(1.0 / config.control_hz / config.chunks_per_step / dt))


@dataclasses.dataclass(frozen=True)
class GraspScript:
    """The initialisation's schedule in control chunks of `substeps` physics steps each."""

    approach: int  # chunks from the retreat to the target, linear in position
    hold: int  # at the target, fingers open
    close: int  # close until contact
    settle: int  # after the close
    substeps: int
    close_increment: float  # rad per chunk of a closing finger's target
    finger_limit: float
    squeeze: float  # added once to a touching finger's target when the close ends
    retreat_position: tuple[float, float, float]
    rule: str = "measured"  # CLOSE_RULES

    @classmethod
    def from_env_config(cls, config: EnvConfig, dt: float) -> GraspScript:
        """The schedule of `config`'s initialisation stage on a physics timestep `dt`."""
        substeps = max(1, round(config.close_chunk_time / dt))
        chunk_time = substeps * dt
        approach, hold, close, settle = (
            max(1, round(t / chunk_time))
            for t in (
                config.approach_time,
                config.approach_settle_time,
                config.close_max_time,
                config.settle_time,
            )
        )
        return cls(
            approach=approach,
            hold=hold,
            close=close,
            settle=settle,
            substeps=substeps,
            close_increment=config.close_speed * substeps * dt,
            finger_limit=config.finger_limit,
            squeeze=config.contact_squeeze,
            retreat_position=tuple(config.retreat_position),
            rule=config.close_rule,
        )

    @property
    def total(self) -> int:
        return self.approach + self.hold + self.close + self.settle


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ApproachVariation:
    """How a retried reset drives in, without touching the case: the path's bow and its pace.

    The hand still starts at the retreat waypoint and ends at the same wrist pose; in between
    its position is offset by `sin(pi f) * bow` (f the fraction of the way done), and it covers
    the way in `pace` of the approach time, then waits at the target for the rest.
    """

    bow: jax.Array  # (B, 3) world offset at the path's midpoint, m
    pace: jax.Array  # (B,) approach duration as a fraction of the schedule's, in (0, 1]

    @classmethod
    def none(cls, batch: int) -> ApproachVariation:
        """The straight, full-time approach (what a first try runs)."""
        return cls(bow=jnp.zeros((batch, 3)), pace=jnp.ones((batch,)))

    @classmethod
    def draw(cls, key: jax.Array, batch: int, max_bow: float, min_pace: float):
        """Uniform bows in [-max_bow, max_bow]^3 and paces in [min_pace, 1]."""
        key_bow, key_pace = jax.random.split(key)
        bow = jax.random.uniform(key_bow, (batch, 3), minval=-max_bow, maxval=max_bow)
        pace = jax.random.uniform(key_pace, (batch,), minval=min_pace, maxval=1.0)
        return cls(bow=bow, pace=pace)

    def where(self, varied: jax.Array) -> ApproachVariation:
        """This variation where `varied` (broadcast over the batch), the straight one elsewhere."""
        return ApproachVariation(
            bow=jnp.where(varied, self.bow, 0.0), pace=jnp.where(varied, self.pace, 1.0)
        )


def approach_pose(
    retreat: jax.Array,
    target: jax.Array,
    time_fraction: jax.Array,
    variation: ApproachVariation | None = None,
) -> jax.Array:
    """The wrist command (B, 6) at `time_fraction` of the approach time (1 and after: `target`):
    linear from `retreat` to `target`, or along `variation`'s bowed path at its pace."""
    if variation is None:
        return retreat + jnp.minimum(time_fraction, 1.0) * (target - retreat)
    fraction = jnp.minimum(time_fraction / variation.pace, 1.0)[:, None]
    pose = retreat + fraction * (target - retreat)
    bend = jnp.where(fraction < 1.0, jnp.sin(jnp.pi * fraction) * variation.bow, 0.0)
    return pose.at[:, :3].add(bend)


def close_until_contact(
    physics: Physics,
    obj: ObjectParams,
    target: jax.Array,
    script: GraspScript,
    close: bool = True,
    variation: ApproachVariation | None = None,
    with_info: bool = False,
):
    """The env's initialisation from the retreat to the wrist pose `target` (B, 6); with
    `close=False` the fingers stay open; `variation` bends and speeds the approach (a retried
    reset's). One `lax.scan` over the chunks with a phase schedule, so the physics step appears
    once in the program (MJX compiles each call site separately). Returns the physics state, and
    with `with_info` also {"close_chunks": (B,) chunks the close ran before it stopped (the
    schedule's `close` where it timed out), "touched": (B, 3) fingers that touched in it,
    "angles" and "commands": (chunks, B, 3) each chunk's measured proximal angles at its start
    and the finger command it ran}."""
    retreat = retreat_pose(target, script.retreat_position)
    data = physics.init(obj, retreat)
    close_start = script.approach + script.hold
    settle_start = close_start + script.close
    b = physics.batch_size
    check_close_rule(script.rule)

    def squeezed(readout, fingers, closing, in_close):
        """The squeeze rule's chunk: advance the command until touch or limit."""
        touching = finger_touching(readout)
        closing = closing & ~(in_close & (touching | (fingers >= script.finger_limit)))
        advance = in_close & closing
        fingers = jnp.where(
            advance, jnp.minimum(fingers + script.close_increment, script.finger_limit), fingers
        )
        return fingers, closing, jnp.any(advance, -1)

    def measured(readout, fingers, memory, in_close):
        """The measured rule's chunk (hand_command.cpp callbackCloseUntilContact): the stop test
        on the memory of earlier chunks, then measured angle + increment for every finger."""
        touched, touched_or_limit, stopped = memory
        touching = finger_touching(readout)
        stop = jnp.all(touched, -1) | jnp.all(touching, -1) | jnp.all(touched_or_limit, -1)
        stopped = stopped | (in_close & stop)
        active = (in_close & ~stopped)[:, None]
        fresh = ~touching & ~touched
        at_limit = fresh & (fingers >= script.finger_limit)
        increment = jnp.where(fresh & ~at_limit, script.close_increment, 0.0)
        target = jnp.clip(readout.joint_pos[:, :3] + increment, 0.0, script.finger_limit)
        fingers = jnp.where(active, target, fingers)
        touched = touched | (active & touching)
        touched_or_limit = touched_or_limit | (active & (touching | at_limit))
        return fingers, (touched, touched_or_limit, stopped), active[:, 0]

    def chunk(carry, k):
        data, fingers, memory, chunks, touched = carry
        pose = approach_pose(retreat, target, (k + 1.0) / script.approach, variation)
        readout = physics.sense(data)
        touching = finger_touching(readout)
        in_close = close & (k >= close_start) & (k < settle_start)
        rule = measured if script.rule == "measured" else squeezed
        fingers, memory, running = rule(readout, fingers, memory, in_close)
        chunks = chunks + running
        touched = touched | (in_close & touching)
        squeeze = close & (k == settle_start) & touching
        fingers = jnp.where(
            squeeze, jnp.minimum(fingers + script.squeeze, script.finger_limit), fingers
        )
        data = physics.step(data, jnp.concatenate([pose, fingers], -1), script.substeps)
        trace = (readout.joint_pos[:, :3], fingers) if with_info else None
        return (data, fingers, memory, chunks, touched), trace

    no = jnp.zeros((b, 3), bool)
    memory = (no, no, jnp.zeros((b,), bool)) if script.rule == "measured" else ~no
    carry = (data, jnp.zeros((b, 3)), memory, jnp.zeros((b,), jnp.int32), no)
    (data, _, _, chunks, touched), trace = jax.lax.scan(
        chunk, carry, jnp.arange(script.total, dtype=jnp.float32)
    )
    if with_info:
        angles, commands = trace
        info = {"close_chunks": chunks, "touched": touched, "angles": angles}
        return data, {**info, "commands": commands}
    return data


def scripted_grasp(
    physics: Physics,
    obj: ObjectParams,
    target: jax.Array,
    config: EnvConfig | None = None,
    close: bool = True,
) -> tuple[PhysState, dict[str, jax.Array]]:
    """`close_until_contact`, then the env's scripted lift and hold under a constant finger
    command (the zero action's episode, without the metrics); jit it with `physics` static.

    Returns the final state and a trace per lift/hold chunk (obj_z, obj_ground, obj_mount,
    fingers, normal_force; (B, chunks) each), plus z0 (the object's height after the grasp)
    and "held": the env's success test at the end (off ground and mount, raised more than
    `config.lift_success_height`).
    """
    if config is None:
        from mjxgrasp.env.config import EnvConfig

        config = EnvConfig()
    dt = physics.dt
    script = GraspScript.from_env_config(config, dt)
    step_substeps = step_chunk_substeps(config, dt)
    data = close_until_contact(physics, obj, target, script, close)
    z0 = physics.sense(data).obj_pos[:, 2]
    command = data.ctrl
    lift_per_step = config.lift_height / config.lift_steps
    n = config.chunks_per_step
    steps = config.lift_steps + config.hold_steps

    def chunk(data, index):
        step, k = index // n, index % n
        raised = jnp.minimum(step + (k + 1.0) / n, config.lift_steps) * lift_per_step
        data = physics.step(data, command.at[:, 2].add(raised), step_substeps)
        r = physics.sense(data)
        out = {
            "obj_z": r.obj_pos[:, 2],
            "obj_ground": r.obj_ground,
            "obj_mount": r.obj_mount,
            "fingers": r.joint_pos[:, :3],
            "normal_force": jnp.sum(r.force_contact[..., 0], -1),
        }
        return data, out

    data, trace = jax.lax.scan(chunk, data, jnp.arange(steps * n))
    r = physics.sense(data)
    held = ~r.obj_ground & ~r.obj_mount & (r.obj_pos[:, 2] - z0 > config.lift_success_height)
    trace = {k: jnp.swapaxes(v, 0, 1) for k, v in trace.items()}
    trace["held"] = held
    trace["z0"] = z0
    return data, trace


def object_ground_truth(physics: Physics, obj: ObjectParams) -> jax.Array:
    """Ground-truth TCP poses (B, 6) of objects at their spawn position."""
    return ground_truth_pose(physics.spawn_position(obj))
