"""Where the trials that are not held end, and which cases no policy can hold (issue 19).

The env ends an episode early (the thesis's rules): during refinement when the object has moved
more than 10 cm or a proximal joint is past 3 rad, after the lift or during the hold when the
object is down. Two kinds of case are lost before any action can matter: the reset knocks the
object over on every try (`reset_unstable`), or a finger closes to its limit in the reset (a
proximal joint past 3 rad before the first step, so the first step ends the episode whatever the
policy does). It re-runs eval.py's reset on each evaluation's cases (eval.py's key; the
reset does not depend on the policy) to find both kinds, checks them against the evaluation's own
`reset_unstable` and episode lengths, and prints per framework and object type: % held, % held of
the cases that start, and the % of trials lost at each stage (cases.csv's `episode_length` is the
step the episode ended at). With `--causes ACTORS --framework F --seeds ...` it re-runs those
models of an export on the first folder's cases (eval.py's keys: the same episodes, checked by their
lengths) and says which rule ended each early end in refinement: the object moved, a finger past
its limit, or both. The reset is re-run under the env of `--config` (the study config the
evaluations' reset ran under; default: the defaults): an evaluation whose reset differs is
refused. Usage:

    .venv/bin/python -m mjxgrasp.analysis.episode_ends EVAL_FOLDER [EVAL_FOLDER ...] \\
        [--config configs/squeezed-reset.toml]
    .venv/bin/python -m mjxgrasp.analysis.episode_ends EVAL_FOLDER --causes ACTORS --framework F \\
        --seeds 0 1
"""

from __future__ import annotations

import argparse

import jax
import numpy as np

from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.evaluate import export, report, runner
from mjxgrasp.train.config import load_config_file

STAGES = ("knocked over", "finger at its limit", "refine", "lift", "hold")


def suite_cases(table: dict[str, np.ndarray]) -> tuple[np.ndarray, case_lib.GraspCase]:
    """The distinct cases of an evaluation (sorted case_index, the cases) from its case columns."""
    columns = report.case_columns(table)
    return columns["case_index"], case_lib.cases_from_columns(columns)


def reset_classes(config: EnvConfig, cases: case_lib.GraspCase) -> dict[str, np.ndarray]:
    """Per case, from eval.py's reset: knocked over after the last try; a proximal joint past
    the episode's limit before the first step."""
    env = runner.case_env(config, cases)
    start = jax.jit(lambda: runner.start_states(env, cases))()
    joints = np.asarray(env.physics.sense(start.data).joint_pos)[:, :3]
    return {
        "knocked over": np.asarray(start.info["reset_unstable"]),
        "finger at its limit": np.any(joints > config.max_proximal_angle, -1),
    }


def trial_stages(
    table: dict[str, np.ndarray], classes: dict[str, np.ndarray], row: np.ndarray, config
) -> np.ndarray:
    """Each trial's stage of STAGES where it was lost, -1 where held (`row`: each trial's case
    in the order of `classes`)."""
    knocked = classes["knocked over"][row]
    limit = classes["finger at its limit"][row] & ~knocked
    length = table["episode_length"]
    held = table["sustained_holding"] > 0.5
    return np.select(
        [
            held,
            knocked,
            limit,
            length <= config.refine_steps,
            length <= config.refine_steps + config.lift_steps,
        ],
        [-1, 0, 1, 2, 3],
        4,
    )


def check(table: dict[str, np.ndarray], stage: np.ndarray, classes, row: np.ndarray) -> None:
    """The reset here must be the evaluation's: its knocked-over cases and first-step ends."""
    knocked = classes["knocked over"][row]
    if not np.array_equal(knocked, table["reset_unstable"] > 0.5):
        raise SystemExit("the reset here knocks over other cases than the evaluation's")
    if np.any(table["episode_length"][stage == 1] > 1):
        raise SystemExit("a case with a finger at its limit after the reset outlived step 1")


def stage_report(folder: str, config: EnvConfig | None = None) -> list[str]:
    """The report of one evaluation, its reset re-run under `config` (default: EnvConfig();
    `check` refuses a reset that is not the evaluation's)."""
    config = config or EnvConfig()
    table = report.read_cases_csv(report.cases_file(folder))
    index, cases = suite_cases(table)
    classes = reset_classes(config, cases)
    row = np.searchsorted(index, table["case_index"])
    stage = trial_stages(table, classes, row, config)
    check(table, stage, classes, row)
    types = np.asarray(cases.object_type)
    lines = [f"# {folder}: {len(index)} cases"]
    for t, kind in enumerate(case_lib.OBJECT_TYPES):
        mine = types == t
        lines.append(
            f"{kind}: {mine.sum()} cases, knocked over {np.sum(classes['knocked over'] & mine)}, "
            f"a finger at its limit {np.sum(classes['finger at its limit'] & mine & ~classes['knocked over'])}"
        )
    starts = (stage != 0) & (stage != 1)
    for framework in dict.fromkeys(table["framework"]):
        for t, kind in enumerate(case_lib.OBJECT_TYPES):
            mine = (table["framework"] == framework) & (types[row] == t)
            if not mine.any():
                continue
            lost = ", ".join(
                f"{s} {100 * np.mean(stage[mine] == i):.1f}" for i, s in enumerate(STAGES)
            )
            started = stage[mine & starts]
            of_started = f"{100 * np.mean(started == -1):.1f} %" if started.size else "-"
            lines.append(
                f"{framework} {kind}: held {100 * np.mean(stage[mine] == -1):.1f} %, of the cases "
                f"that start {of_started}; lost (% of trials): {lost}"
            )
    return lines


def refine_end_causes(folder: str, actors_dir: str, framework: str, seeds: list[int]) -> list[str]:
    """Which rule ended each refinement that ended early, for `seeds` of `framework` in the
    export `actors_dir`, on the cases of the evaluation `folder` (which holds those models)."""
    table = report.read_cases_csv(report.cases_file(folder))
    _, cases = suite_cases(table)
    all_seeds, params = export.load_exported_actors(actors_dir)[framework]
    config = export.exported_study_config(actors_dir)
    (group,) = runner.trained_groups(config, {framework: (all_seeds, params)})
    cfg = group.env_config
    env = runner.case_env(cfg, cases)
    start = jax.jit(lambda: runner.start_states(env, cases))()
    _, key_policy = runner.split_eval_key(runner.eval_key())

    @jax.jit
    @jax.vmap
    def ends(actor, seed):
        key = runner.model_key(key_policy, seed)
        final, _ = runner.rollout(env, runner.trained_policy, actor, key, start)
        readout = env.physics.sense(final.data)
        shift = jax.numpy.linalg.norm(readout.obj_pos - start.info["object_start_pos"], axis=-1)
        return final.info["step"], shift, jax.numpy.max(readout.joint_pos[:, :3], -1)

    positions = np.array([np.flatnonzero(all_seeds == s)[0] for s in seeds])
    actors = jax.tree_util.tree_map(lambda x: x[positions], params)
    length, shift, proximal = (np.asarray(v) for v in ends(actors, np.asarray(seeds)))
    for seed, lengths in zip(seeds, length, strict=True):
        mine = (table["framework"] == framework) & (table["seed"] == seed)
        if not np.array_equal(
            lengths, table["episode_length"][mine][np.argsort(table["case_index"][mine])]
        ):
            raise SystemExit(f"seed {seed}: the re-run's episode lengths are not the evaluation's")
    started = ~np.asarray(start.info["reset_unstable"]) & (length > 1)
    early = started & (length <= cfg.refine_steps)
    moved, finger = shift > cfg.max_object_shift, proximal > cfg.max_proximal_angle
    types = np.broadcast_to(np.asarray(cases.object_type), length.shape)
    kinds = len(case_lib.OBJECT_TYPES)
    counts = {
        name: np.bincount(types[early & rule], minlength=kinds)
        for name, rule in (
            ("object moved", moved & ~finger),
            ("finger past its limit", finger & ~moved),
            ("both", moved & finger),
        )
    }
    types = np.asarray(cases.object_type)
    lines = [f"# {framework} seeds {seeds} on {folder}: early ends in refinement, by rule"]
    for t, kind in enumerate(case_lib.OBJECT_TYPES):
        trials = len(seeds) * np.sum(types == t)
        cells = ", ".join(f"{name} {c[t]}" for name, c in counts.items())
        lines.append(f"{kind} ({trials} trials): {cells}")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.episode_ends", description=__doc__.splitlines()[0]
    )
    parser.add_argument("folders", nargs="+", help="eval.py output folders (cases.csv[.gz])")
    parser.add_argument("--causes", metavar="ACTORS", help="an export folder of the models")
    parser.add_argument("--framework", default="epsdelta-full")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="a study config (TOML) whose env's reset the evaluations ran, e.g. "
        "configs/squeezed-reset.toml; default: the defaults (not used with --causes)",
    )
    args = parser.parse_args(argv)
    config = load_config_file(args.config).env if args.config else None
    if args.causes:
        try:
            lines = refine_end_causes(args.folders[0], args.causes, args.framework, args.seeds)
        except (FileNotFoundError, ValueError, KeyError) as error:
            parser.error(str(error))
        print("\n".join(lines), flush=True)
        return
    for folder in args.folders:
        try:
            lines = stage_report(folder, config)
        except (FileNotFoundError, ValueError) as error:
            parser.error(str(error))
        print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
