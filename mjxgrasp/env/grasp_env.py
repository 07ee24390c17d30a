"""GraspRefineEnv: the grasp-refinement episode of thesis section 4.2 on either physics back-end.

The env is natively batched: one env object holds `num_envs` grasps (the physics back-end's batch) and
every array in its State has that leading axis. Its interface is brax's (`reset(key)`, `step(state,
action)`, `observation_size`, `action_size`, `backend`); brax's trainers run it through
`wrap_for_brax_training` (docs/env.md, "Training with brax"). Everything is jit-able with fixed shapes:

- reset: draw a case per env slot (the slot's object type is fixed by the physics back-end; sizes, masses
  and wrist errors are redrawn at every reset), teleport the open hand to a retreat waypoint, drive it in
  to the erroneous wrist pose with the wrist PD controller (so it meets and may push the object, never
  starting inside it), close each finger until it touches or reaches its limit, settle 0.5 s. Errors that
  would hit the ground are rejected before simulating; resets that knock the object over (moved >
  7.5 cm or turned > 80 deg) are redone along a varied approach path and pace, in training with a new
  error too (`max_reset_tries`), for a given test case with its own error (`case_reset_tries`).
- step: 15 refine steps at 3 Hz, then 6 lift steps while a scripted lift raises the wrist 0.15 m, then 6
  hold steps; the policy acts throughout. Early ends (object shifted > 10 cm during refine, a proximal
  joint > 3 rad, a drop after lift or during hold, a blown-up simulation) set `done`; after `done` an env
  is frozen (its physics state is kept, reward 0), so a batch can run fixed-length episodes in lockstep.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp import metrics
from mjxgrasp.constants import CTRL_DIM, GRAVITY, MIN_GROUND_CLEARANCE, SPHERE
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env import frameworks as fw
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_script import (
    ApproachVariation,
    GraspScript,
    close_until_contact,
    ground_truth_pose,
    step_chunk_substeps,
)
from mjxgrasp.physics import make_physics, pose_compose
from mjxgrasp.physics.types import quat_to_mat
from mjxgrasp.scene.objects import ObjectParams, object_height
from mjxgrasp.tree import select_leading

REFINE, LIFT, HOLD, ENDED = 0, 1, 2, 3
# the test protocol: how a test case's reset closes, grips, tests for a knock and retries;
# eval.py --test-protocol current puts today's values on models trained under older ones
TEST_PROTOCOL_FIELDS = (
    "close_rule",
    "close_chunk_time",
    "close_max_time",
    "contact_squeeze",
    "knock_test",
    "case_retry",
    "case_reset_tries",
    "retry_max_bow",
    "retry_min_pace",
)
# increments of the command: wrist translation (3), wrist rotation (3), proximal fingers (3)
ACTION_SIZE = CTRL_DIM


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class State:
    """brax-style env state; every leaf has the leading env axis."""

    data: Any  # PhysState of the back-end
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict[str, jax.Array]
    info: dict[str, Any]

    @property
    def pipeline_state(self) -> Any:
        """brax's name for the physics state (its wrappers use it)."""
        return self.data

    def replace(self, **changes) -> State:
        if "pipeline_state" in changes:
            changes["data"] = changes.pop("pipeline_state")
        return dataclasses.replace(self, **changes)


METRIC_NAMES: tuple[str, ...] = (
    "eps_force",
    "eps_torque",
    "delta_cur",
    "delta_task",
    "num_contacts",
    "contact_force_sum",
    "object_shift",
    "stage",
    "reward_eps_force",
    "reward_eps_torque",
    "reward_eps",
    "reward_delta",
    "reward_holding",
    "reward_total",
    "reward_framework_epsdelta",
    "reward_framework_delta",
    "reward_framework_eps",
    "reward_framework_binary",
    "sustained_lifting",
    "sustained_holding",
    "failed",
)

_METRIC_KEYS = ("eps_force", "eps_torque", "delta_cur", "delta_task")


def _grasp_metrics(readout, obj_mass, mu: float, num_edges: int) -> dict[str, jax.Array]:
    """eps_f, eps_tau, delta_cur, delta_task of each env from its contact readout (world frame)."""
    com = readout.obj_pos
    weight = obj_mass * GRAVITY
    zeros = jnp.zeros_like(weight)
    # the grasp must supply the upward force m g that holds the object against gravity
    task = jnp.stack([zeros, zeros, weight, zeros, zeros, zeros], -1)[:, None, :]

    def one(pos, normal, force, mask, c, w):
        return (
            metrics.epsilon_force(normal, mask, mu, num_edges),
            metrics.epsilon_torque(pos, normal, c, mask, mu, num_edges),
            metrics.delta_cur(force, normal, mask, mu),
            metrics.delta_task(force, pos, normal, c, mask, w, mu),
        )

    eps_f, eps_tau, d_cur, d_task = jax.vmap(one)(
        readout.pos_world,
        readout.normal_world,
        readout.force_world,
        readout.in_contact,
        com,
        task,
    )
    return {"eps_force": eps_f, "eps_torque": eps_tau, "delta_cur": d_cur, "delta_task": d_task}


class Termination(NamedTuple):
    """A step's episode logic per env (GraspRefineEnv._get_termination)."""

    shift: jax.Array  # object distance from its start pose, m
    off_ground: jax.Array  # off ground and mount, raised at least lift_success_height
    lifted: jax.Array  # off the ground at the last lift step (sustained lifting)
    holding: jax.Array  # still up at the episode's last step after a sustained lift
    failed: jax.Array  # the simulation blew up
    done: jax.Array  # the episode ends with this step


def _finite_readout(readout) -> jax.Array:
    leaves = jax.tree_util.tree_leaves(readout)
    ok = jnp.ones(readout.obj_pos.shape[0], bool)
    for leaf in leaves:
        if jnp.issubdtype(leaf.dtype, jnp.floating):
            ok &= jnp.all(jnp.isfinite(leaf.reshape(leaf.shape[0], -1)), axis=1)
    return ok


class GraspRefineEnv:
    """Batched grasp refinement env (see module docstring); brax Env interface."""

    batched = True  # reset(key) returns num_envs episodes; the training loop does not vmap it

    def __init__(self, config: EnvConfig | None = None, types: np.ndarray | None = None):
        config = EnvConfig() if config is None else config
        self.config = config
        self.physics = make_physics(config.scene, config.num_envs, config.physics, types)
        self.types = self.physics.types
        self.num_envs = config.num_envs
        self.dt = self.physics.dt
        self.substeps_per_chunk = step_chunk_substeps(config, self.dt)
        self.step_time = self.substeps_per_chunk * config.chunks_per_step * self.dt
        self.grasp_script = GraspScript.from_env_config(config, self.dt)

    # brax Env properties -------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return fw.observation_size(self.config.contact_framework)

    @property
    def action_size(self) -> int:
        return ACTION_SIZE

    @property
    def backend(self) -> str:
        return self.physics.backend

    @property
    def unwrapped(self) -> GraspRefineEnv:
        return self

    # cases ------------------------------------------------------------------------------------
    def sample_cases(self, key: jax.Array) -> case_lib.GraspCase:
        """One training case per env slot, of the slot's object type, with errors that clear the ground."""
        key_case, key_errors = jax.random.split(key)
        keys = jax.random.split(key_case, self.num_envs)
        cases = jax.vmap(lambda k, t: case_lib.sample_training_case(k, self.config.ranges, t))(
            keys, jnp.asarray(self.types)
        )
        return cases.replace_error(self._ground_safe_errors(key_errors, cases))

    def _ground_safe_errors(
        self, key: jax.Array, cases: case_lib.GraspCase, keep_given: bool = True
    ) -> jax.Array:
        """First of the candidate wrist errors per env that clears the ground.

        Candidates: the case's own error (when keep_given), then `error_candidates` uniform draws.
        """
        cfg = self.config
        n = cfg.error_candidates
        key_t, key_r = jax.random.split(key)
        trans_max, rot_max = cfg.ranges.max_translation_error, cfg.ranges.max_rotation_error
        trans = jax.random.uniform(
            key_t, (self.num_envs, n, 3), minval=-trans_max, maxval=trans_max
        )
        rot = jax.random.uniform(key_r, (self.num_envs, n, 3), minval=-rot_max, maxval=rot_max)
        if keep_given:
            trans = jnp.concatenate([cases.wrist_error[:, None, :3], trans], 1)
            rot = jnp.concatenate([cases.wrist_error[:, None, 3:], rot], 1)
        height = object_height(cases.object_type, cases.dims)
        ok = case_lib.ground_clearance(height[:, None], trans[..., 1]) >= MIN_GROUND_CLEARANCE
        # fall back to zero translation error (always clears: h/2 >= 0.065 > 0.062)
        first = jnp.argmax(ok, axis=1)
        any_ok = jnp.any(ok, axis=1)
        chosen_t = jnp.take_along_axis(trans, first[:, None, None], 1)[:, 0]
        chosen_t = jnp.where(any_ok[:, None], chosen_t, 0.0)
        chosen_r = jnp.take_along_axis(rot, first[:, None, None], 1)[:, 0]
        return jnp.concatenate([chosen_t, chosen_r], -1)

    # reset ------------------------------------------------------------------------------------
    def reset(self, key: jax.Array) -> State:
        """Fresh episodes with newly drawn training cases."""
        key_cases, key_init = jax.random.split(key)
        return self.reset_to_case(key_init, self.sample_cases(key_cases), resample_errors=True)

    def reset_to_case(
        self, key: jax.Array, case: case_lib.GraspCase, resample_errors: bool = False
    ) -> State:
        """Start episodes on given cases (batch of num_envs; slot types must match `self.types`:
        a mismatch raises, or under jit starts that slot failed and done).

        A reset that knocks the object over (`knock_test`) is redone: with a new wrist error from
        the training ranges when `resample_errors` (training, up to `max_reset_tries` tries);
        a test case (up to `case_reset_tries` tries) under case_retry "redraw" with a new error
        of the same two norms on the same object (cases.redraw_error, keyed by the case's
        values and the try), under "approach" with its own error along a varied approach
        (ApproachVariation). Each env's number of tries is logged in info['reset_tries'], the
        case used in info['case'], a case still knocked over after the last in
        info['reset_unstable'].
        """
        cfg = self.config
        case = jax.tree_util.tree_map(jnp.asarray, case)
        if case.object_type.shape != (self.num_envs,):
            raise ValueError(
                f"case must hold {self.num_envs} cases (one per env slot), got shape "
                f"{case.object_type.shape}"
            )
        if not isinstance(case.object_type, jax.core.Tracer):
            if not np.array_equal(np.asarray(case.object_type), self.types):
                raise ValueError(
                    "case object types must equal the env's slot types "
                    f"{self.types.tolist()}; build the env with types=<the cases' types>"
                )
        # under jit the types are known only at run time: a mismatched slot starts failed (done)
        types_ok = case.object_type == jnp.asarray(self.types)

        max_tries = cfg.max_reset_tries if resample_errors else cfg.case_reset_tries
        redraw = cfg.case_retry == "redraw" and not resample_errors
        given = case
        redraw_keys = case_lib.case_keys(case) if redraw else None

        def attempt(carry):
            tries, used, need, data, start, case_now, key_now = carry
            key_now, key_error, key_approach = jax.random.split(key_now, 3)
            redo = need & (tries > 0)
            if resample_errors:
                fresh = self._ground_safe_errors(key_error, case_now, keep_given=False)
            elif redraw:
                keys = jax.vmap(lambda k: jax.random.fold_in(k, tries))(redraw_keys)
                fresh = case_lib.redraw_error(keys, given, cfg.ranges)
            if resample_errors:
                case_now = case_now.replace_error(
                    jnp.where(redo[:, None], fresh, case_now.wrist_error)
                )
            elif redraw:
                # the nominal norms stay the case's (the redraw keeps them)
                case_now = dataclasses.replace(
                    case_now, wrist_error=jnp.where(redo[:, None], fresh, case_now.wrist_error)
                )
            # the "approach" retry runs a drawn approach after the first try, else straight
            variation = ApproachVariation.draw(
                key_approach, self.num_envs, cfg.retry_max_bow, cfg.retry_min_pace
            ).where((tries > 0) & (cfg.case_retry == "approach"))
            new_data, new_start, ok = self._initialise(case_now, variation)
            data = select_leading(need, new_data, data)
            start = select_leading(need, new_start, start)
            return tries + 1, used + need, need & ~ok, data, start, case_now, key_now

        data_shape, start_shape, _ = jax.eval_shape(
            self._initialise, case, ApproachVariation.none(self.num_envs)
        )
        zeros = lambda tree: jax.tree_util.tree_map(  # noqa: E731
            lambda x: jnp.zeros(x.shape, x.dtype), tree
        )
        need = jnp.ones(self.num_envs, bool)
        used = jnp.zeros(self.num_envs, jnp.int32)
        carry = (jnp.asarray(0), used, need, zeros(data_shape), zeros(start_shape), case, key)
        carry = jax.lax.while_loop(lambda c: (c[0] < max_tries) & jnp.any(c[2]), attempt, carry)
        _, tries, still_bad, data, start, case, _ = carry
        readout = self.physics.sense(data)
        finite = _finite_readout(readout) & types_ok
        obs = self._observe(readout, finite)
        zeros = jnp.zeros(self.num_envs)
        info = {
            "step": jnp.zeros(self.num_envs, jnp.int32),
            "command": data.ctrl,
            "object_start_pos": start["pos"],
            "object_start_quat": start["quat"],
            "case": case,
            "sustained_lifting": jnp.zeros(self.num_envs, bool),
            "sustained_holding": jnp.zeros(self.num_envs, bool),
            "failed": ~finite,
            "reset_tries": tries,
            "reset_unstable": still_bad,
        }
        metric_values = {name: zeros for name in METRIC_NAMES}
        return State(
            data=data,
            obs=obs,
            reward=zeros,
            done=~finite,
            metrics=metric_values,
            info=info,
        )

    def ground_truth_pose(self, case: case_lib.GraspCase) -> jax.Array:
        """TCP pose (x, y, z, roll, pitch, yaw, world) 5 cm in front of the object's centre."""
        return ground_truth_pose(self.physics.spawn_position(self._object_params(case)))

    def _object_params(self, case: case_lib.GraspCase) -> ObjectParams:
        return ObjectParams(
            type=jnp.asarray(self.types),
            size=jnp.asarray(case.dims, jnp.float32),
            mass=jnp.asarray(case.mass, jnp.float32),
            inertia_scale=jnp.asarray(case.inertia_scale, jnp.float32),
        )

    def close_on(
        self,
        case: case_lib.GraspCase,
        variation: ApproachVariation | None = None,
        with_info: bool = False,
    ):
        """The reset's approach and close until contact on `case` (grasp_script.
        close_until_contact, with its info trace if `with_info`), before the knock test."""
        target = pose_compose(
            self.ground_truth_pose(case), jnp.asarray(case.wrist_error, jnp.float32)
        )
        return close_until_contact(
            self.physics,
            self._object_params(case),
            target,
            self.grasp_script,
            variation=variation,
            with_info=with_info,
        )

    def _initialise(self, case: case_lib.GraspCase, variation: ApproachVariation):
        """Approach (as `variation` says), close until contact, settle
        (grasp_script.close_until_contact). Returns (physics state, object start, ok flag: not
        knocked over, finite)."""
        cfg = self.config
        phys = self.physics
        spawn_pos = phys.spawn_position(self._object_params(case))
        data = self.close_on(case, variation)
        readout = phys.sense(data)
        shift = jnp.linalg.norm(readout.obj_pos - spawn_pos, axis=-1)
        if cfg.knock_test == "euler-l1":
            # the public code's: the spawn orientation is the identity (Euler angles 0)
            turn = jnp.sum(jnp.abs(euler_sxyz(readout.obj_quat)), -1)
        else:
            # a sphere may roll in its mount; only boxes and cylinders can be knocked over
            turn = jnp.where(jnp.asarray(self.types) == SPHERE, 0.0, _tilt_angle(readout.obj_quat))
        ok = (
            (shift <= cfg.reset_max_shift) & (turn <= cfg.reset_max_turn) & _finite_readout(readout)
        )
        start = {"pos": readout.obj_pos, "quat": readout.obj_quat}
        return data, start, ok

    # step -------------------------------------------------------------------------------------
    def step(self, state: State, action: jax.Array) -> State:
        """One policy step (1/3 s) for every env; ended envs stay frozen.

        The parts, in order: `_stage`, `_command` (action -> wrist and finger targets),
        `_simulate` (the chunk scan and the reward's metric samples), `_sanity`,
        `_get_termination`, `_get_reward`, `_observe`, `_get_metrics`; then the ended envs' state
        is kept as it was.
        """
        action = self._check_action(action)
        step_index = state.info["step"]
        stage = self._stage(step_index)
        active = ~state.done
        command = state.info["command"]
        start_command, lift = self._command(command, action, stage)
        data, averaged = self._simulate(state.data, start_command, lift, state.info["case"].mass)
        final_command = start_command.at[:, 2].add(lift)
        readout = self.physics.sense(data)
        sane = self._sanity(readout, state.data.readout)
        end = self._get_termination(readout, state.info, stage, sane)
        terms = self._get_reward(averaged, stage, end)
        reward = jnp.where(active & sane, terms["total"], 0.0)
        obs = self._observe(readout, sane)
        last = self._get_metrics(averaged, readout, stage, terms, end, active & sane)

        def keep(new, old):
            return select_leading(active, new, old)

        # keys a caller added (brax's EvalWrapper adds "reward") are kept, not dropped
        new_metrics = {**state.metrics, **{k: keep(v, state.metrics[k]) for k, v in last.items()}}
        info = dict(state.info)
        info.update(
            step=jnp.where(active, step_index + 1, step_index),
            command=keep(final_command, command),
            sustained_lifting=keep(end.lifted & sane, state.info["sustained_lifting"]),
            sustained_holding=keep(end.holding & sane, state.info["sustained_holding"]),
            failed=keep(end.failed, state.info["failed"]),
        )
        return State(
            data=keep(data, state.data),
            obs=keep(obs, state.obs),
            reward=reward,
            done=state.done | (active & end.done),
            metrics=new_metrics,
            info=info,
        )

    def _check_action(self, action: jax.Array) -> jax.Array:
        """The action as float32 in [-1, 1] (NaN -> 0), of shape (num_envs, action_size)."""
        action = jnp.clip(jnp.nan_to_num(jnp.asarray(action, jnp.float32)), -1.0, 1.0)
        if action.shape != (self.num_envs, self.action_size):
            raise ValueError(
                f"action must have shape ({self.num_envs}, {self.action_size}), got {action.shape}"
            )
        return action

    def _stage(self, step_index: jax.Array) -> jax.Array:
        """REFINE, LIFT or HOLD of each env's step counter."""
        cfg = self.config
        return jnp.where(
            step_index < cfg.refine_steps,
            REFINE,
            jnp.where(step_index < cfg.refine_steps + cfg.lift_steps, LIFT, HOLD),
        )

    def _command(
        self, command: jax.Array, action: jax.Array, stage: jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        """The step's command (B, 9) from the last one and the action, and the scripted lift (B,)
        that the step adds to the wrist height (m, ramped over its chunks; 0 outside LIFT).

        The wrist increment is composed in the wrist frame; the finger targets stay in
        [0, finger_limit]."""
        cfg = self.config
        increment = jnp.concatenate(
            [
                action[:, :3] * cfg.max_translation_action,
                action[:, 3:6] * cfg.max_rotation_action,
            ],
            -1,
        )
        wrist = pose_compose(command[:, :6], increment)
        fingers = jnp.clip(
            command[:, 6:9] + action[:, 6:9] * cfg.max_finger_action, 0.0, cfg.finger_limit
        )
        lift_per_step = cfg.lift_height / cfg.lift_steps
        lifting = (stage == LIFT).astype(jnp.float32)
        return jnp.concatenate([wrist, fingers], -1), lifting * lift_per_step

    def _simulate(
        self, data: Any, command: jax.Array, lift: jax.Array, mass: jax.Array
    ) -> tuple[Any, dict[str, jax.Array]]:
        """Run the step's `chunks_per_step` chunks under `command` (the lift ramped linearly
        over them); returns the physics state and each env's grasp metrics (eps_force,
        eps_torque, delta_cur, delta_task) averaged over the last `reward_chunks` chunks
        (non-finite samples read 0)."""
        cfg = self.config
        phys = self.physics
        mass = jnp.asarray(mass, jnp.float32)

        def chunk(data, k):
            # the scripted lift ramps the wrist height linearly within the step
            fraction = (k + 1.0) / cfg.chunks_per_step
            ctrl = command.at[:, 2].add(lift * fraction)
            data = phys.step(data, ctrl, self.substeps_per_chunk)
            readout = phys.sense(data)
            # only the samples the reward averages are computed (eps is the costly part); k is the
            # scan's own counter, unbatched even under an outer vmap, so the cond really skips
            values = jax.lax.cond(
                k >= cfg.chunks_per_step - cfg.reward_chunks,
                lambda: _grasp_metrics(readout, mass, cfg.mu, cfg.num_cone_edges),
                lambda: {name: jnp.zeros(self.num_envs) for name in _METRIC_KEYS},
            )
            return data, values

        data, samples = jax.lax.scan(
            chunk, data, jnp.arange(cfg.chunks_per_step, dtype=jnp.float32)
        )
        samples = jax.tree_util.tree_map(
            lambda x: jnp.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0), samples
        )
        averaged = jax.tree_util.tree_map(
            lambda x: jnp.mean(x[-cfg.reward_chunks :], axis=0), samples
        )
        return data, averaged

    def _sanity(self, readout, previous) -> jax.Array:
        """Per env: the readout is finite, the clock advanced by the step, and the object is
        within `max_abs_position` and slower than `max_speed` (else the simulation blew up)."""
        cfg = self.config
        finite = _finite_readout(readout)
        # MuJoCo C resets an unstable simulation to its initial state (time 0) with a warning;
        # a clock that did not advance by the step is that reset
        clock_ok = readout.time >= previous.time + 0.5 * self.step_time
        return (
            finite
            & clock_ok
            & jnp.all(jnp.abs(readout.obj_pos) < cfg.max_abs_position, -1)
            & (jnp.linalg.norm(readout.obj_linvel, axis=-1) < cfg.max_speed)
        )

    def _get_termination(
        self, readout, info: dict[str, Any], stage: jax.Array, sane: jax.Array
    ) -> Termination:
        """The episode logic after a step: shift, lift success, the early ends and `done`."""
        cfg = self.config
        step_index = info["step"]
        start_pos = info["object_start_pos"]
        shift = jnp.linalg.norm(readout.obj_pos - start_pos, axis=-1)
        off_ground = (
            ~readout.obj_ground
            & ~readout.obj_mount
            & (readout.obj_pos[:, 2] - start_pos[:, 2] > cfg.lift_success_height)
        )
        proximal_over = jnp.any(readout.joint_pos[:, :3] > cfg.max_proximal_angle, -1)
        refine_end = (stage == REFINE) & ((shift > cfg.max_object_shift) | proximal_over)
        last_lift = step_index == cfg.refine_steps + cfg.lift_steps - 1
        last_step = step_index == cfg.episode_length - 1
        lifted = jnp.where(last_lift, off_ground, info["sustained_lifting"])
        drop_after_lift = last_lift & ~off_ground
        drop_in_hold = (stage == HOLD) & ~off_ground
        holding = last_step & off_ground & lifted
        failed = ~sane
        done = refine_end | drop_after_lift | drop_in_hold | last_step | failed
        return Termination(
            shift=shift,
            off_ground=off_ground,
            lifted=lifted,
            holding=holding,
            failed=failed,
            done=done,
        )

    def _get_reward(
        self, averaged: dict[str, jax.Array], stage: jax.Array, end: Termination
    ) -> dict[str, jax.Array]:
        """The reward framework's named terms (frameworks.reward_terms; "total" is the reward):
        delta is delta_task during refine, delta_cur after it."""
        cfg = self.config
        delta = jnp.where(stage == REFINE, averaged["delta_task"], averaged["delta_cur"])
        success_at_end = (end.holding & ~end.failed).astype(jnp.float32)
        return fw.reward_terms(
            cfg.reward_framework,
            averaged["eps_force"],
            averaged["eps_torque"],
            delta,
            success_at_end,
            cfg.rewards,
            holding=((stage != REFINE) & end.off_ground).astype(jnp.float32),
        )

    def _get_metrics(
        self,
        averaged: dict[str, jax.Array],
        readout,
        stage: jax.Array,
        terms: dict[str, jax.Array],
        end: Termination,
        paid: jax.Array,
    ) -> dict[str, jax.Array]:
        """The step's METRIC_NAMES values; all but "failed" read 0 where the step is not sane,
        the rewards also where it is not `paid` (an ended env's)."""
        sane = ~end.failed
        reward = jnp.where(paid, terms["total"], 0.0)
        last = {
            "eps_force": averaged["eps_force"],
            "eps_torque": averaged["eps_torque"],
            "delta_cur": averaged["delta_cur"],
            "delta_task": averaged["delta_task"],
            "num_contacts": jnp.sum(readout.in_contact, -1).astype(jnp.float32),
            "contact_force_sum": jnp.sum(jnp.linalg.norm(readout.force_world, axis=-1), -1),
            "object_shift": end.shift,
            "stage": stage.astype(jnp.float32),
            "reward_eps_force": terms["eps_force_normalised"],
            "reward_eps_torque": terms["eps_torque_normalised"],
            "reward_eps": terms["eps_combined"],
            "reward_delta": terms["delta_normalised"],
            "reward_holding": terms["holding"],
            "reward_total": reward,
            **{
                f"reward_framework_{name}": jnp.where(paid, terms[f"framework_{name}"], 0.0)
                for name in fw.REWARD_FRAMEWORKS
            },
            "sustained_lifting": end.lifted.astype(jnp.float32),
            "sustained_holding": (end.holding & ~end.failed).astype(jnp.float32),
            "failed": end.failed.astype(jnp.float32),
        }
        return {k: jnp.where(sane, v, 0.0) if k != "failed" else v for k, v in last.items()}

    def _observe(self, readout, valid: jax.Array) -> jax.Array:
        """Scaled observation; zeros for envs whose readout is not finite."""

        def one(joints, contact, pos, normal, force):
            return fw.make_observation(
                self.config.contact_framework,
                joints,
                contact,
                pos,
                normal,
                force,
                self.config.bounds,
            )

        clean = lambda x: jnp.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)  # noqa: E731
        obs = jax.vmap(one)(
            clean(readout.joint_pos),
            readout.in_contact,
            clean(readout.pos_hand),
            clean(readout.normal_hand),
            clean(readout.force_contact),
        )
        return jnp.where(valid[:, None], obs, 0.0)


def euler_sxyz(quat: jax.Array) -> jax.Array:
    """Euler angles (..., 3: roll, pitch, yaw; static x, y, z axes, R = Rz Ry Rx) of unit
    quaternions (w, x, y, z): tf.transformations.euler_from_quaternion's default, which the
    public code's knock test compares."""
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    roll = jnp.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return jnp.stack([roll, pitch, yaw], -1)


def _tilt_angle(quat: jax.Array) -> jax.Array:
    """Angle between the object's z axis and the world z axis (an upright object reads 0)."""
    z_axis = quat_to_mat(quat)[..., :, 2]
    return jnp.arccos(jnp.clip(z_axis[:, 2], -1.0, 1.0))
