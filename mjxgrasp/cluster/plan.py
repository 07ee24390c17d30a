"""A study split into Slurm array tasks: its parts, its record (RUN/study.json) and its two
batch scripts (RUN/train.sbatch, RUN/collect.sbatch).

A part is one framework x one seed range, trained by `train.py --frameworks F --first-seed S
--seeds N --out RUN/parts/F.seeds-SSS-EEE` (with `--resume` once its folder holds a run); array
task i trains part i. A model's training depends only on its framework and seed, so the parts
hold the models one run of the whole study trains: bit for bit where a task holds a
framework's whole seed range, to float rounding for a shorter range (mjxgrasp.train.parts).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shlex
import sys
from typing import Any

from mjxgrasp.data import default_suite_path
from mjxgrasp.evaluate import export

STUDY_FILE = "study.json"
TRAIN_SCRIPT = "train.sbatch"
COLLECT_SCRIPT = "collect.sbatch"
FORMAT = 1
REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
# train.py's exit codes for a stop on SIGTERM (143) or SIGINT (130), each after a checkpoint
STOPPED_CODES = (130, 143)


@dataclasses.dataclass(frozen=True)
class Part:
    """Array task `index`: `framework`, seeds `first_seed` .. `first_seed + seeds - 1`."""

    index: int
    framework: str
    first_seed: int
    seeds: int

    @property
    def name(self) -> str:
        return (
            f"{self.framework}.seeds-{self.first_seed:03d}-{self.first_seed + self.seeds - 1:03d}"
        )


def split_parts(frameworks: tuple[str, ...], seeds: int, seeds_per_task: int) -> list[Part]:
    """Each framework's seeds 0 .. `seeds` - 1 in ranges of `seeds_per_task` (the last may be
    shorter), numbered framework by framework."""
    if seeds < 1 or seeds_per_task < 1:
        raise ValueError(f"seeds and seeds per task must be >= 1, got {seeds}, {seeds_per_task}")
    ranges = [(s, min(seeds_per_task, seeds - s)) for s in range(0, seeds, seeds_per_task)]
    return [
        Part(i, framework, first, count)
        for i, (framework, (first, count)) in enumerate((f, r) for f in frameworks for r in ranges)
    ]


def parse_suite(value: str) -> dict[str, Any]:
    """An evaluation suite: 'suite' (the project's 240 cases, mjxgrasp/data/test_suite.csv), 'seed:N' (a fresh suite drawn
    from N, eval.py --suite-seed) or a case file (CSV in the format of paper_test_cases.csv).
    Returns {"name", "args"}: its folder under RUN/eval and its eval.py arguments."""
    if value == "suite":
        return {
            "name": "suite",
            "args": ["--cases", str(default_suite_path())],
        }
    match = re.fullmatch(r"seed:(\d+)", value)
    if match:
        return {"name": f"seed-{match[1]}", "args": ["--suite-seed", match[1]]}
    if value.endswith(".csv") and os.path.isfile(value):
        name = os.path.basename(value).removesuffix(".csv")
        return {"name": name, "args": ["--cases", os.path.abspath(value)]}
    raise ValueError(
        f"suite {value!r}: must be 'suite' (the project's 240 cases, mjxgrasp/data/test_suite.csv), 'seed:N' (a fresh suite "
        "drawn from seed N) or an existing case file NAME.csv"
    )


# Slurm options: a time as Slurm writes it, a memory size, a partition/account name
_TIME = re.compile(r"(\d+-)?\d+(:\d+){0,2}")
_MEMORY = re.compile(r"\d+[KMGT]?")
NAME = re.compile(r"[A-Za-z0-9_.+-]+")


def check_slurm_options(options: dict[str, Any]) -> None:
    """ValueError naming a Slurm option whose value Slurm would refuse, and what is valid."""
    if options.get("time") is not None and not _TIME.fullmatch(options["time"]):
        raise ValueError(
            f"--time {options['time']!r}: must be MINUTES, HH:MM:SS or DAYS-HH:MM:SS "
            "(e.g. 2-00:00:00)"
        )
    if options.get("mem") is not None and not _MEMORY.fullmatch(options["mem"]):
        raise ValueError(f"--mem {options['mem']!r}: must be a size such as 16G or 4000M")
    for key in ("partition", "account"):
        value = options.get(key)
        if value is not None and not NAME.fullmatch(value):
            raise ValueError(f"--{key} {value!r}: must be a name (letters, digits, _.+-)")
    for key, low in (("cpus", 1), ("gpus", 0), ("signal_s", 1)):
        value = options[key]
        if not isinstance(value, int) or value < low:
            flag = {"cpus": "--cpus-per-task", "gpus": "--gpus", "signal_s": "--signal-s"}[key]
            raise ValueError(f"{flag} must be an integer >= {low}, got {value!r}")
    for line in options.get("extra", []):
        if "\n" in line or not line.strip().startswith("--"):
            raise ValueError(
                f"--sbatch {line!r}: must be one sbatch option such as '--qos=long' "
                "(written as an #SBATCH line)"
            )


def _sbatch_lines(options: dict[str, Any], with_gpus: bool = True) -> list[str]:
    lines = []
    for key in ("partition", "account", "time"):
        if options.get(key) is not None:
            lines.append(f"--{key}={options[key]}")
    lines.append(f"--cpus-per-task={options['cpus']}")
    if options.get("mem") is not None:
        lines.append(f"--mem={options['mem']}")
    if with_gpus and options["gpus"]:
        lines.append(f"--gres=gpu:{options['gpus']}")
    lines.extend(line.strip() for line in options.get("extra", []))
    return [f"#SBATCH {line}" for line in lines]


def _quote(words: list[str]) -> str:
    return " ".join(shlex.quote(w) for w in words)


def train_script(study: dict[str, Any]) -> str:
    """The array script: task i trains part i with `train.py ... --resume`; on SIGTERM (the
    time limit's --signal, a preemption, `scancel --batch --signal=TERM`) the shell passes it on,
    train.py saves a checkpoint and exits 143 (130 on SIGINT), and the task requeues itself, to
    resume from that checkpoint when it starts again."""
    run, name = study["run"], study["name"]
    parts = "\n".join(
        "    " + shlex.quote(f"{p['framework']} {p['first_seed']} {p['seeds']}")
        for p in study["parts"]
    )
    options = study["slurm"]
    header = [
        "#!/usr/bin/env bash",
        f"# the study {name}: array task i trains part i (python -m mjxgrasp.cluster status {run})",
        f"#SBATCH --job-name={name}",
        f"#SBATCH --array=0-{len(study['parts']) - 1}",
        f"#SBATCH --output={run}/logs/train-%A_%a.out",
        "#SBATCH --open-mode=append",
        "#SBATCH --requeue",
        f"#SBATCH --signal=B:TERM@{options['signal_s']}",
        *_sbatch_lines(options),
    ]
    train = _quote([study["python"], "train.py", *study["train_args"]])
    body = f"""
set -uo pipefail
export PYTHONUNBUFFERED=1
cd {shlex.quote(study["repo"])}
# framework, first seed, seeds of each array task
parts=(
{parts}
)
read -r framework first count <<<"${{parts[$SLURM_ARRAY_TASK_ID]}}"
part=$(printf '%s.seeds-%03d-%03d' "$framework" "$first" $((first + count - 1)))
out={shlex.quote(run)}/parts/$part
# for array task 0 SLURM_JOB_ID is the array's own id: name the task by array and index
task=${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}
scontrol update JobId="$task" JobName={shlex.quote(name)}:"$part" >/dev/null 2>&1 || true
echo "$(date -u +%FT%TZ) task $task, restart ${{SLURM_RESTART_COUNT:-0}}, on $(hostname): $part"
resume=()
[[ -f $out/config.json ]] && resume=(--resume)
# Slurm signals this shell (--signal=B:TERM, scancel --batch): pass the signal on to train.py,
# then wait for its own exit code (a wait cut short by a trapped signal returns at once)
child=
stopping=
trap 'stopping=1; [[ -n $child ]] && kill -TERM "$child" 2>/dev/null' TERM
{train} --frameworks "$framework" --first-seed "$first" --seeds "$count" \\
    --out "$out" --no-progress "${{resume[@]}}" &
child=$!
[[ -n $stopping ]] && kill -TERM "$child" 2>/dev/null
while :; do
    stopping=
    wait "$child"
    code=$?
    [[ -n $stopping ]] || break
done
outcome=ended
if ((code == 143 || code == 130)); then
    # requeued unless the job itself ends: a scancel without --signal, a time limit reached, a
    # preemption (which Slurm requeues itself where the partition says so)
    state=$(scontrol show job -o "$task" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -n 1)
    [[ $state == JobState=RUNNING ]] && outcome=requeued
fi
mkdir -p {shlex.quote(run)}/tasks
echo "$code $task $outcome $(date -u +%FT%TZ)" >{shlex.quote(run)}/tasks/"$part".exit
if [[ $outcome == requeued ]]; then
    echo "$(date -u +%FT%TZ) task $task stopped with a checkpoint (exit $code): requeued"
    scontrol requeue "$task" && exit 0
elif ((code == 143 || code == 130)); then
    echo "$(date -u +%FT%TZ) task $task stopped with a checkpoint (exit $code) as the job ends" \\
        "(${{state:-JobState unknown}}): not requeued; python -m mjxgrasp.cluster rerun resumes it"
fi
exit "$code"
"""
    return "\n".join(header) + "\n" + body


def collect_script(study: dict[str, Any]) -> str:
    """The job that runs once every task has finished (--dependency=afterok on the array):
    collect the parts into the results folder, then evaluate them on each suite."""
    run, name = study["run"], study["name"]
    header = [
        "#!/usr/bin/env bash",
        f"# the study {name}: collect its parts and evaluate them",
        f"#SBATCH --job-name={name}:collect",
        f"#SBATCH --output={run}/logs/collect-%j.out",
        *_sbatch_lines(study["slurm"]),
    ]
    collect = _quote([study["python"], "-m", "mjxgrasp.cluster", "collect", run])
    body = f"""
set -euo pipefail
export PYTHONUNBUFFERED=1
cd {shlex.quote(study["repo"])}
{collect}
"""
    return "\n".join(header) + "\n" + body


def new_study(
    run: str,
    name: str,
    config: Any,
    train_args: list[str],
    seeds_per_task: int,
    suites: list[dict[str, Any]],
    slurm: dict[str, Any],
    results: str | None = None,
    python: str | None = None,
) -> dict[str, Any]:
    """The record of a study not yet submitted (what `save` writes to RUN/study.json)."""
    run = os.path.abspath(run)
    parts = split_parts(config.frameworks, config.seeds, seeds_per_task)
    return {
        "format": FORMAT,
        "name": name,
        "run": run,
        "repo": REPO,
        "python": python or sys.executable,
        "config": config.to_dict(),
        "train_args": train_args,
        "seeds_per_task": seeds_per_task,
        "parts": [dataclasses.asdict(p) for p in parts],
        "results": os.path.abspath(results) if results else os.path.join(run, "results"),
        "suites": suites,
        "slurm": slurm,
        "submissions": [],
    }


def parts_of(study: dict[str, Any]) -> list[Part]:
    return [Part(**p) for p in study["parts"]]


def part_dir(study: dict[str, Any], part: Part) -> str:
    return os.path.join(study["run"], "parts", part.name)


def save(study: dict[str, Any]) -> str:
    """Write RUN/study.json atomically; returns its path."""
    path = os.path.join(study["run"], STUDY_FILE)
    os.makedirs(study["run"], exist_ok=True)
    data = (json.dumps(study, indent=2) + "\n").encode()
    export.atomic_write(path, lambda stream: stream.write(data))
    return path


def load(run: str) -> dict[str, Any]:
    """RUN/study.json (FileNotFoundError naming the submit command where there is none)."""
    path = os.path.join(run, STUDY_FILE)
    if not os.path.isfile(path):
        raise FileNotFoundError(
            f"{run} holds no study ({STUDY_FILE}): python -m mjxgrasp.cluster submit --out {run} "
            "writes one"
        )
    with open(path) as handle:
        study = json.load(handle)
    if study.get("format") != FORMAT:
        raise ValueError(f"{path} has format {study.get('format')!r}; this code reads {FORMAT}")
    return study


def write_scripts(study: dict[str, Any]) -> tuple[str, str]:
    """RUN/train.sbatch and RUN/collect.sbatch (and RUN/logs for their output)."""
    os.makedirs(os.path.join(study["run"], "logs"), exist_ok=True)
    paths = []
    for file_name, text in (
        (TRAIN_SCRIPT, train_script(study)),
        (COLLECT_SCRIPT, collect_script(study)),
    ):
        path = os.path.join(study["run"], file_name)
        data = text.encode()
        export.atomic_write(path, lambda stream, data=data: stream.write(data))
        os.chmod(path, 0o755)
        paths.append(path)
    return paths[0], paths[1]
