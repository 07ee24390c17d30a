"""What a new user meets at the command line: --out checked before anything is built, the exit
statuses, the help texts, progress inside an evaluation, and which episodes get a GIF."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.evaluate import cli as eval_cli
from mjxgrasp.evaluate import runner
from mjxgrasp.evaluate.video import choose_episodes
from mjxgrasp.train import cli as train_cli
from mjxgrasp.train.study import StopRequested

ROOT = Path(__file__).resolve().parents[1]
SUITE = default_suite_path()


def _refused(main, argv, capsys, needle: str) -> None:
    """`main(argv)` exits 2 with one line on stderr naming the problem, having announced
    nothing on stdout."""
    assert main(argv) == 2
    said = capsys.readouterr()
    assert said.out == ""
    lines = said.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], said.err


def test_a_bad_out_is_refused_first_by_both_clis(tmp_path, capsys):
    a_file = tmp_path / "file.txt"
    a_file.write_text("not a folder")
    for main, extra in (
        (train_cli.main, ["--preset", "smoke"]),
        (eval_cli.main, ["--policy", "scripted"]),
    ):
        _refused(main, ["--out", str(a_file), *extra], capsys, "is a file, not a folder")
        _refused(main, ["--out", str(a_file / "run"), *extra], capsys, "is a file, so no folder")
        assert a_file.read_text() == "not a folder"
    # an empty name would be the working directory itself
    _refused(train_cli.main, ["--out", ""], capsys, "--out must name a folder, got ''")
    # train.py: --resume of a folder without a run, before announcing what it would train
    missing = tmp_path / "missing"
    _refused(train_cli.main, ["--out", str(missing), "--resume"], capsys, "holds no run")
    assert not missing.exists()
    # a run with a checkpoint is not trained over without --resume (and nothing is built first)
    (tmp_path / "done").mkdir()
    (tmp_path / "done" / "checkpoint.npz").write_bytes(b"")
    _refused(train_cli.main, ["--out", str(tmp_path / "done")], capsys, "pass --resume")


def test_an_unwritable_out_is_refused_with_exit_2(tmp_path):
    """A folder this user may not write in (as root: a child that drops to another uid, since
    root writes anywhere)."""
    with tempfile.TemporaryDirectory() as folder:
        os.chmod(folder, 0o555)
        script = f"""
import os, sys
from mjxgrasp.train import cli as t
from mjxgrasp.evaluate import cli as e
if os.geteuid() == 0:
    os.seteuid(65534)
for out in ({folder!r}, {folder!r} + "/run"):
    print(t.main(["--out", out, "--preset", "smoke"]), e.main(["--policy", "scripted", "--out", out]))
"""
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        done = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300
        )
        os.chmod(folder, 0o755)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["2", "2", "2", "2"], done.stdout
    errors = done.stderr.strip().splitlines()
    assert len(errors) == 4 and all(f"no permission to write in {folder}" in e for e in errors)


def test_a_negative_suite_seed_names_the_flag(capsys):
    with pytest.raises(SystemExit) as stop:
        eval_cli.main(["--policy", "scripted", "--suite-seed", "-1"])
    assert stop.value.code == 2
    assert "--suite-seed must be >= 0, got -1" in capsys.readouterr().err


def test_exit_statuses_and_help_texts():
    assert train_cli.exit_status(StopRequested("SIGTERM")) == 143
    assert train_cli.exit_status(StopRequested("SIGINT")) == 130
    assert train_cli.exit_status(KeyboardInterrupt("SIGINT again")) == 130
    text = " ".join(train_cli.build_parser().format_help().split())
    assert "143 stopped by SIGTERM" in text and "130 stopped by Ctrl-C" in text
    text = " ".join(eval_cli.build_parser().format_help().split())
    assert "given --run is built with that run's settings" in text
    assert "130 stopped by Ctrl-C" in text


def test_gifs_are_chosen_among_the_episodes_the_policy_played():
    # a reset failure (unstable, over after its first step) has the lowest return of all, and
    # an episode over at its first step too; neither is a policy's best or worst
    table = {
        "framework": np.array(["f"] * 5),
        "seed": np.zeros(5, int),
        "case_index": np.arange(5),
        "sustained_holding": np.array([0.0, 0.0, 1.0, 1.0, 0.0]),
        "episode_return": np.array([-9.0, -1.0, 3.0, 2.0, -8.0]),
        "reset_unstable": np.array([1.0, 0.0, 0.0, 0.0, 0.0]),
        "episode_length": np.array([1.0, 30.0, 30.0, 30.0, 1.0]),
    }
    chosen = choose_episodes(table, 4)
    assert [(c["case_index"], c["label"]) for c in chosen] == [
        (2, "best1-of-played"),
        (1, "worst1-of-played"),
        (3, "best2-of-played"),
    ]


def test_eval_progress_counts_models_as_their_passes_finish(capsys):
    cases = case_lib.load_cases(str(SUITE)).take(np.array([0, 90, 180]))
    groups = runner.baseline_groups("random", 3)
    seen = []
    table = runner.evaluate_groups(
        groups,
        cases,
        runner.random_policy,
        "c",
        models_per_pass=1,
        progress=True,
        on_model=seen.append,
    )
    # one call per model, from inside the group's program (three passes of one model)
    assert seen == ["random"] * 3
    assert len(table["seed"]) == 9
    assert "3/3" in capsys.readouterr().err
