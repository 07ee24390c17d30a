"""How much could wrist refinement give in this action space? Scripted refinements that know the truth.

Each variant is a scripted policy that reads the true wrist error from the simulator (the object's
current position and the commanded wrist pose: what no real policy sees) and drives the wrist
toward the ground-truth grasp pose with the env's own actions (at most the action scales per
step), optionally opening the fingers first and closing them again before the lift. Run on the
project's suite from eval.py's start states beside the zero action, it bounds what a policy that
read the error perfectly from the contacts could do with these actions (docs/RESULTS.md,
"Attempts"). Usage:

    .venv/bin/python analysis/oracle_refine.py [--config configs/fix-wrist.toml] [--cases FILE]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_script import ground_truth_pose
from mjxgrasp.evaluate import runner
from mjxgrasp.evaluate.cli import DEFAULT_CASES
from mjxgrasp.evaluate.report import print_variant_lines
from mjxgrasp.physics.types import mat_to_rpy, rpy_to_mat
from mjxgrasp.train.config import load_config_file, preset

# name -> (what it does, refine steps that open the fingers, steps between (the wrist moves then
# unless the variant keeps it still), steps that close them, whether the wrist moves); the steps
# run one after another from the episode's first; the lift and hold act zero
VARIANTS = {
    "zero": ("the zero action", 0, 0, 0, False),
    "wrist": ("wrist to the true pose, fingers kept closed", 0, 15, 0, True),
    "o1-m10-c3": ("open 1 step, wrist to the true pose 10, close 3", 1, 10, 3, True),
    "o2-m9-c4": ("open 2, wrist 9, close 4", 2, 9, 4, True),
    "o3-m8-c4": ("open 3, wrist 8, close 4", 3, 8, 4, True),
    "o4-m6-c5": ("open 4, wrist 6, close 5", 4, 6, 5, True),
    "o5-m4-c6": ("open 5, wrist 4, close 6", 5, 4, 6, True),
    "o4-w6-c5": ("open 4, wait 6 (wrist still), close 5: the re-grasp alone", 4, 6, 5, False),
    "o5-w4-c6": ("open 5, wait 4, close 6: the re-grasp alone", 5, 4, 6, False),
}


def error_action(cfg: EnvConfig, state) -> jax.Array:
    """The wrist action (6) that moves the commanded pose toward the true grasp pose of the
    object where it now is, in the wrist frame, clipped to one step's action scales."""
    command = state.info["command"][:, :6]
    # the physics' readout of the state (what Physics.sense returns)
    truth = ground_truth_pose(state.data.readout.obj_pos)
    rotation = rpy_to_mat(command[:, 3:])
    to_truth = jnp.einsum("bji,bj->bi", rotation, truth[:, :3] - command[:, :3])
    turn = mat_to_rpy(jnp.swapaxes(rotation, -1, -2) @ rpy_to_mat(truth[:, 3:]))
    return jnp.clip(
        jnp.concatenate(
            [to_truth / cfg.max_translation_action, turn / cfg.max_rotation_action], -1
        ),
        -1.0,
        1.0,
    )


def oracle_policy(cfg: EnvConfig) -> runner.StatePolicy:
    """The scripted refinement of a schedule, params (opening, moving, closing, wrist moves)."""

    def act(schedule, state, key):
        opening, moving, closing, wrist_moves = schedule
        step = state.info["step"][:, None]
        wrist = jnp.where(
            wrist_moves & (step >= opening) & (step < opening + moving),
            error_action(cfg, state),
            0.0,
        )
        fingers = jnp.where(
            step < opening,
            -1.0,
            jnp.where((step >= opening + moving) & (step < opening + moving + closing), 1.0, 0.0),
        )
        return jnp.concatenate([wrist, jnp.broadcast_to(fingers, wrist.shape[:1] + (3,))], -1)

    return runner.StatePolicy(act)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="TOML on top of the cpu-study preset")
    parser.add_argument("--cases", default=DEFAULT_CASES)
    parser.add_argument("--variants", default=",".join(VARIANTS), help=", ".join(VARIANTS))
    args = parser.parse_args()
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; valid: {', '.join(VARIANTS)}")
    study = preset("cpu-study")
    if args.config:
        study = load_config_file(args.config, study)
    cases = case_lib.load_cases(args.cases)
    types = np.asarray(cases.object_type, np.int32)
    letters = case_lib.case_letter(cases.trans_l2_error)
    config = study.env_config("epsdelta-full")

    def schedule(variant):  # one model: a leading axis of 1
        return tuple(jnp.asarray([s]) for s in VARIANTS[variant][1:])

    # from eval.py's start states; one compile: the variants differ in the params only
    group = runner.ModelGroup("oracle", np.arange(1), config, schedule(variants[0]))
    (evaluate,) = runner.make_evaluator(
        [group], cases, oracle_policy(config), config.physics, columns=("sustained_holding",)
    )

    print(
        f"{len(types)} cases ({args.cases}); action scales {config.max_translation_action} m, "
        f"{np.degrees(config.max_rotation_action):.2f} deg, fingers "
        f"{np.degrees(config.max_finger_action):.1f} deg per step"
    )
    print_variant_lines(evaluate, [(VARIANTS[v][0], schedule(v)) for v in variants], types, letters)


if __name__ == "__main__":
    main()
