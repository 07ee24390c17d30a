"""Command line of train.py: parse, build the StudyConfig (preset < config file < flags), run."""

from __future__ import annotations

import argparse
import dataclasses
import sys

from mjxgrasp.physics import BACKEND_HELP, BACKENDS
from mjxgrasp.train.frameworks import FRAMEWORKS, GROUPS
from mjxgrasp.train.study import PRESETS, StudyConfig, load_config_file, preset, run_study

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
    )
    parser.add_argument(
        "--frameworks", default="all", help="framework names or groups, comma-separated"
    )
    parser.add_argument("--seeds", type=int, default=DEFAULTS.seeds, help="models per framework")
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


def config_from_args(args: argparse.Namespace, argv: list[str]) -> StudyConfig:
    """Preset, then config file, then every flag given explicitly on the command line."""
    config = preset(args.preset) if args.preset else StudyConfig()
    if args.config:
        config = load_config_file(args.config, config)
    given = {a.split("=")[0] for a in argv if a.startswith("--")}
    overrides = {}
    for flag, field in (
        ("--frameworks", "frameworks"),
        ("--seeds", "seeds"),
        ("--steps", "steps"),
        ("--envs-per-model", "envs_per_model"),
        ("--physics", "physics"),
    ):
        if flag in given:
            overrides[field] = getattr(args, field)
    return dataclasses.replace(config, **overrides)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args, argv)
    except (ValueError, FileNotFoundError) as error:
        parser.error(str(error))
    models = len(config.frameworks) * config.seeds
    print(
        f"training {models} models ({', '.join(config.frameworks)} x {config.seeds} seeds), "
        f"{config.steps} steps each, {config.envs_per_model} env(s) per model -> {args.out}",
        flush=True,
    )
    try:
        summary = run_study(config, args.out, resume=args.resume, progress=not args.no_progress)
    except KeyboardInterrupt:
        return 130
    except (FileExistsError, FileNotFoundError, RuntimeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(
        f"done: {summary['episodes']} episodes, success {summary['success_rate']:.3f}, "
        f"{summary['seconds']:.0f} s, logs in {summary['out']}"
    )
    return 0
