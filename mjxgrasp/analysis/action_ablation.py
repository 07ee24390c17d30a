"""Which parts of a trained policy's actions help: the same models, parts of the action zeroed.

Runs exported actors (eval.py --export) deterministically on the project's suite from the same
start states as eval.py, with the policy's action kept or zeroed per part (wrist / fingers) and
per stage (refine / lift and hold). The full policy reproduces eval.py's success; "zero" is the
scripted baseline. Usage:

    .venv/bin/python -m mjxgrasp.analysis.action_ablation studies/thesis-reset/study/actors \\
        [--frameworks epsdelta-full,eps-full|all] [--variants policy,fingers,...] [--cases FILE]
"""

from __future__ import annotations

import argparse

import jax.numpy as jnp
import numpy as np

from mjxgrasp.env import cases as case_lib
from mjxgrasp.evaluate import export, runner
from mjxgrasp.evaluate.cli import DEFAULT_CASES
from mjxgrasp.evaluate.report import print_variant_lines
from mjxgrasp.train.frameworks import parse_frameworks

WRIST = np.r_[np.ones(6), np.zeros(3)]
FINGERS = np.r_[np.zeros(6), np.ones(3)]
ALL = np.ones(9)
NONE = np.zeros(9)
# name -> (what it keeps, action mask during refine, action mask during lift and hold)
VARIANTS = {
    "policy": ("the policy", ALL, ALL),
    "refine": ("refine only (zero in lift and hold)", ALL, NONE),
    "later": ("lift and hold only (zero in refine)", NONE, ALL),
    "wrist": ("wrist only", WRIST, WRIST),
    "fingers": ("fingers only", FINGERS, FINGERS),
    "zero": ("zero action", NONE, NONE),
}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.action_ablation", description=__doc__.splitlines()[0]
    )
    parser.add_argument("actors", help="the exported models (eval.py --export, --actors)")
    parser.add_argument("--frameworks", default="epsdelta-full", help="names, or all")
    parser.add_argument("--variants", default=",".join(VARIANTS), help=", ".join(VARIANTS))
    parser.add_argument("--cases", default=DEFAULT_CASES)
    args = parser.parse_args(argv)
    variants = args.variants.split(",")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; valid: {', '.join(VARIANTS)}")
    actors = export.load_exported_actors(args.actors)
    names = list(actors) if args.frameworks == "all" else parse_frameworks(args.frameworks)
    missing = [f for f in names if f not in actors]
    if missing:
        parser.error(f"frameworks {missing} are not exported there; it has {list(actors)}")
    study = export.exported_study_config(args.actors)
    cases = case_lib.load_cases(args.cases)
    for framework in names:
        seeds, params = actors[framework]
        ablate(framework, seeds, params, study.env_config(framework), cases, variants, args.cases)


def masked_policy(refine_steps: int) -> runner.StatePolicy:
    """The trained policy, its action times the model's mask of the stage: params are
    (actor, (refine mask, lift-and-hold mask))."""

    def act(params, state, key):
        actor, (refine_mask, later_mask) = params
        action = runner.trained_policy(actor, state.obs, key)
        refining = (state.info["step"] < refine_steps)[:, None]
        return action * jnp.where(refining, refine_mask, later_mask)

    return runner.StatePolicy(act)


def ablate(framework, seeds, params, config, cases, variants, cases_path) -> None:
    """Print the success of one framework's models under each variant."""
    types = np.asarray(cases.object_type, np.int32)
    letters = case_lib.case_letter(cases.trans_l2_error)

    def with_masks(variant):  # the masks given to every model
        masks = VARIANTS[variant][1:]
        return params, tuple(jnp.tile(jnp.asarray(m, jnp.float32), (len(seeds), 1)) for m in masks)

    # from eval.py's start states; one compile: the variants differ in the models' params only
    group = runner.ModelGroup(framework, seeds, config, with_masks(variants[0]))
    policy = masked_policy(config.refine_steps)
    (evaluate,) = runner.make_evaluator(
        [group], cases, policy, config.physics, columns=("sustained_holding",)
    )

    print(f"{framework}, {len(seeds)} seeds, {len(types)} cases ({cases_path})")
    print_variant_lines(
        evaluate, [(VARIANTS[v][0], with_masks(v)) for v in variants], types, letters
    )


if __name__ == "__main__":
    main()
