"""Slurm's client commands, as the cluster commands use them: submit a script, read the state
of an array's tasks (scontrol, then sacct where the controller has forgotten the job and
accounting is on), cancel a job. Every command runs with a time limit; a missing command or
one that fails reads as "Slurm does not know" (None or {}), so `status` falls back on the run
folders."""

from __future__ import annotations

import re
import shutil
import subprocess
from typing import Any

_FIELD = re.compile(r"(\w+)=(\S*)")


class SlurmError(RuntimeError):
    """A Slurm command that had to succeed (sbatch, scancel) failed; the message is its own."""


def available() -> bool:
    return shutil.which("sbatch") is not None


def _run(argv: list[str], timeout_s: float = 60.0) -> subprocess.CompletedProcess | None:
    if shutil.which(argv[0]) is None:
        return None
    try:
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        return None


def sbatch(script: str, args: list[str] = ()) -> str:
    """Submit `script` (sbatch --parsable, `args` before it); returns the job id."""
    if not available():
        raise SlurmError("sbatch is not installed here: run this on the cluster's login node")
    done = _run(["sbatch", "--parsable", *args, script])
    if done is None or done.returncode != 0:
        why = "timed out" if done is None else (done.stderr.strip() or f"exit {done.returncode}")
        raise SlurmError(f"sbatch {' '.join([*args, script])}: {why}")
    return done.stdout.strip().split(";")[0]


def scancel(job: str, args: list[str] = ()) -> None:
    done = _run(["scancel", *args, job])
    if done is None or done.returncode != 0:
        why = "timed out" if done is None else (done.stderr.strip() or f"exit {done.returncode}")
        raise SlurmError(f"scancel {' '.join([*args, job])}: {why}")


def _task_ids(spec: str) -> list[int]:
    """'3', '0-3', '0,2-5%2' -> the array task ids."""
    ids: list[int] = []
    for item in spec.split("%")[0].split(","):
        if "-" in item:
            low, high = item.split("-")
            ids.extend(range(int(low), int(high) + 1))
        elif item:
            ids.append(int(item))
    return ids


def job_records(job: str) -> list[dict[str, str]]:
    """`scontrol show job -o JOB`: one dict of fields per record ([] where Slurm has none)."""
    done = _run(["scontrol", "show", "job", "-o", job])
    if done is None or done.returncode != 0:
        return []
    return [dict(_FIELD.findall(line)) for line in done.stdout.splitlines() if "JobId=" in line]


def _accounting(job: str) -> list[dict[str, str]]:
    """sacct's record of each job or array task of JOB (its last attempt), in scontrol's field
    names; [] where accounting is off."""
    done = _run(["sacct", "-n", "-P", "-X", "-j", job, "--format=JobID,State,ExitCode"])
    if done is None or done.returncode != 0:
        return []
    records = []
    for line in done.stdout.splitlines():
        fields = line.split("|")
        if len(fields) != 3:
            continue
        record = {
            "JobId": fields[0],
            "JobState": fields[1].split()[0] if fields[1] else "UNKNOWN",
            "ExitCode": fields[2],
        }
        if "_" in fields[0]:
            record["ArrayJobId"], task = fields[0].split("_", 1)
            record["ArrayTaskId"] = task.strip("[]")
        records.append(record)
    return records


def array_tasks(array: str) -> dict[int, dict[str, Any]]:
    """task id -> {"state" (Slurm's, e.g. PENDING, RUNNING, COMPLETED, FAILED), "reason",
    "restarts", "exit", "name"} for the tasks of the array job `array` Slurm still knows."""
    records = job_records(array) or _accounting(array)
    tasks: dict[int, dict[str, Any]] = {}
    for record in records:
        if record.get("ArrayJobId") != array or "ArrayTaskId" not in record:
            continue
        for task in _task_ids(record["ArrayTaskId"]):
            tasks[task] = {
                "state": record.get("JobState", "UNKNOWN"),
                "reason": record.get("Reason", "None"),
                "restarts": int(record.get("Restarts", "0") or 0),
                "exit": record.get("ExitCode", ""),
                "name": record.get("JobName", ""),
            }
    return tasks


def job_state(job: str) -> tuple[str, str] | None:
    """(state, reason) of a plain job, None where Slurm does not know it."""
    for record in job_records(job):
        if record.get("JobId") == job:
            return record.get("JobState", "UNKNOWN"), record.get("Reason", "None")
    for record in _accounting(job):
        if record["JobId"] == job:
            return record["JobState"], "None"
    return None
