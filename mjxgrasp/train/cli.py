"""Command line of train.py: parse, build the StudyConfig (preset < config file < flags), run."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

from mjxgrasp.outdir import out_folder_problem
from mjxgrasp.physics import BACKEND_HELP, BACKENDS
from mjxgrasp.text import counted
from mjxgrasp.train.config import (
    PRESETS,
    StudyConfig,
    first_difference,
    load_config_file,
    load_run_config,
    preset,
)
from mjxgrasp.train.frameworks import FRAMEWORKS, GROUPS
from mjxgrasp.train.study import CHECKPOINT, StopRequested, run_study

DEFAULTS = StudyConfig()


def build_parser() -> argparse.ArgumentParser:
    # no abbreviations: "--seed 3" must not silently stand for "--seeds 3" (or be dropped)
    parser = argparse.ArgumentParser(
        prog="train.py",
        allow_abbrev=False,
        description=(
            "Train SAC grasp-refinement models: every framework x every seed in one process. "
            f"Frameworks: {', '.join(FRAMEWORKS)}; groups: {', '.join(GROUPS)}."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog=(
            "Precedence: --preset, then --config, then the flags given here. Settings only a "
            "TOML file (--config) sets: chunk_iters, checkpoint_every, "
            "learning_starts, train_freq, reset_pool, buffer_size and the sections [env], "
            "[env.scene], [env.rewards], [env.bounds], [env.ranges], [sac]; configs/study.toml "
            "lists every one with its default and meaning. --resume continues the run in --out "
            "from its config.json. Exit status: 0 done; 2 a bad argument, config or --out "
            "(nothing built); 130 stopped by Ctrl-C, 143 stopped by SIGTERM (a scheduler's "
            "stop), both after the running chunk, with a checkpoint to --resume from."
        ),
    )
    parser.add_argument(
        "--frameworks", default="all", help="framework names or groups, comma-separated"
    )
    parser.add_argument("--seeds", type=int, default=DEFAULTS.seeds, help="models per framework")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=DEFAULTS.first_seed,
        help="seeds first-seed .. first-seed + seeds - 1 (a model's key is its seed: a seed "
        "range trained apart starts as in one run, to float rounding)",
    )
    parser.add_argument(
        "--steps", type=int, default=DEFAULTS.steps, help="environment steps per model"
    )
    parser.add_argument(
        "--envs-per-model",
        type=int,
        default=DEFAULTS.envs_per_model,
        help="parallel envs per model (a multiple of 3: object types in equal thirds)",
    )
    parser.add_argument("--physics", default=DEFAULTS.physics, choices=BACKENDS, help=BACKEND_HELP)
    parser.add_argument("--config", default=None, help="TOML file (configs/NAME.toml)")
    parser.add_argument("--preset", default=None, choices=sorted(PRESETS), help="named settings")
    parser.add_argument("--out", default="runs/default", help="run folder (logs, checkpoints)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


_FLAG_FIELDS = (
    ("--frameworks", "frameworks"),
    ("--seeds", "seeds"),
    ("--first-seed", "first_seed"),
    ("--steps", "steps"),
    ("--envs-per-model", "envs_per_model"),
    ("--physics", "physics"),
)


def _overrides(args: argparse.Namespace, argv: list[str]) -> dict:
    given = {a.split("=")[0] for a in argv if a.startswith("--")}
    return {field: getattr(args, field) for flag, field in _FLAG_FIELDS if flag in given}


def config_from_args(args: argparse.Namespace, argv: list[str]) -> StudyConfig:
    """Preset, then config file, then every flag given explicitly on the command line. With
    --resume the run's own config.json is the base instead, and a flag, preset or config file
    that would change a setting of the run is refused, naming the setting."""
    has_config = os.path.isfile(os.path.join(args.out, "config.json"))
    saved = load_run_config(args.out) if args.resume and has_config else None
    if saved is None:
        config = preset(args.preset) if args.preset else StudyConfig()
        if args.config:
            config = load_config_file(args.config, config)
        return dataclasses.replace(config, **_overrides(args, argv))
    config = saved
    if args.preset:
        config = preset(args.preset)
    if args.config:
        config = load_config_file(args.config, config)
    config = dataclasses.replace(config, **_overrides(args, argv))
    if config.fingerprint() != saved.fingerprint():
        where, run_value, given = first_difference(saved.fingerprinted(), config.fingerprinted())
        raise ValueError(
            f"--resume continues the run in {args.out} as its config.json says; the command "
            f"line sets {where} = {given!r} where the run has {run_value!r}: drop that flag "
            "(or --preset / --config), or train into another --out"
        )
    return config


EXIT_DONE, EXIT_USAGE, EXIT_SIGINT, EXIT_SIGTERM = 0, 2, 130, 143


def exit_status(stop: KeyboardInterrupt) -> int:
    """The exit status of a run stopped by `stop`: 143 (128 + SIGTERM) for a SIGTERM, as
    schedulers such as Slurm read it, else 130 (128 + SIGINT, Ctrl-C)."""
    return (
        EXIT_SIGTERM
        if isinstance(stop, StopRequested) and stop.args[:1] == ("SIGTERM",)
        else EXIT_SIGINT
    )


def _run_folder_problem(out: str, resume: bool) -> str | None:
    """What the run folder's contents rule out: --resume of a folder without a run, or a new
    run over one that has a checkpoint."""
    has_run = os.path.isfile(os.path.join(out, "config.json"))
    has_checkpoint = os.path.isfile(os.path.join(out, CHECKPOINT))
    if resume and not (has_run or has_checkpoint):
        return (
            f"--resume: {out} holds no run (no config.json or {CHECKPOINT}): give the run's "
            "folder, or drop --resume to start a new run there"
        )
    if not resume and has_checkpoint:
        return (
            f"{out} already holds a run ({CHECKPOINT}); pass --resume to continue it or choose "
            "another --out"
        )
    return None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    problem = out_folder_problem(args.out) or _run_folder_problem(args.out, args.resume)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        config = config_from_args(args, argv)
    except (ValueError, FileNotFoundError) as error:
        parser.error(str(error))
    models = len(config.frameworks) * config.seeds
    train = config.train_config()
    steps = train.num_iters * config.train_freq
    rounded = (
        ""
        if steps == config.steps
        else f" (asked {config.steps}: whole iterations of {config.train_freq})"
    )
    print(
        f"training {counted(models, 'model')} ({', '.join(config.frameworks)} x "
        f"{counted(config.seeds, 'seed')}), {steps} env steps each{rounded}, "
        f"{counted(config.envs_per_model, 'env')} per model -> {args.out}",
        flush=True,
    )
    try:
        summary = run_study(config, args.out, resume=args.resume, progress=not args.no_progress)
    except KeyboardInterrupt as stop:
        return exit_status(stop)
    except (FileExistsError, FileNotFoundError, RuntimeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"done: {counted(summary['episodes'], 'episode')} this session, success over them "
        f"{summary['success_rate']:.3f}, "
        f"{summary['seconds']:.0f} s, logs in {summary['out']}"
    )
    if summary["mujoco_warnings"]:
        print(
            f"MuJoCo: {counted(summary['mujoco_warnings'], 'warning')} (unstable simulations, "
            f"contained: those episodes count as failed), in {summary['out']}/mujoco.log"
        )
    return 0
