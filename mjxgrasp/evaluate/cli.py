"""Command line of eval.py: test a run's models (or exported actors, or a baseline) on a case suite
and write cases.csv, summary.json, summary.md, plots, and optionally videos and exported actors.

Importing it changes nothing in the process: the offscreen GL back-end for `--render` is chosen
by the entry point (`mjxgrasp.evaluate.__main__.main`, behind eval.py, `python -m
mjxgrasp.evaluate` and `mjxgrasp-eval`) before mujoco is first imported."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

import jax  # noqa: E402
import numpy as np  # noqa: E402

from mjxgrasp import provenance  # noqa: E402
from mjxgrasp.data import default_suite_path  # noqa: E402
from mjxgrasp.env import cases as case_lib  # noqa: E402
from mjxgrasp.evaluate import export, report, runner  # noqa: E402
from mjxgrasp.evaluate import plots as plot_lib  # noqa: E402
from mjxgrasp.evaluate.video import render_episodes  # noqa: E402
from mjxgrasp.outdir import out_folder_problem  # noqa: E402
from mjxgrasp.physics import BACKEND_HELP, BACKENDS  # noqa: E402
from mjxgrasp.physics.mujoco_log import mujoco_log_to  # noqa: E402
from mjxgrasp.text import counted  # noqa: E402
from mjxgrasp.train.checkpoint import CheckpointError  # noqa: E402
from mjxgrasp.train.config import StudyConfig, load_config_file  # noqa: E402
from mjxgrasp.train.frameworks import parse_frameworks  # noqa: E402

# the project's seeded 240-case suite (mjxgrasp.env.cases.generate_test_suite, seed 0)
DEFAULT_CASES = str(default_suite_path())
MASS_BINS = 3


def build_parser() -> argparse.ArgumentParser:
    # no abbreviations: "--seed 3" must not silently stand for "--seeds 3" (or be dropped)
    parser = argparse.ArgumentParser(
        prog="eval.py",
        allow_abbrev=False,
        description=(
            "Test every model of a training run on a case suite (default: the project's seeded "
            "240 cases) in one jitted, vmapped pass, deterministically; or a baseline policy."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog=(
            "A baseline (--policy scripted or random) given --run is built with that run's "
            "settings (env, rewards, reset), so it compares with the run's models; without "
            "--run it uses the defaults. Exit status: 0 done; 2 a bad argument, case file, run "
            "or --out (checked before anything is built); 130 stopped by Ctrl-C (no cases.csv "
            "written). SIGTERM ends it at once (status 143 in a shell)."
        ),
    )
    parser.add_argument("--run", default=None, help="training run folder (runs/NAME)")
    parser.add_argument(
        "--actors", default=None, help="folder of exported actors (eval.py --export) instead"
    )
    parser.add_argument(
        "--policy",
        default="trained",
        choices=runner.POLICIES,
        help="trained (needs --run or --actors), or a baseline: scripted (close until contact, "
        "then lift, no refinement) or random",
    )
    parser.add_argument(
        "--cases",
        default=DEFAULT_CASES,
        help="case file in the format of paper_test_cases.csv; the default is the packaged suite "
        "(mjxgrasp/data/test_suite.csv)",
    )
    parser.add_argument(
        "--suite-seed",
        type=int,
        default=None,
        metavar="SEED",
        help="instead of --cases, a fresh suite drawn with the study's recipe "
        "(cases.generate_test_suite: --suite-objects objects per type x the 8 error cases) from "
        "SEED; the drawn cases are written to OUT/suite.csv",
    )
    parser.add_argument(
        "--suite-objects", type=int, default=10, help="objects per type of a --suite-seed suite"
    )
    parser.add_argument("--frameworks", default=None, help="only these frameworks of the run")
    parser.add_argument("--seeds", type=int, default=4, help="models of the random baseline")
    parser.add_argument(
        "--model-seeds",
        default=None,
        help="only these seeds of each framework of the run or export: 'A-B' or 'A,B,...' "
        "(e.g. a study's first seeds, evaluated while the rest train)",
    )
    parser.add_argument(
        "--out", default=None, help="output folder; None means RUN/eval, or runs/eval-POLICY"
    )
    parser.add_argument("--physics", default="auto", choices=BACKENDS, help=BACKEND_HELP)
    parser.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="a baseline's settings from a TOML config (e.g. configs/squeezed-reset.toml); "
        "trained models keep their own",
    )
    parser.add_argument(
        "--test-protocol",
        default="trained",
        choices=runner.TEST_PROTOCOLS,
        help="the reset's grip and retries of test cases: as saved with the models, or today's "
        "defaults (to compare models trained under an older protocol with newer ones)",
    )
    parser.add_argument(
        "--render", type=int, default=0, metavar="N", help="GIFs of N episodes per framework"
    )
    parser.add_argument(
        "--export", action="store_true", help="also write each model's actor (numpy .npz)"
    )
    parser.add_argument(
        "--models-per-pass",
        type=int,
        default=None,
        help=f"models vmapped side by side; None means {runner.MAX_ENVS_PER_PASS} episodes' worth",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--force", action="store_true", help="overwrite an earlier evaluation in --out"
    )
    return parser


def _check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    trained = args.policy == "trained"
    if trained and not (args.run or args.actors):
        parser.error("--policy trained needs --run RUN or --actors DIR (or use --policy scripted)")
    if args.run and args.actors:
        parser.error("give --run or --actors, not both")
    if not trained and args.actors:
        parser.error(
            f"--actors holds trained models; it cannot be used with --policy {args.policy}"
        )
    if args.suite_seed is not None and args.cases != DEFAULT_CASES:
        parser.error("give --cases FILE or --suite-seed SEED, not both")
    if args.suite_seed is not None and args.suite_seed < 0:
        parser.error(f"--suite-seed must be >= 0, got {args.suite_seed}")
    if args.config and (trained or args.run):
        parser.error(
            "--config sets a baseline's settings: use it with --policy scripted or "
            "random and without --run (a run's models keep the settings they trained with)"
        )
    if args.suite_objects < 1:
        parser.error(f"--suite-objects must be >= 1, got {args.suite_objects}")
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.models_per_pass is not None and args.models_per_pass < 1:
        parser.error(f"--models-per-pass must be >= 1, got {args.models_per_pass}")
    if args.render < 0:
        parser.error(f"--render must be >= 0, got {args.render}")
    if args.model_seeds is not None and not trained:
        parser.error("--model-seeds picks trained models: it needs --run RUN or --actors DIR")
    if args.model_seeds is not None:
        try:
            parse_seed_list(args.model_seeds)
        except ValueError as error:
            parser.error(str(error))
    if args.export and not (trained and args.run):
        parser.error("--export writes a run's actors: it needs --run RUN and --policy trained")


def _groups(args: argparse.Namespace) -> tuple[list[runner.ModelGroup], dict, StudyConfig]:
    """The model groups to test, what the summary says about where they came from, and the
    study config their env is built from."""
    info: dict = {"policy": args.policy, "test_protocol": args.test_protocol}
    if args.policy != "trained":
        config = load_config_file(args.config) if args.config else StudyConfig()
        if args.config:
            info["config"] = args.config
        if args.run:
            config, _ = runner.load_run(args.run)
        config = runner.with_test_protocol(config, args.test_protocol)
        return runner.baseline_groups(args.policy, args.seeds, config.env), info, config
    if args.run:
        config, meta = runner.load_run(args.run)
        actors = export.load_run_actors(args.run)
        done = int(meta.get("iterations_done", 0))
        total = config.train_config().num_iters
        info.update(
            run=args.run,
            trained_steps=f"{done * config.train_freq} of {total * config.train_freq} per model",
        )
        if done < total:
            info["note"] = "the run is not finished: these are intermediate models"
    else:
        actors = export.load_exported_actors(args.actors)
        config = export.exported_study_config(args.actors)
        info["actors"] = args.actors
    if args.frameworks:
        wanted = parse_frameworks(args.frameworks)
        missing = [f for f in wanted if f not in actors]
        if missing:
            raise ValueError(f"frameworks {missing} are not in the run; it has {list(actors)}")
        actors = {f: actors[f] for f in wanted}
    if args.model_seeds is not None:
        actors = select_model_seeds(actors, parse_seed_list(args.model_seeds))
        info["model_seeds"] = args.model_seeds
    config = runner.with_test_protocol(config, args.test_protocol)
    return runner.trained_groups(config, actors), info, config


def parse_seed_list(text: str) -> list[int]:
    """'0-3' -> [0, 1, 2, 3]; '0,5,7' -> [0, 5, 7]; ValueError naming the valid forms."""
    seeds: list[int] = []
    try:
        for item in text.split(","):
            first, _, last = item.strip().partition("-")
            low, high = int(first), int(last or first)
            if low < 0 or high < low:
                raise ValueError(item)
            seeds += range(low, high + 1)
    except ValueError:
        raise ValueError(
            f"--model-seeds {text!r}: give seeds as 'A-B' (A <= B) or 'A,B,...' of ints >= 0"
        ) from None
    return sorted(set(seeds))


def select_model_seeds(actors: dict, seeds: list[int]) -> dict:
    """Each framework's models of `seeds` only; ValueError naming the seeds a framework lacks."""
    out = {}
    for framework, (held, params) in actors.items():
        missing = sorted(set(seeds) - set(np.asarray(held).tolist()))
        if missing:
            raise ValueError(
                f"--model-seeds: {framework} has no models of seeds {missing} (it has seeds "
                f"{np.asarray(held).tolist()})"
            )
        index = np.flatnonzero(np.isin(held, seeds))
        out[framework] = (np.asarray(held)[index], jax.tree.map(lambda x, i=index: x[i], params))
    return out


def refuse_overwrite(out: str, force: bool) -> bool:
    """Whether `out` holds an evaluation (cases.csv) that may not be overwritten (no --force);
    says so on stderr."""
    if force or not os.path.isfile(os.path.join(out, "cases.csv")):
        return False
    print(
        f"error: {out} already holds an evaluation (cases.csv); pass --force to overwrite "
        "it or choose another output folder",
        file=sys.stderr,
    )
    return True


def write_evaluation(
    table: dict, info: dict, out: str, plots: bool = True
) -> tuple[dict, list[str]]:
    """An evaluation's files from its cases table: cases.csv, summary.json, summary.md and (with
    `plots`) the success plots, in `out`; returns the summary and the names written."""
    report.write_cases_csv(table, os.path.join(out, "cases.csv"))
    summary = report.summarise(table, info, MASS_BINS)
    report.write_summary_json(summary, os.path.join(out, "summary.json"))
    report.write_summary_markdown(summary, os.path.join(out, "summary.md"))
    written = ["cases.csv", "summary.json", "summary.md"]
    if plots:
        plot_lib.plot_success_vs_error(table, os.path.join(out, "success_vs_wrist_error.png"))
        plot_lib.plot_success_by_object(table, os.path.join(out, "success_by_object.png"))
        plot_lib.plot_success_vs_mass(table, os.path.join(out, "success_vs_mass.png"), MASS_BINS)
        written += ["success_vs_wrist_error.png", "success_by_object.png", "success_vs_mass.png"]
    return summary, written


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    _check_args(parser, args)
    out = args.out or (
        os.path.join(args.run, "eval")
        if args.run and args.policy == "trained"
        else os.path.join("runs", f"eval-{args.policy}")
    )
    problem = out_folder_problem(out)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    if refuse_overwrite(out, args.force):
        return 2
    try:
        return _evaluate(args, argv, out)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the evaluation in {out} is incomplete", file=sys.stderr)
        return 130


def _evaluate(args: argparse.Namespace, argv: list[str], out: str) -> int:
    """The evaluation of `main`, once its arguments and `out` are checked."""
    try:
        if args.suite_seed is None:
            cases = case_lib.load_cases(args.cases)
            source = os.path.relpath(args.cases)
        else:
            cases = case_lib.generate_test_suite(args.suite_seed, args.suite_objects)
            source = f"generate_test_suite(seed={args.suite_seed}, objects_per_type={args.suite_objects})"
        groups, info, config = _groups(args)
    except (FileNotFoundError, ValueError, CheckpointError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    os.makedirs(out, exist_ok=True)
    if args.suite_seed is not None:
        case_lib.save_cases(os.path.join(out, "suite.csv"), cases)
    models = sum(len(g.seeds) for g in groups)
    print(
        f"testing {counted(models, 'model')} ({', '.join(g.framework for g in groups)}) on "
        f"{cases.num_cases} cases from {source} -> {out}",
        flush=True,
    )
    started = time.time()
    key = runner.eval_key()
    policy = runner.named_policy(args.policy)
    with mujoco_log_to(os.path.join(out, "mujoco.log")) as mj_log:
        table = runner.evaluate_groups(
            groups,
            cases,
            policy,
            args.physics,
            key,
            args.models_per_pass,
            progress=not args.no_progress,
        )
    seconds = time.time() - started
    info.update(
        cases=source,
        models=models,
        episodes=len(table["framework"]),
        backend=jax.default_backend(),
        seconds=round(seconds, 1),
        # provenance: the code, the config the envs were built from, and this command
        config_fingerprint=config.fingerprint(),
        **provenance.git_state(),
        command=shlex.join(["eval.py", *argv]),
    )
    summary, written = write_evaluation(table, info, out, plots=not args.no_plots)
    if args.suite_seed is not None:
        written.append("suite.csv")
    if not args.no_plots:
        if args.run and args.policy == "trained":
            plot_lib.plot_training_curves(args.run, os.path.join(out, "training_curves.png"))
            written.append("training_curves.png")
    if args.render:
        physics = args.physics
        paths = render_episodes(groups, cases, table, args.render, out, policy, physics, key)
        written.append(f"videos/ ({len(paths)} GIFs)")
    if args.export:
        export.export_actors(
            {g.framework: (g.seeds, g.actors) for g in groups},
            os.path.join(out, "actors"),
            export.run_metadata(args.run),
        )
        written.append("actors/")
    for name, f in summary["frameworks"].items():
        rates = "  ".join(f"{g} {100 * f['success'][g]['mean']:.1f}%" for g in report.GROUPS)
        print(f"  {name:16s} {rates}")
    episodes = counted(len(table["framework"]), "episode")
    print(f"{episodes} in {seconds:.0f} s; wrote {', '.join(written)}")
    if mj_log.count:
        print(
            f"MuJoCo: {counted(mj_log.count, 'warning')} (unstable simulations, contained: "
            f"those episodes count as failed), in {out}/mujoco.log"
        )
    return 0
