"""Shared helpers of the env tests."""

import jax.numpy as jnp

from mjxgrasp.env import cases as case_lib


def ground_truth_cuboids(n: int) -> case_lib.GraspCase:
    """n identical mid-range cuboids (6 x 6 x 18 cm, 0.2 kg) at the ground-truth wrist pose."""
    return case_lib.GraspCase(
        object_type=jnp.zeros(n, jnp.int32),
        dims=jnp.tile(jnp.array([0.06, 0.06, 0.18]), (n, 1)),
        mass=jnp.full(n, 0.2),
        inertia_scale=jnp.full(n, 10.0),
        wrist_error=jnp.zeros((n, 6)),
        trans_l2_error=jnp.zeros(n),
        rot_l2_error=jnp.zeros(n),
    )


def tighten_vs_open(step: int) -> jnp.ndarray:
    """Actions of 2 envs at `step`: env 0 tightens its fingers in the first two steps (the
    default reset leaves the grip the contact made: the policy must apply the force, 16 deg of
    command past the contact saturates the finger servos) and then acts 0; env 1 opens its
    fingers every step."""
    actions = jnp.zeros((2, 9)).at[1, 6:].set(-1.0)
    return actions.at[0, 6:].set(1.0) if step < 2 else actions


def read_tensorboard_scalars(folder) -> dict[str, list[tuple[int, float]]]:
    """Every scalar in the TensorBoard event files of `folder`, read back with tensorboardX's
    Event protocol buffer from the TFRecord framing (8-byte length, 4-byte CRC, the record,
    4-byte CRC): {tag: [(step, value), ...]}."""
    import pathlib
    import struct

    from tensorboardX.proto.event_pb2 import Event

    scalars: dict[str, list[tuple[int, float]]] = {}
    for path in sorted(pathlib.Path(folder).glob("events.out.tfevents.*")):
        data = path.read_bytes()
        offset = 0
        while offset < len(data):
            (length,) = struct.unpack("<Q", data[offset : offset + 8])
            record = data[offset + 12 : offset + 12 + length]
            offset += 12 + length + 4
            event = Event.FromString(record)
            for value in event.summary.value:
                scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
    return scalars


def check_blown_up_env_is_contained(reset_to_case, step) -> None:
    """A NaN in env 0's physics state (a traced back-end's core: qpos, qvel, ...): no NaN
    reaches the observation or the reward, env 0 is marked failed and done, env 1 goes on."""
    import dataclasses

    import jax
    import numpy as np

    state = reset_to_case(jax.random.key(0), ground_truth_cuboids(2))
    core = dict(state.data.core)
    core["qpos"] = core["qpos"].at[0, 0:3].set(jnp.nan)
    state = state.replace(data=dataclasses.replace(state.data, core=core))
    state = step(state, jnp.zeros((2, 9)))
    assert np.all(np.isfinite(np.asarray(state.obs)))
    assert np.all(np.isfinite(np.asarray(state.reward)))
    assert np.asarray(state.info["failed"]).tolist() == [True, False]
    assert np.asarray(state.done).tolist() == [True, False]
