"""A small pure-JAX continuous-control task with the brax-style interface, for learner tests.

Point-mass reaching: a point in the plane moves by ``max_step * action`` per step (action in
[-1, 1]^2) towards a random goal; reward = -distance to the goal after the move; the episode
ends after ``horizon`` steps (terminal). ``success`` (metrics) is 1 when the final distance is
below ``success_radius``. With ``blowup_radius`` set, leaving that radius makes the state
"explode" like unstable physics: observation and reward become NaN and ``info['failed']`` is set.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass
class ToyState:
    """brax-style state: obs, reward, done, metrics, info; plus the hidden position and goal."""

    pos: jax.Array
    goal: jax.Array
    t: jax.Array
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict
    info: dict


class PointMassReach:
    """2-D point mass reaching a random goal in [-1, 1]^2 (obs: position, goal)."""

    observation_size = 4
    action_size = 2

    def __init__(
        self,
        horizon: int = 20,
        max_step: float = 0.2,
        success_radius: float = 0.1,
        blowup_radius: float | None = None,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.horizon = int(horizon)
        self.max_step = float(max_step)
        self.success_radius = float(success_radius)
        self.blowup_radius = blowup_radius

    def _obs(self, pos: jax.Array, goal: jax.Array) -> jax.Array:
        return jnp.concatenate([pos, goal])

    def reset(self, key: jax.Array) -> ToyState:
        key_pos, key_goal = jax.random.split(key)
        pos = jax.random.uniform(key_pos, (2,), minval=-1.0, maxval=1.0)
        goal = jax.random.uniform(key_goal, (2,), minval=-1.0, maxval=1.0)
        zero = jnp.zeros(())
        return ToyState(
            pos=pos,
            goal=goal,
            t=jnp.zeros((), jnp.int32),
            obs=self._obs(pos, goal),
            reward=zero,
            done=zero,
            metrics={"success": zero, "distance": jnp.linalg.norm(pos - goal)},
            info={"failed": jnp.zeros((), bool)},
        )

    def step(self, state: ToyState, action: jax.Array) -> ToyState:
        pos = state.pos + self.max_step * jnp.clip(action, -1.0, 1.0)
        dist = jnp.linalg.norm(pos - state.goal)
        reward = -dist
        obs = self._obs(pos, state.goal)
        failed = jnp.zeros((), bool)
        if self.blowup_radius is not None:
            failed = jnp.linalg.norm(pos) > self.blowup_radius
            obs = jnp.where(failed, jnp.nan, obs)
            reward = jnp.where(failed, jnp.nan, reward)
        t = state.t + 1
        done = (t >= self.horizon).astype(jnp.float32)
        success = (done > 0) & (dist < self.success_radius)
        return ToyState(
            pos=pos,
            goal=state.goal,
            t=t,
            obs=obs,
            reward=reward,
            done=done,
            metrics={"success": success.astype(jnp.float32), "distance": dist},
            info={"failed": failed},
        )
