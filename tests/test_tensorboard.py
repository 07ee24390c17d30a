"""TensorBoard figures from a durable record: each framework's scalars.csv and one event file
rewritten from it at every start, so a kill -9 and --resume leave the two equal."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from mjxgrasp.train.logs import ScalarBoard, read_event_scalars

ROOT = Path(__file__).resolve().parents[1]


def event_files(folder) -> list[Path]:
    return sorted(Path(folder).glob("events.out.tfevents.*"))


def assert_events_equal_csv(board: ScalarBoard, framework: str) -> list:
    """The folder holds one event file, and its scalars are the CSV's rows (float32 values)."""
    files = event_files(board.folder(framework))
    assert len(files) == 1, files
    events = read_event_scalars(str(files[0]))
    rows = [(step, tag, float(np.float32(value))) for step, tag, value, _ in board.rows(framework)]
    assert events == rows
    return rows


def test_board_cuts_back_to_the_checkpoint_and_rewrites_one_event_file(tmp_path):
    board = ScalarBoard(str(tmp_path), ["a", "b"])
    board.open(0)
    for step in (33, 66, 99):
        board.add("a", step, {"reward/total": step / 7, "sac/critic_loss": float("nan")})
        board.add("b", step, {"episodes/success": 0.5})
    board.close()
    assert_events_equal_csv(board, "a")
    # what a kill leaves: a row torn mid-write and an empty event file of an earlier writer
    with open(board.csv_path("a"), "a") as handle:
        handle.write("132,reward/to")
    (tmp_path / "tensorboard" / "a" / "events.out.tfevents.1.host").write_bytes(b"")
    board = ScalarBoard(str(tmp_path), ["a", "b"])
    board.open(66)
    board.add("a", 99, {"reward/total": 1.5})
    board.close()
    rows = assert_events_equal_csv(board, "a")
    assert rows == [
        (33, "reward/total", float(np.float32(33 / 7))),
        (66, "reward/total", float(np.float32(66 / 7))),
        (99, "reward/total", 1.5),
    ]  # the NaN loss never written
    assert [r[0] for r in assert_events_equal_csv(board, "b")] == [33, 66]
    for folder in ("a", "b"):
        assert all(f.stat().st_size > 0 for f in event_files(tmp_path / "tensorboard" / folder))
    # a start-over keeps no figure and no stale event file
    board.open(0)
    board.close()
    assert assert_events_equal_csv(board, "a") == []


CONFIG = """
frameworks = "epsdelta-none"
seeds = 1
steps = 160
learning_starts = 32
chunk_iters = 1
checkpoint_every = 2
physics = "c"
envs_per_model = 3
[sac]
gradient_steps = 1
batch_size = 16
hidden = [32, 32]
"""


def _start(args):
    return subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


def _wait_for(proc, pattern: bytes) -> bytes:
    """Read the child's output (its progress bar included) until `pattern` shows: blocking
    reads, no timing."""
    seen = b""
    while not re.search(pattern, seen):
        chunk = os.read(proc.stdout.fileno(), 4096)
        assert chunk, f"train.py ended before {pattern!r}: {seen[-2000:]!r}"
        seen += chunk
    return seen


def test_kill_9_and_resume_leave_event_files_equal_to_the_csvs_and_sigterm_exits_143(tmp_path):
    (tmp_path / "tiny.toml").write_text(CONFIG)
    out = tmp_path / "run"
    first = _start(["--config", str(tmp_path / "tiny.toml"), "--out", str(out)])
    # checkpoints every 2 chunks: once the bar reads 2/5 the first checkpoint is on disk
    _wait_for(first, rb"\b2/5\b")
    first.kill()
    first.wait(timeout=60)
    assert first.returncode == -signal.SIGKILL
    assert (out / "checkpoint.npz").is_file()
    assert (out / "mujoco.log").is_file()  # written, if empty, in every run folder
    board = ScalarBoard(str(out), ["epsdelta-none"])
    assert_events_equal_csv(board, "epsdelta-none")

    # the resume rewrites the event file from the CSV cut back to the checkpoint; a SIGTERM
    # once it says so stops it before its first chunk (no compile), with status 143
    second = _start(["--out", str(out), "--resume"])
    seen = _wait_for(second, rb"compiling the training step")
    second.send_signal(signal.SIGTERM)
    seen += second.stdout.read()
    assert second.wait(timeout=300) == 143, seen[-2000:]
    done = int(re.search(rb"interrupted: checkpoint of iteration (\d+)/5", seen).group(1))
    assert done >= 2
    rows = assert_events_equal_csv(board, "epsdelta-none")
    steps = sorted({r[0] for r in rows})
    assert steps == [steps[0] * k for k in range(1, done + 1)], (steps, done)
    tags = [r[1] for r in rows if r[0] == steps[-1]]
    assert len(tags) == len(set(tags)) and "reward/total" in tags
