"""A study trained in parts: one run per framework (train.py --frameworks X), or per framework and
seed range (--first-seed S --seeds N), each collected into one results folder when it finishes.

A model's training depends only on its framework and seed, so the parts hold the same models as
one run of the whole study: bit for bit for a framework's whole seed range, to float rounding for
a seed range trained apart (a batch of another size rounds differently: tests/test_study.py).
A part's checkpoint (hundreds of MB with its replay buffers) stays on the machine that trained
it; what `collect` keeps is what the study's evaluation and report need, small enough to commit
(the actors in float16, one file per framework: each model's action within
`pack.FLOAT16_ACTION_TOLERANCE` of the trained one, checked as it is stored):

    RESULTS/actors/<framework>.npz                      the actors in float16 (evaluate.pack; eval.py --actors)
    RESULTS/training/logs/<framework>/seed_NNN.csv.gz   episode logs (evaluate.plots.training_curves)
    RESULTS/training/tensorboard/<part>/                the run's TensorBoard event file
    RESULTS/training/runs/<part>.json                   the run's config.json and iterations done

where <part> is the framework for a run from seed 0, <framework>.seeds-SSS-EEE for a later range.

Command line::

    python -m mjxgrasp.train.parts collect RUN RESULTS
    python -m mjxgrasp.train.parts status RESULTS --frameworks all --seeds 40
    python -m mjxgrasp.train.parts curves RESULTS OUT.png   # the collected parts' training curves
"""

from __future__ import annotations

import argparse
import gzip
import json
import os
import re
import shutil
import sys
from typing import Any

from mjxgrasp.evaluate import export, pack
from mjxgrasp.train.checkpoint import load_meta
from mjxgrasp.train.config import (
    StudyConfig,
    config_from_saved,
    first_difference,
    load_run_config,
)
from mjxgrasp.train.frameworks import parse_frameworks
from mjxgrasp.train.logs import SCALARS_FILE
from mjxgrasp.train.study import CHECKPOINT

ACTORS = "actors"
TRAINING = "training"
_LOG_FILE = re.compile(r"seed_(\d+)\.csv")


def _write_file(path: str, data: bytes) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    export.atomic_write(path, lambda stream: stream.write(data))


def record_name(framework: str, config: StudyConfig) -> str:
    """The name a part's framework is recorded under: `<framework>` for a run from seed 0,
    `<framework>.seeds-SSS-EEE` for a later seed range trained apart (a framework's 40 models in
    two runs of 20 fit a session each, where one of 40 does not)."""
    if config.first_seed == 0:
        return framework
    last = config.first_seed + config.seeds - 1
    return f"{framework}.seeds-{config.first_seed:03d}-{last:03d}"


def _seed_range(config: StudyConfig) -> range:
    return range(config.first_seed, config.first_seed + config.seeds)


def _describe(seeds: range) -> str:
    return f"seeds {seeds.start}-{seeds.stop - 1}"


def _part_records(results_dir: str) -> dict[str, dict[str, dict[str, Any]]]:
    """framework -> {record name: its collected run's record} (RESULTS/training/runs/*.json)."""
    folder = os.path.join(results_dir, TRAINING, "runs")
    records: dict[str, dict[str, dict[str, Any]]] = {}
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        if name.endswith(".json"):
            with open(os.path.join(folder, name)) as handle:
                record = json.load(handle)
            stem = name.removesuffix(".json")
            records.setdefault(stem.split(".")[0], {})[stem] = record
    return records


def _settings_apart_from_frameworks(config: StudyConfig) -> dict[str, Any]:
    """What every part of one study shares: all but its frameworks and its seed range."""
    settings = config.fingerprinted()
    for name in ("frameworks", "seeds", "first_seed"):
        settings.pop(name, None)
    return settings


def progress(run_dir: str, config: StudyConfig | None = None) -> tuple[int, int]:
    """(iterations its checkpoint holds, 0 without one; iterations the run trains) of the
    run in `run_dir` (its config.json, or `config` where given)."""
    config = config or load_run_config(run_dir)
    checkpoint = os.path.join(run_dir, CHECKPOINT)
    done = int(load_meta(checkpoint)["iterations_done"]) if os.path.isfile(checkpoint) else 0
    return done, config.train_config().num_iters


def collect(run_dir: str, results_dir: str) -> dict[str, Any]:
    """Copy a finished part's actors, logs, TensorBoard scalars and config into `results_dir`.

    A part is one run of some frameworks over a seed range; a framework may be collected from
    several runs of disjoint seed ranges (train.py --first-seed), which `status` joins.
    Raises FileNotFoundError for a run without config.json or checkpoint, ValueError for a part
    trained with other settings than the parts already collected (naming a setting that
    differs; only the frameworks and seed ranges may differ), for a seed range overlapping one
    already collected for the same framework, and for a run that has not finished (naming its
    progress and how to continue it). Every file is written atomically; collecting a part again
    replaces its files. Returns {"frameworks", "seeds", "first_seed", "iterations", "files"}.
    """
    config = load_run_config(run_dir)
    mine = _settings_apart_from_frameworks(config)
    my_seeds = _seed_range(config)
    others: dict[str, list[int]] = {}
    for framework, records in _part_records(results_dir).items():
        for name, record in records.items():
            other = config_from_saved(record["config"])
            mine_too = framework in config.frameworks
            if mine_too and name == record_name(framework, config):
                continue
            difference = first_difference(_settings_apart_from_frameworks(other), mine)
            if difference:
                where, theirs, ours = difference
                raise ValueError(
                    f"{run_dir} was trained with other settings than the part {name!r} already "
                    f"in {results_dir}: {where} ({theirs!r} vs {ours!r}); collect it into "
                    "another results folder"
                )
            if not mine_too:
                continue
            their_seeds = _seed_range(other)
            if set(their_seeds) & set(my_seeds):
                raise ValueError(
                    f"{run_dir} trained {framework} {_describe(my_seeds)}, which overlap "
                    f"{_describe(their_seeds)} already collected in {results_dir} as {name!r}; "
                    "a framework's parts must hold disjoint seed ranges"
                )
            others.setdefault(framework, []).extend(their_seeds)
    if not os.path.isfile(os.path.join(run_dir, CHECKPOINT)):
        raise FileNotFoundError(f"{run_dir} has no {CHECKPOINT}: it has not trained yet")
    done, total = progress(run_dir, config)
    if done != total:
        raise ValueError(
            f"{run_dir} has not finished: {done} of {total} iterations; continue it with "
            f"`python train.py --out {run_dir} --resume`, then collect it"
        )
    models = export.actor_models(export.load_run_actors(run_dir), export.run_metadata(run_dir))
    files = [
        pack.add_models(
            os.path.join(results_dir, ACTORS), framework, entries, others.get(framework, ())
        )
        for framework, entries in models.items()
    ]
    training = os.path.join(results_dir, TRAINING)
    with open(os.path.join(run_dir, "config.json")) as handle:
        saved = json.load(handle)
    for framework in config.frameworks:
        name = record_name(framework, config)
        logs = os.path.join(run_dir, "logs", framework)
        for log_name in sorted(os.listdir(logs)):
            if _LOG_FILE.fullmatch(log_name):
                with open(os.path.join(logs, log_name), "rb") as handle:
                    # mtime 0: the same log gives the same bytes (no churn in version control)
                    data = gzip.compress(handle.read(), mtime=0)
                target = os.path.join(training, "logs", framework, log_name + ".gz")
                _write_file(target, data)
                files.append(target)
        board = os.path.join(run_dir, "tensorboard", framework)
        if os.path.isdir(board):
            target = os.path.join(training, "tensorboard", name)
            shutil.rmtree(target, ignore_errors=True)
            # the event file only: the run's scalars.csv holds the same figures (the record
            # a resume cuts back to), which a finished part no longer needs
            shutil.copytree(board, target, ignore=shutil.ignore_patterns(SCALARS_FILE))
            files.append(target)
        record = {**saved, "iterations_done": done, "source_run": os.path.abspath(run_dir)}
        target = os.path.join(training, "runs", f"{name}.json")
        _write_file(target, (json.dumps(record, indent=2) + "\n").encode())
        files.append(target)
    return {
        "frameworks": list(config.frameworks),
        "seeds": config.seeds,
        "first_seed": config.first_seed,
        "iterations": done,
        "files": files,
    }


def collected_seeds(results_dir: str) -> dict[str, list[int]]:
    """framework -> the seeds its collected parts hold, sorted."""
    return {
        framework: sorted(
            seed
            for record in records.values()
            for seed in _seed_range(config_from_saved(record["config"]))
        )
        for framework, records in _part_records(results_dir).items()
    }


def status(results_dir: str, frameworks: str = "all", seeds: int = 40) -> dict[str, list[str]]:
    """Which of `frameworks` have collected parts holding exactly seeds 0 .. `seeds` - 1 in
    `results_dir`: {"collected": [...], "missing": [...], "other_seeds": [...]} (other_seeds:
    some parts, but not that range, e.g. one of two seed ranges)."""
    held = collected_seeds(results_dir)
    out: dict[str, list[str]] = {"collected": [], "missing": [], "other_seeds": []}
    for framework in parse_frameworks(frameworks):
        if framework not in held:
            out["missing"].append(framework)
        elif held[framework] != list(range(seeds)):
            out["other_seeds"].append(framework)
        else:
            out["collected"].append(framework)
    return out


def _seed_list(seeds: list[int]) -> str:
    """[0, 1, 2, 5] -> 'seeds 0-2,5'."""
    runs: list[list[int]] = []
    for seed in seeds:
        if runs and seed == runs[-1][1] + 1:
            runs[-1][1] = seed
        else:
            runs.append([seed, seed])
    return "seeds " + ",".join(f"{a}-{b}" if a != b else f"{a}" for a, b in runs)


def main(argv: list[str] | None = None) -> int:
    """Command line: `collect RUN RESULTS`, `status RESULTS` or `curves RESULTS OUT.png`."""
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.train.parts", description=__doc__.split("\n")[0]
    )
    commands = parser.add_subparsers(dest="command", required=True)
    collect_parser = commands.add_parser("collect", help="collect a finished part")
    collect_parser.add_argument("run_dir", help="the part's training run folder")
    collect_parser.add_argument("results_dir", help="the study's results folder")
    status_parser = commands.add_parser("status", help="which parts are collected")
    status_parser.add_argument("results_dir")
    status_parser.add_argument("--frameworks", default="all")
    status_parser.add_argument("--seeds", type=int, default=40)
    status_parser.add_argument(
        "--complete",
        action="store_true",
        help="exit 1 unless every framework is collected with --seeds seeds",
    )
    curves_parser = commands.add_parser("curves", help="plot the collected training curves")
    curves_parser.add_argument("results_dir")
    curves_parser.add_argument("png", help="the PNG to write")
    args = parser.parse_args(argv)
    try:
        if args.command == "collect":
            summary = collect(args.run_dir, args.results_dir)
            first, count = summary["first_seed"], summary["seeds"]
            print(
                f"collected {', '.join(summary['frameworks'])} "
                f"({_describe(range(first, first + count))}, {summary['iterations']} "
                f"iterations) into {args.results_dir}"
            )
        elif args.command == "curves":
            from mjxgrasp.evaluate.plots import plot_training_curves

            path = plot_training_curves(os.path.join(args.results_dir, TRAINING), args.png)
            print(f"wrote {path}")
        else:
            found = status(args.results_dir, args.frameworks, args.seeds)
            held = collected_seeds(args.results_dir)
            for key, names in found.items():
                if key == "other_seeds":
                    names = [f"{n} ({_seed_list(held[n])})" for n in names]
                print(f"{key}: {' '.join(names) if names else '-'}")
            if args.complete and (found["missing"] or found["other_seeds"]):
                print(
                    f"error: the study is not complete: {args.frameworks} x {args.seeds} seeds "
                    f"wanted, missing {found['missing'] + found['other_seeds']}",
                    file=sys.stderr,
                )
                return 1
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
