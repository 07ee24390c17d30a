"""mjxgrasp.cluster against a real Slurm: a one-node cluster (munged, slurmctld, slurmd) started
here from a generated config, a tiny study submitted as a job array, one task failed and rerun,
one stopped by SIGTERM and requeued, the collected models equal to one process's run, and the
dependent job's evaluation. Skipped only where slurm-wlm and munge are not installed
(bash scripts/setup.sh --slurm installs them; CI does)."""

import json
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from mjxgrasp.cluster import cli, plan, slurm
from mjxgrasp.cluster.local import LocalCluster, missing_programs
from mjxgrasp.data import default_suite_path

REPO = plan.REPO
# 2 frameworks x 2 seeds, 4 iterations of one chunk each and a checkpoint after every chunk: the
# smallest study that can be stopped mid-run and still has chunks left to resume
TINY = """
frameworks = "epsdelta-full,epsdelta-none"
seeds = 2
steps = 132
learning_starts = 32
chunk_iters = 1
checkpoint_every = 1
physics = "c"
[sac]
gradient_steps = 4
"""
DEADLINE_S = 840  # a bound against hangs: the test took 7-9 min on 2 cores shared 5 ways


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A one-node Slurm cluster in a temporary folder, SLURM_CONF pointing at it for this
    module; its daemons are stopped by their process ids afterwards."""
    missing = missing_programs()
    if missing:
        pytest.skip(
            f"Slurm is not installed ({', '.join(missing)} missing): bash scripts/setup.sh "
            "--slurm installs slurm-wlm and munge"
        )
    local = LocalCluster(tmp_path_factory.mktemp("slurm"))
    local.start()
    before = os.environ.get("SLURM_CONF")
    os.environ["SLURM_CONF"] = local.conf
    try:
        yield local
    finally:
        pids = local.pids()
        local.stop()
        if before is None:
            os.environ.pop("SLURM_CONF", None)
        else:
            os.environ["SLURM_CONF"] = before
        for pid in pids.values():
            assert not os.path.exists(f"/proc/{pid}") or _zombie(pid), f"daemon {pid} still runs"


def _zombie(pid):
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def _until(condition, what, deadline):
    """Poll `condition` until it returns something true, or fail naming `what` at `deadline`."""
    while True:
        found = condition()
        if found:
            return found
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.25)


def _tiny_files(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY)
    # one case per object type from the project's suite: a dependent evaluation in seconds
    with open(default_suite_path()) as handle:
        header, *rows = handle.read().splitlines()
    chosen = {}
    for row in rows:
        chosen.setdefault(row.split(",")[0], row)
    cases = tmp_path / "cases.csv"
    cases.write_text("\n".join([header, *chosen.values()]) + "\n")
    return config, cases


def _submit_argv(run, config, cases, *extra):
    return [
        "submit",
        "--out",
        str(run),
        "--config",
        str(config),
        "--seeds-per-task",
        "2",
        "--suite",
        str(cases),
        "--cpus-per-task",
        "1",
        "--mem",
        "1G",
        *extra,
    ]


def _leaves(tree):
    import jax

    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


def test_a_study_on_slurm_survives_a_failed_and_a_stopped_task(cluster, tmp_path, capsys):
    """The study as an array of 2 tasks (one framework's 2 seeds each). Task 0 fails at once
    (a file stands where its run folder goes): task 1 goes on, `status` names the failed part
    and its rerun command, collecting refuses the missing and the unfinished part, and `rerun`
    resubmits it with a new collect job. Task 1 is sent SIGTERM once its first checkpoint is
    there (`scancel --batch --signal=TERM`): train.py saves, the task requeues itself and
    resumes. The collected models equal one process's run of the whole study bit for bit (a
    run of one framework trains as a run of several, and a resumed run as a straight one:
    tests/test_study.py), as float16 stores them, and the collect job's evaluation holds every
    model."""
    deadline = time.monotonic() + DEADLINE_S
    config, cases = _tiny_files(tmp_path)
    reference = tmp_path / "one-process"
    one_run = subprocess.Popen(
        [sys.executable, "train.py", "--config", str(config), "--out", str(reference)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        run = tmp_path / "study"
        blocked = run / "parts" / "epsdelta-full.seeds-000-001"
        blocked.parent.mkdir(parents=True)
        blocked.write_text("not a run folder")
        assert cli.main(_submit_argv(run, config, cases)) == 0
        study = plan.load(str(run))
        array = study["submissions"][0]["array"]
        stopped_part = run / "parts" / "epsdelta-none.seeds-000-001"

        stopped = failed = False
        seen = set()
        while not (stopped and failed):
            if time.monotonic() > deadline:
                pytest.fail(f"timed out: stopped={stopped}, failed={failed}")
            rows = {row["part"]: row for row in cli.part_states(plan.load(str(run)))}
            seen.add(rows["epsdelta-none.seeds-000-001"]["state"])
            if not stopped and (stopped_part / "checkpoint.npz").is_file():
                slurm.scancel(f"{array}_1", ["--batch", "--signal=TERM"])
                stopped = True
            if not failed and rows["epsdelta-full.seeds-000-001"]["state"] == "failed":
                failed = True
                capsys.readouterr()
                assert cli.main(["status", str(run)]) == 0
                out = capsys.readouterr().out
                assert re.search(r"epsdelta-full.seeds-000-001 +\S+_0 +failed", out), out
                assert "failed: epsdelta-full.seeds-000-001" in out
                assert (
                    f"rerun them: python -m mjxgrasp.cluster rerun {run} --parts "
                    "epsdelta-full.seeds-000-001" in out
                )
                # collecting now is refused before anything is written, naming both parts
                with pytest.raises(ValueError) as refused:
                    cli.collect_study(plan.load(str(run)))
                assert "epsdelta-full.seeds-000-001 is missing" in str(refused.value)
                assert re.search(
                    r"epsdelta-none.seeds-000-001 is (missing|unfinished)", str(refused.value)
                )
                assert not (run / "results").exists()
                blocked.unlink()
                assert cli.main(["rerun", str(run)]) == 0
                assert "resubmitted epsdelta-full.seeds-000-001" in capsys.readouterr().out
            time.sleep(0.25)

        study = plan.load(str(run))
        assert len(study["submissions"]) == 2
        first_collect, collect = (s["collect"] for s in study["submissions"])
        assert slurm.job_state(first_collect)[0] == "CANCELLED"
        # the stopped task passes through pending-after-requeue and runs again
        _until(
            lambda: (
                seen.add(cli.part_states(plan.load(str(run)))[1]["state"]) or "requeued" in seen
            ),
            "the stopped task to be requeued",
            deadline,
        )

        def collect_ended():
            state = slurm.job_state(collect)
            return state and state[0] not in ("PENDING", "RUNNING", "CONFIGURING", "COMPLETING")

        _until(collect_ended, "the collect job", deadline)
        log = (run / "logs" / f"collect-{collect}.out").read_text()
        assert slurm.job_state(collect)[0] == "COMPLETED", log
        out, _ = one_run.communicate(timeout=max(deadline - time.monotonic(), 1))
        assert one_run.returncode == 0, out
    finally:
        if one_run.poll() is None:
            one_run.kill()
            one_run.wait()

    # the stopped task saved a checkpoint short of the end, requeued itself and resumed from it
    task_log = (run / "logs" / f"train-{array}_1.out").read_text()
    interrupted = re.search(r"interrupted: checkpoint of iteration (\d)/4", task_log)
    assert interrupted and int(interrupted[1]) < 4, task_log
    assert re.search(
        rf"task {array}_1 stopped with a checkpoint \(exit (130|143)\): requeued", task_log
    )
    assert f"task {array}_1, restart 1" in task_log
    capsys.readouterr()
    assert cli.main(["status", str(run)]) == 0
    out = capsys.readouterr().out
    assert "2 done" in out and "every part is done" in out, out

    from mjxgrasp.evaluate import export

    collected = export.load_exported_actors(run / "results" / "actors")
    straight = export.load_run_actors(str(reference))
    assert sorted(collected) == sorted(straight) == ["epsdelta-full", "epsdelta-none"]
    for framework, (seeds, params) in collected.items():
        np.testing.assert_array_equal(seeds, [0, 1])
        for a, b in zip(_leaves(params), _leaves(straight[framework][1]), strict=True):
            # stored in float16 (mjxgrasp.evaluate.pack): the trained value to 11 bits
            np.testing.assert_allclose(a, b, rtol=2.0**-11, atol=2.0**-24)
    summary = json.loads((run / "eval" / "cases" / "summary.json").read_text())
    assert sorted(summary["frameworks"]) == ["epsdelta-full", "epsdelta-none"], summary.keys()


def test_dry_run_writes_the_array_and_the_collect_job_with_the_options_given(tmp_path, capsys):
    """`submit --dry-run` (no Slurm needed): one array task per framework x seed range, each
    `train.py` part command, the Slurm options as #SBATCH lines, valid bash; nothing submitted."""
    config, cases = _tiny_files(tmp_path)
    run = tmp_path / "study"
    argv = [
        "submit",
        "--out",
        str(run),
        "--config",
        str(config),
        "--seeds",
        "3",
        "--seeds-per-task",
        "2",
        "--suite",
        "suite",
        "--suite",
        "seed:7",
        "--partition",
        "gpu",
        "--account",
        "lab",
        "--time",
        "2-00:00:00",
        "--cpus-per-task",
        "8",
        "--mem",
        "32G",
        "--gpus",
        "1",
        "--signal-s",
        "120",
        "--sbatch=--qos=long",
        "--dry-run",
    ]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "study study: 4 parts (epsdelta-full, epsdelta-none x 3 seeds, 2 per task)" in out
    study = plan.load(str(run))
    assert [p.name for p in plan.parts_of(study)] == [
        "epsdelta-full.seeds-000-001",
        "epsdelta-full.seeds-002-002",
        "epsdelta-none.seeds-000-001",
        "epsdelta-none.seeds-002-002",
    ]
    assert study["submissions"] == []
    assert [s["name"] for s in study["suites"]] == ["suite", "seed-7"]
    train = (run / "train.sbatch").read_text()
    for line in (
        "#SBATCH --job-name=study",
        "#SBATCH --array=0-3",
        "#SBATCH --requeue",
        "#SBATCH --signal=B:TERM@120",
        "#SBATCH --partition=gpu",
        "#SBATCH --account=lab",
        "#SBATCH --time=2-00:00:00",
        "#SBATCH --cpus-per-task=8",
        "#SBATCH --mem=32G",
        "#SBATCH --gres=gpu:1",
        "#SBATCH --qos=long",
        "    'epsdelta-none 2 1'",
    ):
        assert line in train.splitlines(), line
    assert f"train.py --config {run}/config.toml --frameworks" in train
    assert (run / "config.toml").read_text() == TINY
    collect = (run / "collect.sbatch").read_text()
    assert "#SBATCH --job-name=study:collect" in collect
    assert f"-m mjxgrasp.cluster collect {run}" in collect
    for script in ("train.sbatch", "collect.sbatch"):
        assert subprocess.run(["bash", "-n", str(run / script)]).returncode == 0
    # each task picks its own part: the script's selection run in bash for task 3
    selection = train.split("cd ", 1)[1].split("out=", 1)[0].split("\n", 1)[1]
    shown = subprocess.run(
        ["bash", "-c", selection + 'echo "$part"'],
        env={**os.environ, "SLURM_ARRAY_TASK_ID": "3"},
        capture_output=True,
        text=True,
    )
    assert shown.stdout.strip() == "epsdelta-none.seeds-002-002", shown
    # a dry run's folder is submitted later with the same command; its status says so
    assert cli.main(["status", str(run)]) == 0
    assert "4 not submitted" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seeds-per-task", "0"], "--seeds-per-task must be >= 1"),
        (["--time", "two days"], "--time 'two days': must be MINUTES, HH:MM:SS or DAYS-HH:MM:SS"),
        (["--mem", "lots"], "--mem 'lots': must be a size such as 16G"),
        (["--cpus-per-task", "0"], "--cpus-per-task must be an integer >= 1"),
        (["--sbatch", "qos=long"], "--sbatch 'qos=long': must be one sbatch option"),
        (["--suite", "thesis"], "suite 'thesis': must be 'suite'"),
        (["--frameworks", "nope"], "unknown framework 'nope'"),
        (["--partition", "a b"], "--partition 'a b': must be a name"),
    ],
)
def test_submit_refuses_bad_options_naming_what_is_valid(tmp_path, capsys, extra, message):
    config, cases = _tiny_files(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(_submit_argv(tmp_path / "study", config, cases, *extra, "--dry-run"))
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "study" / "study.json").exists()


def test_collect_refuses_missing_unfinished_and_other_settings_parts_by_name(tmp_path, capsys):
    """Before anything is written: a part with no run, one short of its iterations, one trained
    with another setting (the run folders' config.json as train.py writes it)."""
    import dataclasses

    from mjxgrasp.train.config import load_config_file

    config, cases = _tiny_files(tmp_path)
    run = tmp_path / "study"
    assert cli.main(_submit_argv(run, config, cases, "--seeds-per-task", "1", "--dry-run")) == 0
    study = plan.load(str(run))
    parts = plan.parts_of(study)
    base = load_config_file(str(config))

    def write_run(part, **changes):
        folder = plan.part_dir(study, part)
        os.makedirs(folder)
        settings = dataclasses.replace(
            base,
            frameworks=(part.framework,),
            first_seed=part.first_seed,
            seeds=part.seeds,
            **changes,
        )
        with open(os.path.join(folder, "config.json"), "w") as handle:
            json.dump({"config": settings.to_dict(), "fingerprint": settings.fingerprint()}, handle)

    write_run(parts[0])
    write_run(parts[1], steps=99)
    write_run(parts[2], chunk_iters=2)  # the chunking does not change results: not refused
    capsys.readouterr()
    assert cli.main(["collect", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"{parts[0].name} is unfinished (0 of 4 iterations)" in err
    assert f"{parts[1].name} was trained with other settings: steps = 99, the study has 132" in err
    assert f"{parts[2].name} is unfinished (0 of 4 iterations)" in err
    assert f"{parts[3].name} is missing" in err
    assert not (run / "results").exists()
    assert cli.main(["collect", str(tmp_path / "nowhere")]) == 2
    assert "holds no study (study.json)" in capsys.readouterr().err


def test_slurm_records_read_as_part_states():
    """Array task ranges as scontrol prints them, and Slurm's job states as a part's."""
    assert slurm._task_ids("3") == [3]
    assert slurm._task_ids("0-2,5%2") == [0, 1, 2, 5]

    def state(slurm_state, restarts=0, finished=False, exit=""):
        record = {"state": slurm_state, "reason": "None", "restarts": restarts, "exit": exit}
        return cli._from_slurm(record, finished)[0]

    assert state("PENDING") == "pending"
    assert state("PENDING", restarts=1) == "requeued"
    assert state("REQUEUED") == "requeued"
    assert state("RUNNING", restarts=2) == "running"
    assert state("COMPLETED", finished=True) == "done"
    assert state("COMPLETED") == "failed"  # exited 0 short of its iterations
    for ended in ("FAILED", "TIMEOUT", "CANCELLED", "OUT_OF_MEMORY", "NODE_FAIL"):
        assert state(ended, exit="1:0") == "failed"
