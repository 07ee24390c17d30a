"""Command line of mjxgrasp.cluster: submit a study as a Slurm job array, follow it, rerun its
failed parts, collect and evaluate it; and a one-node cluster on this machine (docs/cluster.md).

    python -m mjxgrasp.cluster submit --out RUN --config FILE --frameworks all --seeds 40 \\
        --seeds-per-task 10 [--suite suite --suite seed:N ...] [--partition P --time 2-00:00:00 \\
        --cpus-per-task 4 --mem 16G --gpus 1 --sbatch=--qos=long ...] [--dry-run]
    python -m mjxgrasp.cluster status RUN
    python -m mjxgrasp.cluster rerun RUN [--parts NAME,...]
    python -m mjxgrasp.cluster collect RUN [--no-eval]
    python -m mjxgrasp.cluster local start|stop DIR
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import time
from typing import Any

from mjxgrasp.cluster import plan, slurm
from mjxgrasp.text import counted

# Slurm's job states, as a part's state
_RUNNING = {"RUNNING", "CONFIGURING", "COMPLETING", "STAGE_OUT", "SIGNALING", "RESIZING"}
_REQUEUED = {"REQUEUED", "REQUEUE_FED", "REQUEUE_HOLD", "RESV_DEL_HOLD"}
_WAITING = {"PENDING", "SUSPENDED"}
STATES = ("pending", "running", "requeued", "done", "failed", "not submitted")


def _study_config(study: dict[str, Any]):
    from mjxgrasp.train.config import config_from_saved

    return config_from_saved(study["config"])


def _part_config(config, part: plan.Part):
    return dataclasses.replace(
        config, frameworks=(part.framework,), first_seed=part.first_seed, seeds=part.seeds
    )


def _exit_record(study: dict[str, Any], part: plan.Part) -> tuple[int, bool] | None:
    """(exit code, whether the task requeued itself) of the part's last task to end, from
    RUN/tasks/NAME.exit (train.sbatch writes it)."""
    path = os.path.join(study["run"], "tasks", f"{part.name}.exit")
    try:
        with open(path) as handle:
            code, _, then = handle.read().split()[:3]
        return int(code), then == "requeued"
    except (FileNotFoundError, ValueError):
        return None


def part_states(study: dict[str, Any]) -> list[dict[str, Any]]:
    """Per part: {"part", "task", "state" (one of STATES), "iterations", "total", "detail"}.
    The state comes from Slurm (scontrol, sacct) where it knows the part's task, otherwise
    from the run folder: finished, or what its last task's exit code says."""
    from mjxgrasp.train.parts import progress

    config = _study_config(study)
    latest: dict[int, str] = {}
    for submission in study["submissions"]:
        for index in submission["tasks"]:
            latest[index] = submission["array"]
    queues: dict[str, dict[int, dict[str, Any]]] = {}
    rows = []
    for part in plan.parts_of(study):
        folder = plan.part_dir(study, part)
        done, total = progress(folder, _part_config(config, part))
        array = latest.get(part.index)
        task = f"{array}_{part.index}" if array else "-"
        record = None
        if array is not None:
            if array not in queues:
                queues[array] = slurm.array_tasks(array)
            record = queues[array].get(part.index)
        finished = done == total
        ended = _exit_record(study, part)
        if record is not None:
            state, detail = _from_slurm(record, finished)
        elif finished:
            state, detail = "done", "run folder"
        elif array is None:
            state, detail = "not submitted", ""
        elif ended is not None and ended[1]:
            state, detail = "requeued", f"stopped with a checkpoint (exit {ended[0]})"
        elif ended is not None:
            state, detail = "failed", f"exit {ended[0]}"
        elif slurm.available():
            state, detail = "failed", "not in Slurm's queue, unfinished"
        else:
            state, detail = ("running" if done else "pending"), "run folder (no Slurm here)"
        rows.append(
            {
                "part": part.name,
                "index": part.index,
                "task": task,
                "state": state,
                "iterations": done,
                "total": total,
                "detail": detail,
            }
        )
    return rows


def _from_slurm(record: dict[str, Any], finished: bool) -> tuple[str, str]:
    slurm_state, reason = record["state"], record["reason"]
    restarts = record["restarts"]
    detail = slurm_state + (f" ({reason})" if reason not in ("None", "") else "")
    if restarts:
        detail += f", {counted(restarts, 'restart')}"
    if slurm_state in _RUNNING:
        return "running", detail
    if slurm_state in _REQUEUED or (slurm_state in _WAITING and restarts):
        return "requeued", detail
    if slurm_state in _WAITING:
        return "pending", detail
    if slurm_state == "COMPLETED" and finished:
        return "done", detail
    if record["exit"]:
        detail += f", exit {record['exit']}"
    return "failed", detail


def rerun_command(study: dict[str, Any], names: list[str]) -> str:
    return f"python -m mjxgrasp.cluster rerun {study['run']} --parts {','.join(names)}"


def print_status(study: dict[str, Any], rows: list[dict[str, Any]]) -> None:
    config = _study_config(study)
    print(
        f"study {study['name']}: {counted(len(rows), 'part')} ({', '.join(config.frameworks)} x "
        f"{counted(config.seeds, 'seed')}, {study['seeds_per_task']} per task) in {study['run']}"
    )
    if study["submissions"]:
        last = study["submissions"][-1]
        collect = last.get("collect")
        if collect is None:
            print(
                "collect job: not submitted (python -m mjxgrasp.cluster collect "
                f"{study['run']} once every part is done)"
            )
        else:
            state = slurm.job_state(collect)
            shown = f"{state[0]} ({state[1]})" if state else "not known to Slurm"
            print(f"collect job {collect}: {shown}")
    width = max(len(row["part"]) for row in rows)
    print(f"{'part':<{width}}  {'task':<10} {'state':<13} {'iterations':<10} detail")
    for row in rows:
        iterations = f"{row['iterations']}/{row['total']}"
        print(
            f"{row['part']:<{width}}  {row['task']:<10} {row['state']:<13} {iterations:<10} "
            f"{row['detail']}"
        )
    counts = {state: sum(row["state"] == state for row in rows) for state in STATES}
    print(", ".join(f"{n} {state}" for state, n in counts.items() if n))
    failed = [row for row in rows if row["state"] == "failed"]
    if failed:
        logs = os.path.join(study["run"], "logs", "train-<task>.out")
        print(f"failed: {' '.join(row['part'] for row in failed)} (their logs: {logs})")
        print(f"rerun them: {rerun_command(study, [row['part'] for row in failed])}")
    elif counts["done"] == len(rows):
        print(f"every part is done: python -m mjxgrasp.cluster collect {study['run']}")


def _submit(study: dict[str, Any], tasks: list[int], after: list[str]) -> dict[str, Any]:
    """Submit the array (only `tasks`) and the collect job after it and the tasks in `after`."""
    train = os.path.join(study["run"], plan.TRAIN_SCRIPT)
    every = list(range(len(study["parts"])))
    array_args = [] if tasks == every else [f"--array={','.join(map(str, tasks))}"]
    array = slurm.sbatch(train, array_args)
    submission = {
        "array": array,
        "tasks": tasks,
        "collect": None,
        "submitted": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    study["submissions"].append(submission)
    plan.save(study)  # the array is recorded even if the collect job cannot be submitted
    dependency = ":".join([array, *after])
    submission["collect"] = slurm.sbatch(
        os.path.join(study["run"], plan.COLLECT_SCRIPT), [f"--dependency=afterok:{dependency}"]
    )
    plan.save(study)
    return submission


def cmd_submit(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from mjxgrasp.train.config import StudyConfig, load_config_file, preset

    run = os.path.abspath(args.out)
    if os.path.isfile(os.path.join(run, plan.STUDY_FILE)):
        old = plan.load(run)
        if old["submissions"]:
            parser.error(
                f"{run} already holds the submitted study {old['name']!r}: follow it with "
                f"`python -m mjxgrasp.cluster status {run}` (rerun for its failed parts), or "
                "choose another --out"
            )
    try:
        config = preset(args.preset) if args.preset else StudyConfig()
        if args.config:
            config = load_config_file(args.config, config)
        overrides = {}
        if args.frameworks is not None:
            overrides["frameworks"] = args.frameworks
        if args.seeds is not None:
            overrides["seeds"] = args.seeds
        config = dataclasses.replace(config, **overrides)
        if config.first_seed != 0:
            raise ValueError(
                f"first_seed = {config.first_seed}: a study submitted here holds seeds 0 .. "
                "seeds - 1 (its parts split them); leave first_seed out"
            )
        if args.seeds_per_task < 1:
            raise ValueError(f"--seeds-per-task must be >= 1, got {args.seeds_per_task}")
        suites = [] if args.no_eval else [plan.parse_suite(s) for s in args.suite or ["suite"]]
        names = [s["name"] for s in suites]
        if len(set(names)) != len(names):
            raise ValueError(f"--suite given twice for the same evaluation folder: {names}")
        options = {
            "partition": args.partition,
            "account": args.account,
            "time": args.time,
            "cpus": args.cpus_per_task,
            "mem": args.mem,
            "gpus": args.gpus,
            "signal_s": args.signal_s,
            "extra": list(args.sbatch or []),
        }
        plan.check_slurm_options(options)
        name = args.name or os.path.basename(run)
        if not plan.NAME.fullmatch(name):
            raise ValueError(f"--name {name!r}: must be letters, digits and _.+- only")
    except (ValueError, FileNotFoundError) as error:
        parser.error(str(error))
    train_args = ["--preset", args.preset] if args.preset else []
    os.makedirs(run, exist_ok=True)
    if args.config:
        copied = os.path.join(run, "config.toml")
        if os.path.abspath(args.config) != copied:
            shutil.copyfile(args.config, copied)
        train_args += ["--config", copied]
    study = plan.new_study(
        run,
        name,
        config,
        train_args,
        args.seeds_per_task,
        suites,
        options,
        results=args.results,
        python=args.python,
    )
    train, collect = plan.write_scripts(study)
    plan.save(study)
    parts = plan.parts_of(study)
    print(
        f"study {name}: {counted(len(parts), 'part')} ({', '.join(config.frameworks)} x "
        f"{counted(config.seeds, 'seed')}, {args.seeds_per_task} per task) -> {run}"
    )
    if args.dry_run:
        print(f"wrote {train} and {collect}; submit them with")
        print(f"  sbatch {train}")
        print(f"  sbatch --dependency=afterok:<the array's job id> {collect}")
        print(f"or: python -m mjxgrasp.cluster submit --out {run} (the same options)")
        return 0
    try:
        submission = _submit(study, [p.index for p in parts], [])
    except slurm.SlurmError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(
        f"submitted array job {submission['array']} ({counted(len(parts), 'task')}) and collect "
        f"job {submission['collect']} after it; follow them with "
        f"python -m mjxgrasp.cluster status {run}"
    )
    return 0


def cmd_rerun(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    study = plan.load(args.run)
    rows = part_states(study)
    by_name = {row["part"]: row for row in rows}
    if args.parts:
        names = [n.strip() for n in args.parts.split(",") if n.strip()]
        unknown = [n for n in names if n not in by_name]
        if unknown:
            parser.error(f"no part {unknown[0]!r} in {args.run}; its parts: {' '.join(by_name)}")
        busy = [n for n in names if by_name[n]["state"] in ("pending", "running", "requeued")]
        if busy:
            parser.error(
                f"{', '.join(busy)} still in Slurm's queue ({by_name[busy[0]]['state']}): "
                "rerun a part once it has failed"
            )
    else:
        names = [row["part"] for row in rows if row["state"] == "failed"]
        if not names:
            print(f"no failed part in {args.run}; nothing to rerun")
            return 0
    tasks = sorted(by_name[n]["index"] for n in names)
    after = [
        row["task"]
        for row in rows
        if row["state"] in ("pending", "running", "requeued") and row["index"] not in tasks
    ]
    last = study["submissions"][-1] if study["submissions"] else None
    try:
        waiting = slurm.job_state(last["collect"]) if last and last.get("collect") else None
        if waiting:
            state = waiting[0]
            if state in _WAITING:
                slurm.scancel(last["collect"])
                print(
                    f"cancelled the collect job {last['collect']} (it waited on the failed tasks)"
                )
        submission = _submit(study, tasks, after)
    except slurm.SlurmError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(
        f"resubmitted {' '.join(names)} as array job {submission['array']} (tasks "
        f"{','.join(map(str, tasks))}; each resumes from its checkpoint), collect job "
        f"{submission['collect']} after it"
    )
    return 0


def collect_study(study: dict[str, Any], evaluate: bool = True) -> list[str]:
    """Collect every part into the study's results folder (mjxgrasp.train.parts.collect), then
    evaluate the collected actors on each suite (RUN/eval/NAME). Refuses, before anything is
    written, parts that are missing, unfinished or trained with other settings than the
    study's, naming each. Returns the evaluation folders."""
    from mjxgrasp.train import parts as parts_lib
    from mjxgrasp.train.config import first_difference, load_run_config

    config = _study_config(study)
    problems = []
    for part in plan.parts_of(study):
        folder = plan.part_dir(study, part)
        if not os.path.isfile(os.path.join(folder, "config.json")):
            problems.append(f"{part.name} is missing (no run in {folder})")
            continue
        wanted = _part_config(config, part)
        theirs = load_run_config(folder)
        difference = first_difference(wanted.fingerprinted(), theirs.fingerprinted())
        if difference:
            where, ours, other = difference
            problems.append(
                f"{part.name} was trained with other settings: {where} = {other!r}, the study "
                f"has {ours!r}"
            )
            continue
        done, total = parts_lib.progress(folder, theirs)
        if done != total:
            problems.append(f"{part.name} is unfinished ({done} of {total} iterations)")
    if problems:
        raise ValueError(
            f"cannot collect the study {study['name']}: {'; '.join(problems)} "
            f"(python -m mjxgrasp.cluster status {study['run']})"
        )
    results = study["results"]
    for part in plan.parts_of(study):
        summary = parts_lib.collect(plan.part_dir(study, part), results)
        print(f"collected {part.name} ({summary['iterations']} iterations) into {results}")
    if not evaluate:
        return []
    from mjxgrasp.evaluate import cli as eval_cli

    outs = []
    for suite in study["suites"]:
        out = os.path.join(study["run"], "eval", suite["name"])
        actors = os.path.join(results, parts_lib.ACTORS)
        argv = ["--actors", actors, *suite["args"], "--out", out, "--force", "--no-progress"]
        code = eval_cli.main(argv)
        if code:
            raise RuntimeError(f"eval.py {' '.join(argv)} exited {code}")
        outs.append(out)
    return outs


def cmd_collect(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    study = plan.load(args.run)
    try:
        outs = collect_study(study, evaluate=not args.no_eval)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for out in outs:
        print(f"evaluated: {out}")
    return 0


def cmd_status(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    study = plan.load(args.run)
    print_status(study, part_states(study))
    return 0


def cmd_local(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from mjxgrasp.cluster.local import LocalCluster, missing_programs

    cluster = LocalCluster(args.dir)
    if args.action == "stop":
        cluster.stop()
        print(f"stopped the cluster in {cluster.folder}")
        return 0
    missing = missing_programs()
    if missing:
        print(
            f"error: {', '.join(missing)} not installed: bash scripts/setup.sh --slurm installs "
            "slurm-wlm and munge",
            file=sys.stderr,
        )
        return 2
    try:
        cluster.start()
    except RuntimeError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(f"a one-node cluster runs in {cluster.folder}; for its commands:")
    print(f"export SLURM_CONF={cluster.conf}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.cluster",
        allow_abbrev=False,
        description="A study as a Slurm job array: submit, status, rerun, collect (docs/cluster.md).",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    submit = commands.add_parser(
        "submit",
        allow_abbrev=False,
        help="write the study's two batch scripts and submit them",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    submit.add_argument("--out", required=True, help="the study's folder (runs/NAME)")
    submit.add_argument("--name", default=None, help="job name; None means the folder's name")
    submit.add_argument("--config", default=None, help="TOML file (configs/NAME.toml)")
    submit.add_argument("--preset", default=None, help="named settings (as train.py's)")
    submit.add_argument("--frameworks", default=None, help="None means the config's")
    submit.add_argument("--seeds", type=int, default=None, help="None means the config's")
    submit.add_argument(
        "--seeds-per-task", type=int, default=10, help="models of one framework per task"
    )
    submit.add_argument(
        "--suite",
        action="append",
        default=None,
        help="evaluate on: suite (the project's 240 cases), seed:N (a fresh suite from seed N) "
        "or a case file; repeatable; None means suite",
    )
    submit.add_argument("--no-eval", action="store_true", help="collect only")
    submit.add_argument("--results", default=None, help="results folder; None means RUN/results")
    submit.add_argument("--partition", default=None)
    submit.add_argument("--account", default=None)
    submit.add_argument("--time", default=None, help="time limit per task, e.g. 2-00:00:00")
    submit.add_argument("--cpus-per-task", type=int, default=4)
    submit.add_argument("--mem", default="16G", help="memory per task")
    submit.add_argument("--gpus", type=int, default=0, help="GPUs per task (--gres=gpu:N)")
    submit.add_argument(
        "--signal-s",
        type=int,
        default=300,
        help="SIGTERM this long before the time limit (a chunk and a checkpoint must fit)",
    )
    submit.add_argument(
        "--sbatch",
        action="append",
        default=None,
        help="an extra sbatch option, e.g. --sbatch=--qos=long",
    )
    submit.add_argument("--python", default=None, help="the nodes' python; None means this one")
    submit.add_argument("--dry-run", action="store_true", help="write the scripts only")
    status = commands.add_parser("status", help="every part's state and iterations")
    status.add_argument("run")
    rerun = commands.add_parser("rerun", allow_abbrev=False, help="resubmit failed parts")
    rerun.add_argument("run")
    rerun.add_argument("--parts", default=None, help="part names; None means the failed ones")
    collect = commands.add_parser("collect", allow_abbrev=False, help="collect and evaluate")
    collect.add_argument("run")
    collect.add_argument("--no-eval", action="store_true", help="collect only")
    local = commands.add_parser("local", help="a one-node cluster on this machine")
    local.add_argument("action", choices=("start", "stop"))
    local.add_argument("dir", help="its folder (config, state, logs)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    command = {
        "submit": cmd_submit,
        "status": cmd_status,
        "rerun": cmd_rerun,
        "collect": cmd_collect,
        "local": cmd_local,
    }[args.command]
    try:
        return command(args, parser)
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
