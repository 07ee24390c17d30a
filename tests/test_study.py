"""The study driver: framework names, CLI errors, checkpoints, and resume to the same result."""

import dataclasses
import hashlib
import json
import os
import re

import jax
import numpy as np
import pytest

from mjxgrasp.agent.sac import SACConfig
from mjxgrasp.train import cli
from mjxgrasp.train.checkpoint import (
    CheckpointError,
    load_checkpoint,
    load_meta,
    save_checkpoint,
)
from mjxgrasp.train.config import (
    CONFIG_VERSION,
    StudyConfig,
    config_from_dict,
    config_from_saved,
    load_config_file,
    load_run_config,
)
from mjxgrasp.train.frameworks import FRAMEWORKS, parse_frameworks
from mjxgrasp.train.logs import EpisodeLogs
from mjxgrasp.train.study import EngineCache, Study, run_study, state_added_since

# one cache for the whole module: its runs of TINY build and compile once
ENGINES = EngineCache()


def test_framework_names_and_groups():
    assert parse_frameworks("all") == tuple(FRAMEWORKS) and len(FRAMEWORKS) == 7
    assert parse_frameworks("rewards") == ("epsdelta-full", "delta-full", "eps-full", "binary-full")
    assert parse_frameworks("contacts") == (
        "epsdelta-full",
        "epsdelta-normal",
        "epsdelta-binary",
        "epsdelta-none",
    )
    assert parse_frameworks("epsdelta-none, rewards") == (
        "epsdelta-full",
        "delta-full",
        "eps-full",
        "binary-full",
        "epsdelta-none",
    )
    with pytest.raises(ValueError, match=r"unknown framework 'eps-tactile'.*epsdelta-full.*groups"):
        parse_frameworks("eps-tactile")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--frameworks", "nope"], "unknown framework 'nope'"),
        (["--seeds", "0"], "seeds must be an integer >= 1"),
        (["--first-seed", "-1"], "first_seed must be an integer >= 0"),
        (["--config", "missing.toml"], "config file not found"),
        (["--preset", "huge"], "invalid choice"),
    ],
)
def test_cli_rejects_bad_arguments_with_what_is_valid(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_first_seed_flag_sets_the_seed_range(tmp_path):
    argv = ["--frameworks", "eps-full", "--seeds", "20", "--first-seed", "20"]
    argv += ["--out", str(tmp_path / "run")]
    config = cli.config_from_args(cli.build_parser().parse_args(argv), argv)
    assert (config.frameworks, config.first_seed, config.seeds) == (("eps-full",), 20, 20)


def test_config_files_are_validated(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("seeds = 3\n[sac]\nlearning_rat = 0.1\n")
    with pytest.raises(
        ValueError, match=r"unknown key 'learning_rat' in \[sac\]; valid: learning_rate"
    ):
        load_config_file(str(bad))
    broken = tmp_path / "broken.toml"
    broken.write_text("seeds = \n")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_config_file(str(broken))
    good = tmp_path / "good.toml"
    good.write_text('frameworks = "contacts"\nseeds = 3\n[env]\ncontact_squeeze = 0.1\n')
    config = load_config_file(str(good))
    assert config.seeds == 3 and config.env.contact_squeeze == 0.1 and len(config.frameworks) == 4
    # the repository's documented study config is the default configuration
    repo = os.path.join(os.path.dirname(__file__), "..", "configs", "study.toml")
    assert load_config_file(repo).fingerprint() == StudyConfig().fingerprint()


def test_checkpoints_round_trip_atomically_and_reject_other_structures(tmp_path):
    tree = {"w": np.arange(6.0).reshape(2, 3), "key": jax.random.split(jax.random.key(3), 2)}
    path = tmp_path / "ck.npz"
    save_checkpoint(path, tree, {"iterations_done": 4})
    assert sorted(os.listdir(tmp_path)) == ["ck.npz"]  # no temporary file left behind
    loaded, meta = load_checkpoint(path, tree)
    assert meta == {"iterations_done": 4}
    np.testing.assert_array_equal(np.asarray(loaded["w"]), tree["w"])
    np.testing.assert_array_equal(
        np.asarray(jax.random.key_data(loaded["key"])), np.asarray(jax.random.key_data(tree["key"]))
    )
    with pytest.raises(CheckpointError, match="shape"):
        load_checkpoint(path, {"w": np.zeros(3), "key": tree["key"]})
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "none.npz", tree)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(tmp_path / "junk.npz", tree)


def test_checkpoint_without_a_metric_added_later_still_resumes(tmp_path):
    """State the code gained after a checkpoint of version 0 was written: only the named leaves
    may be missing, and they take the fresh template's value; a checkpoint of the current
    version must have them all."""
    old = {"metrics": {"reward_total": np.ones(3)}, "w": np.arange(3.0)}
    path = tmp_path / "old.npz"
    save_checkpoint(path, old, {})
    template = {
        "metrics": {"reward_holding": np.zeros(3), "reward_total": np.zeros(3)},
        "w": np.zeros(3),
    }
    with pytest.raises(CheckpointError, match="reward_holding"):
        load_checkpoint(path, template)
    loaded, _ = load_checkpoint(path, template, state_added_since(0))
    np.testing.assert_array_equal(np.asarray(loaded["metrics"]["reward_holding"]), np.zeros(3))
    np.testing.assert_array_equal(np.asarray(loaded["metrics"]["reward_total"]), np.ones(3))
    np.testing.assert_array_equal(np.asarray(loaded["w"]), old["w"])
    template["extra"] = np.zeros(2)  # anything else missing still refuses the checkpoint
    with pytest.raises(CheckpointError, match="extra"):
        load_checkpoint(path, template, state_added_since(0))
    assert state_added_since(CONFIG_VERSION) is None


TINY = config_from_dict(
    {
        "frameworks": "epsdelta-none",
        "seeds": 2,
        "steps": 64,
        "learning_starts": 32,
        "chunk_iters": 1,
        "checkpoint_every": 1,
        "physics": "c",
    }
)
TINY = dataclasses.replace(TINY, sac=SACConfig(gradient_steps=4))


def _leaves(tree):
    return [
        np.asarray(jax.random.key_data(x))
        if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)
        else np.asarray(x)
        for x in jax.tree_util.tree_leaves(tree)
    ]


def test_interrupted_and_resumed_run_equals_the_uninterrupted_one(tmp_path, capsys):
    straight = run_study(TINY, str(tmp_path / "straight"), progress=False, engines=ENGINES)
    assert straight["iterations"] == 2
    # TensorBoard holds the framework's figures against env steps (was a 40-byte header only)
    from _env_common import read_tensorboard_scalars

    board = read_tensorboard_scalars(tmp_path / "straight" / "tensorboard" / "epsdelta-none")
    for tag in ("reward/total", "reward/eps_force", "sac/critic_loss", "sac/entropy_coefficient"):
        assert tag in board, sorted(board)
        assert all(np.isfinite(v) for _, v in board[tag])
    assert [step for step, _ in board["reward/total"]] == [
        33,
        66,
    ]  # env steps: 11 x 3 envs an iteration
    reference = Study(TINY, str(tmp_path / "straight"), engines=ENGINES)
    final, done = reference.restore()
    assert done == 2
    # the two seeds of one framework are different models
    actor = final[0].learner.actor
    first = jax.tree_util.tree_leaves(actor)[0]
    assert not np.allclose(np.asarray(first[0]), np.asarray(first[1]))

    # the same run, stopped after one chunk (its checkpoint) and resumed by a fresh driver
    interrupted = Study(TINY, str(tmp_path / "resumed"), engines=ENGINES)
    states = interrupted.init_states()
    states, logs = interrupted.chunk_fn(1)(states)
    interrupted.logs.write(logs, 0)
    interrupted.save(states, 1)
    capsys.readouterr()
    resumed = run_study(
        TINY, str(tmp_path / "resumed"), resume=True, progress=True, engines=ENGINES
    )
    assert resumed["iterations"] == 2
    # the resumed run's bar starts after the compile, from the resumed count (never from 0,
    # and never a negative rate or time: a reset bar once showed both)
    bar = capsys.readouterr().err.replace("\r", "\n")
    counts = re.findall(r"training:\s+\d+%\|[^|]*\|\s*(\d+)/2", bar)
    assert counts and set(counts) == {"2"}, bar
    assert "-" not in "".join(re.findall(r"\[[^\]]*\]", bar)), bar
    again, _ = Study(TINY, str(tmp_path / "resumed"), engines=ENGINES).restore()
    for a, b in zip(_leaves(final), _leaves(again), strict=True):
        np.testing.assert_array_equal(a, b)
    for seed in (0, 1):
        name = f"logs/epsdelta-none/seed_{seed:03d}.csv"
        assert (tmp_path / "straight" / name).read_text() == (
            tmp_path / "resumed" / name
        ).read_text()
    # a run killed after writing a chunk's logs but before its first checkpoint (a torn row at
    # the end): resumed, or started again without --resume, its logs equal the straight run's
    for name, resume in (("died", True), ("died-again", False)):
        died = Study(TINY, str(tmp_path / name), engines=ENGINES)
        died.write_config()
        _, logs = died.chunk_fn(1)(died.init_states())
        died.logs.write(logs, 0)
        with open(died.logs.path("epsdelta-none", 0), "a") as handle:
            handle.write("epsdelta-none,0,3")
        again_run = run_study(
            TINY, str(tmp_path / name), resume=resume, progress=False, engines=ENGINES
        )
        assert again_run["iterations"] == 2
        for seed in (0, 1):
            log = f"logs/epsdelta-none/seed_{seed:03d}.csv"
            assert (tmp_path / name / log).read_text() == (tmp_path / "straight" / log).read_text()
    # a second fresh run into the same folder is refused; resuming with other settings is refused
    with pytest.raises(FileExistsError, match="--resume"):
        run_study(TINY, str(tmp_path / "resumed"), progress=False, engines=ENGINES)
    other = dataclasses.replace(TINY, seeds=3)
    with pytest.raises(CheckpointError, match="another configuration"):
        Study(other, str(tmp_path / "resumed")).restore()
    # the run's files record the version they are written in; a newer one is refused by name
    saved = json.loads((tmp_path / "straight" / "config.json").read_text())
    assert saved["config"]["config_version"] == CONFIG_VERSION
    checkpoint = tmp_path / "straight" / "checkpoint.npz"
    tree, meta = load_checkpoint(checkpoint, {"epsdelta-none": final[0]})
    assert meta["config_version"] == CONFIG_VERSION
    save_checkpoint(checkpoint, tree, {**meta, "config_version": CONFIG_VERSION + 1})
    with pytest.raises(CheckpointError, match="newer than this code knows"):
        Study(TINY, str(tmp_path / "straight"), engines=ENGINES).restore()


def test_an_interrupt_while_a_chunks_logs_are_written_saves_a_consistent_checkpoint(
    tmp_path, monkeypatch
):
    """Ctrl-C or SIGTERM arriving while the second chunk's logs are written: the checkpoint
    holds the states after the first chunk with their own count, so the resumed run equals the
    straight one (it once saved the new states with the old count: one iteration too many)."""
    straight = tmp_path / "straight"
    run_study(TINY, str(straight), progress=False, engines=ENGINES)
    final, _ = Study(TINY, str(straight), engines=ENGINES).restore()
    write = EpisodeLogs.write
    calls = []

    def interrupted_write(self, logs, first_iter):
        calls.append(first_iter)
        out = write(self, logs, first_iter)
        if len(calls) == 2:
            raise KeyboardInterrupt("signal 15")
        return out

    monkeypatch.setattr(EpisodeLogs, "write", interrupted_write)
    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_study(TINY, str(run), progress=False, engines=ENGINES)
    monkeypatch.setattr(EpisodeLogs, "write", write)
    assert load_meta(run / "checkpoint.npz")["iterations_done"] == 1
    assert (
        run_study(TINY, str(run), resume=True, progress=False, engines=ENGINES)["iterations"] == 2
    )
    again, _ = Study(TINY, str(run), engines=ENGINES).restore()
    for a, b in zip(_leaves(final), _leaves(again), strict=True):
        np.testing.assert_array_equal(a, b)
    for seed in (0, 1):
        log = f"logs/epsdelta-none/seed_{seed:03d}.csv"
        assert (run / log).read_text() == (straight / log).read_text()


SHARDED_RUN = """
import jax, numpy as np
from test_study import TINY
from mjxgrasp.train.study import Study
study = Study(TINY, "unused")
states = study.init_states()
assert jax.device_count() == 2, jax.devices()
assert len(jax.tree_util.tree_leaves(states)[0].sharding.device_set) == 2
states, _ = study.chunk_fn(1)(states)
np.savez("out.npz", *[np.asarray(x) for x in jax.tree_util.tree_leaves(states[0].learner)])
"""


def test_a_study_trained_in_parts_holds_the_same_models_as_one_run():
    """A model's training depends only on its framework and seed (its key is the seed), so a
    study too long for one sitting can be trained in parts: a run of one framework trains its
    models bit for bit as a run of several does (the same seeds: the same batch of models). A
    run of a seed range (train.py --first-seed S) starts its models from the same states to
    float rounding (a batch of another size rounds differently, already in the reset), and
    contacts can amplify that along training, as between two machines."""
    whole = dataclasses.replace(TINY, frameworks=("epsdelta-none", "epsdelta-binary"))
    one_framework = TINY  # epsdelta-none, seeds 0 and 1
    later_seed = dataclasses.replace(TINY, frameworks=("epsdelta-binary",), first_seed=1, seeds=1)
    started, trained = {}, {}
    for name, config in (("whole", whole), ("one", one_framework), ("later", later_seed)):
        study = Study(config, "unused", engines=ENGINES)
        states = study.init_states()
        started[name] = {g.framework: s for g, s in zip(study.groups, states, strict=True)}
        if name == "later":
            continue
        for _ in range(2):
            states, _ = study.chunk_fn(1)(states)
        trained[name] = {g.framework: s for g, s in zip(study.groups, states, strict=True)}
    for a, b in zip(
        _leaves(trained["whole"]["epsdelta-none"]),
        _leaves(trained["one"]["epsdelta-none"]),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(
        _leaves(started["whole"]["epsdelta-binary"]),
        _leaves(started["later"]["epsdelta-binary"]),
        strict=True,
    ):
        np.testing.assert_allclose(a[1:], b, rtol=1e-5, atol=1e-6)
    # the parts are not copies of each other: the two seeds of a framework differ
    actor = jax.tree_util.tree_leaves(trained["whole"]["epsdelta-binary"].learner.actor)[0]
    assert not np.allclose(np.asarray(actor[0]), np.asarray(actor[1]))


def test_models_sharded_over_two_devices_give_the_same_result(tmp_path):
    """The model axis split over 2 (forced host) devices (Study.chunk_fn's shard_map: one
    MuJoCo C call per device) trains as on one device, to float rounding."""
    import subprocess
    import sys

    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2"
    env = dict(os.environ, XLA_FLAGS=flags.strip())  # conftest's flags as well
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__), env.get("PYTHONPATH", "")])
    subprocess.run(
        [sys.executable, "-c", SHARDED_RUN], cwd=tmp_path, env=env, check=True, timeout=900
    )
    study = Study(TINY, str(tmp_path / "single"), engines=ENGINES)
    states, _ = study.chunk_fn(1)(study.init_states())
    single = jax.tree_util.tree_leaves(states[0].learner)
    # two programs (the shard_map's and one device's) round apart: under the tests' XLA level 0
    # (conftest) one weight in 131,072 is 6e-6 off after the chunk, the rest within 1e-6
    with np.load(tmp_path / "out.npz") as sharded:
        for i, leaf in enumerate(single):
            np.testing.assert_allclose(np.asarray(leaf), sharded[f"arr_{i}"], rtol=1e-5, atol=1e-7)


def test_settings_added_later_keep_old_runs_fingerprints():
    default = StudyConfig()
    # a config.json written before contact_solimp and noslip_iterations existed (version 0)
    plain = default.to_dict()
    del plain["config_version"]
    for name in ("contact_solimp", "noslip_iterations"):
        del plain["env"]["scene"][name]
    del plain["env"]["rewards"]["holding_weight"]
    # ... and before issue 19's retry settings (version 2), when the squeeze's default was 0.2
    for name in ("case_reset_tries", "retry_max_bow", "retry_min_pace"):
        del plain["env"][name]
    plain["env"]["contact_squeeze"] = 0.2
    old = config_from_saved(plain)
    assert old.env.scene.noslip_iterations == 0  # as it ran then, not today's default 3
    assert old.env.scene.contact_solimp == (0.9, 0.95, 0.001)
    assert old.env.rewards.holding_weight == 0.0
    assert (old.env.case_reset_tries, old.env.retry_max_bow, old.env.retry_min_pace) == (3, 0, 1)
    # a file of then that lacks a setting whose default changed later ran with the old default
    lacking = {**plain, "env": {k: v for k, v in plain["env"].items() if k != "contact_squeeze"}}
    assert config_from_saved(lacking).env.contact_squeeze == 0.2
    current = default.to_dict()
    del current["env"]["contact_squeeze"]
    assert config_from_saved(current).env.contact_squeeze == default.env.contact_squeeze == 0.0
    # its fingerprint is the one the code of the time computed: the hash without those keys
    for name in ("chunk_iters", "checkpoint_every"):
        plain.pop(name)
    then = hashlib.sha256(json.dumps(plain, sort_keys=True).encode()).hexdigest()[:16]
    assert old.fingerprint() == then != default.fingerprint()


def test_saved_configs_carry_their_version_and_a_newer_one_is_refused(tmp_path):
    plain = TINY.to_dict()
    assert plain["config_version"] == CONFIG_VERSION
    assert config_from_saved(plain) == TINY
    # the version is not a setting: the fingerprint is the one before versions were recorded
    assert "config_version" not in TINY.fingerprinted()
    # only a file older than a setting takes its value from before: a current one that lacks it
    # has today's default
    current = json.loads(json.dumps(plain))
    del current["env"]["scene"]["noslip_iterations"]
    assert config_from_saved(current).env.scene.noslip_iterations == 3
    del current["config_version"]
    assert config_from_saved(current).env.scene.noslip_iterations == 0
    run = tmp_path / "run"
    run.mkdir()
    newer = {**plain, "config_version": CONFIG_VERSION + 1}
    (run / "config.json").write_text(json.dumps({"config": newer}))
    with pytest.raises(ValueError, match=r"config.json: config_version \d+ is newer than"):
        load_run_config(str(run))
    with pytest.raises(ValueError, match="config_version must be an integer"):
        config_from_saved({**plain, "config_version": "1"})


def test_tuple_settings_from_toml(tmp_path):
    path = tmp_path / "solimp.toml"
    path.write_text("[env.scene]\ncontact_solimp = [0.97, 0.995, 0.001]\n")
    config = load_config_file(str(path))
    assert config.env.scene.contact_solimp == (0.97, 0.995, 0.001)  # a TOML list becomes a tuple
    hash(config.env.scene)  # still a valid static jit argument
    assert config.fingerprint() != StudyConfig().fingerprint()


def test_every_nested_env_section_from_toml(tmp_path):
    path = tmp_path / "attempt.toml"
    path.write_text(
        "[env.bounds]\nforce = [-60.0, 60.0]\n"
        "[env.ranges]\nmax_translation_error = 0.07\n"
        "[env.rewards]\nholding_weight = 1.0\n"
    )
    config = load_config_file(str(path))
    assert config.env.bounds.force == (-60.0, 60.0)
    assert config.env.ranges.max_translation_error == 0.07
    assert config.env.rewards.holding_weight == 1.0
    assert config.env.scene == StudyConfig().env.scene  # the other sections keep their defaults
    hash(config.env)
    path.write_text("[env.bounds]\nforces = [-60.0, 60.0]\n")
    with pytest.raises(ValueError, match=r"unknown key 'forces' in \[env.bounds\]; valid: .*force"):
        load_config_file(str(path))


@pytest.mark.parametrize("argv", [["--seed", "3"], ["--step", "99"], ["--frame", "all"]])
def test_cli_refuses_abbreviated_flags(argv, capsys):
    """An abbreviation was once accepted and then ignored (--seed 3 trained 40 models)."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2
    assert "unrecognized arguments" in capsys.readouterr().err


def test_eval_cli_refuses_abbreviated_flags():
    from mjxgrasp.evaluate import cli as eval_cli

    with pytest.raises(SystemExit):
        eval_cli.build_parser().parse_args(["--polic", "scripted"])


def test_stop_signals_are_recorded_and_answered_by_the_driver_not_raised():
    """SIGTERM and a first Ctrl-C only record a stop request (no exception where the main thread
    happens to be); a second SIGTERM is recorded like the first, a Ctrl-C after a request raises
    at once; an ignored SIGINT (a nohup background job, a pytest-xdist worker) stays ignored;
    the previous handlers are back afterwards. (Python runs a handler in this thread before
    os.kill returns.)"""
    import signal

    from mjxgrasp.train.study import StopRequests

    original = signal.getsignal(signal.SIGINT)
    try:
        for sigint in (signal.default_int_handler, signal.SIG_IGN):
            signal.signal(signal.SIGINT, sigint)
            before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
            with StopRequests() as stop:
                assert stop.requested is None
                assert signal.getsignal(signal.SIGTERM) is not before[signal.SIGTERM]
                os.kill(os.getpid(), signal.SIGTERM)
                assert stop.requested == "SIGTERM"
                os.kill(os.getpid(), signal.SIGTERM)
                assert stop.requested == "SIGTERM"
                if sigint is signal.SIG_IGN:
                    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
                    os.kill(os.getpid(), signal.SIGINT)  # ignored: no exception
                else:
                    with pytest.raises(KeyboardInterrupt, match="SIGINT again"):
                        os.kill(os.getpid(), signal.SIGINT)
            assert {s: signal.getsignal(s) for s in before} == before
        signal.signal(signal.SIGINT, signal.default_int_handler)
        with StopRequests() as stop:
            os.kill(os.getpid(), signal.SIGINT)
            assert stop.requested == "SIGINT"
            with pytest.raises(KeyboardInterrupt, match="SIGINT again"):
                os.kill(os.getpid(), signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, original)


def test_sigterm_inside_a_gc_callback_during_a_chunk_stops_the_run_with_a_checkpoint(
    tmp_path, monkeypatch
):
    """SIGTERM delivered while a gc callback runs inside the first chunk (where jax's own gc
    callback once swallowed the KeyboardInterrupt a raising handler made, and the run went on
    with SIGTERM ignored): the driver stops after that chunk, saves it although no checkpoint
    was due, and the resumed run equals the straight one."""
    import gc
    import signal

    config = dataclasses.replace(TINY, checkpoint_every=5)
    straight = tmp_path / "straight"
    run_study(config, str(straight), progress=False, engines=ENGINES)
    final, _ = Study(config, str(straight), engines=ENGINES).restore()
    chunk_fn = Study.chunk_fn
    calls = []

    def signalled_chunk_fn(self, n_iters):
        compiled = chunk_fn(self, n_iters)

        def run(states):
            calls.append(n_iters)
            if len(calls) == 1:

                def send_sigterm(phase, info):
                    if phase == "start":
                        os.kill(os.getpid(), signal.SIGTERM)

                gc.callbacks.append(send_sigterm)
                try:
                    gc.collect()
                finally:
                    gc.callbacks.remove(send_sigterm)
            return compiled(states)

        return run

    monkeypatch.setattr(Study, "chunk_fn", signalled_chunk_fn)
    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
        run_study(config, str(run), progress=False, engines=ENGINES)
    assert calls == [1]
    assert load_meta(run / "checkpoint.npz")["iterations_done"] == 1
    monkeypatch.setattr(Study, "chunk_fn", chunk_fn)
    assert (
        run_study(config, str(run), resume=True, progress=False, engines=ENGINES)["iterations"] == 2
    )
    again, _ = Study(config, str(run), engines=ENGINES).restore()
    for a, b in zip(_leaves(final), _leaves(again), strict=True):
        np.testing.assert_array_equal(a, b)
    for seed in (0, 1):
        log = f"logs/epsdelta-none/seed_{seed:03d}.csv"
        assert (run / log).read_text() == (straight / log).read_text()


def test_checkpoint_write_removes_killed_writers_temporaries_and_is_world_readable(tmp_path):
    """A kill -9 mid-write once left .ckpt-*.npz files (gigabytes at the study's size) that
    nothing removed, and checkpoints had mkstemp's mode 0600."""
    import stat

    leftover = tmp_path / ".ckpt-abcd1234.npz"
    leftover.write_bytes(b"torn")
    unrelated = tmp_path / "keep.npz"
    unrelated.write_bytes(b"x")
    old_umask = os.umask(0o022)
    try:
        save_checkpoint(tmp_path / "checkpoint.npz", {"w": np.ones(3)}, {"iterations_done": 1})
    finally:
        os.umask(old_umask)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.npz", "keep.npz"]
    assert stat.S_IMODE((tmp_path / "checkpoint.npz").stat().st_mode) == 0o644


def test_resume_reads_the_runs_config_and_names_a_contradicting_flag(tmp_path, capsys):
    """`train.py --out RUN --resume` once needed every original flag again."""
    out = str(tmp_path / "run")
    Study(TINY, out, engines=ENGINES).write_config()
    parser = cli.build_parser()
    argv = ["--out", out, "--resume"]
    resumed = cli.config_from_args(parser.parse_args(argv), argv)
    assert resumed.fingerprint() == TINY.fingerprint()
    assert resumed.seeds == 2 and resumed.frameworks == ("epsdelta-none",)
    # a flag that agrees with the run is fine; one that contradicts it is refused by name
    same = argv + ["--seeds", "2"]
    assert cli.config_from_args(parser.parse_args(same), same).seeds == 2
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv + ["--seeds", "3"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "seeds = 3" in err and "the run has 2" in err
    # a truncated config.json is named
    (tmp_path / "run" / "config.json").write_text('{"config": {"seeds": 2, "fra')
    with pytest.raises(ValueError, match="config.json is not a config written by train.py"):
        cli.config_from_args(parser.parse_args(argv), argv)


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ('[sac]\nlearning_rate = "fast"\n', "[sac] learning_rate = 'fast': must be a number"),
        ("frameworks = 3\n", "frameworks = 3: must be a string or a list"),
        ('learning_starts = "64"\n', "learning_starts = '64': must be an integer"),
        ("learning_starts = -1\n", "learning_starts must be an integer >= 0, got -1"),
        ("buffer_size = 0\n", "buffer_size must be an integer >= 1 or left out, got 0"),
        ("seeds = true\n", "seeds = True: must be an integer"),
        ("[env.scene]\ncontact_solimp = 0.9\n", "[env.scene] contact_solimp = 0.9: must be a list"),
    ],
)
def test_bad_config_values_name_the_key_the_value_and_what_is_valid(
    tmp_path, toml, message, capsys
):
    """Each of these once ended in an unrelated TypeError or a 20-line traceback."""
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    with pytest.raises(ValueError) as error:
        load_config_file(str(path))
    assert str(path) in str(error.value) and message in str(error.value)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--config", str(path)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_finished_parts_are_collected_into_the_results_folder(tmp_path, capsys):
    """mjxgrasp.train.parts, on a framework trained in two seed ranges (train.py --first-seed):
    an unfinished run is refused with its progress; a finished one leaves actors that evaluate
    as the run's, gzipped logs that give the run's training curves, the same bytes when
    collected again. The first range alone is not the whole framework (`status` names the seeds
    held); the second completes it beside the first's files (each range its own record and
    TensorBoard scalars). A range overlapping one collected, or a part with other settings, is
    refused by name before anything is written."""
    from mjxgrasp.evaluate import export
    from mjxgrasp.evaluate.plots import training_curves
    from mjxgrasp.train import parts

    results = tmp_path / "results"
    first_run, later_run = tmp_path / "first", tmp_path / "later"
    first = dataclasses.replace(TINY, seeds=1)
    study = Study(first, str(first_run), engines=ENGINES)
    study.write_config()
    states, logs = study.chunk_fn(1)(study.init_states())
    study.logs.write(logs, 0)
    study.save(states, 1)
    with pytest.raises(ValueError, match="1 of 2 iterations"):
        parts.collect(str(first_run), str(results))
    run_study(first, str(first_run), resume=True, progress=False, engines=ENGINES)
    summary = parts.collect(str(first_run), str(results))
    assert (summary["frameworks"], summary["seeds"], summary["iterations"]) == (
        ["epsdelta-none"],
        1,
        2,
    )
    from_run, from_results = training_curves(first_run), training_curves(results / "training")
    assert list(from_results) == ["epsdelta-none"]
    for name, values in from_run["epsdelta-none"].items():
        np.testing.assert_array_equal(values, from_results["epsdelta-none"][name])
    log = results / "training" / "logs" / "epsdelta-none" / "seed_000.csv.gz"
    before = log.read_bytes()
    parts.collect(str(first_run), str(results))
    assert log.read_bytes() == before
    assert parts.status(str(results), "epsdelta-none,epsdelta-binary", seeds=2) == {
        "collected": [],
        "missing": ["epsdelta-binary"],
        "other_seeds": ["epsdelta-none"],
    }
    argv = ["status", str(results), "--frameworks", "epsdelta-none", "--seeds", "2"]
    assert parts.main([*argv, "--complete"]) == 1
    assert "other_seeds: epsdelta-none (seeds 0)" in capsys.readouterr().out

    later = dataclasses.replace(TINY, first_seed=1, seeds=1)
    run_study(later, str(later_run), progress=False, engines=ENGINES)
    assert parts.main(["collect", str(later_run), str(results)]) == 0
    assert "(seeds 1-1, 2 iterations)" in capsys.readouterr().out
    assert parts.main(argv) == 0
    assert "collected: epsdelta-none" in capsys.readouterr().out
    assert parts.main([*argv, "--complete"]) == 0
    seeds, params = export.load_exported_actors(results / "actors")["epsdelta-none"]
    np.testing.assert_array_equal(seeds, [0, 1])
    for m, run in enumerate((first_run, later_run)):
        trained = export.load_run_actors(run)["epsdelta-none"][1]
        for a, b in zip(_leaves(trained), _leaves(params), strict=True):
            # stored in float16 (mjxgrasp.evaluate.pack): the trained value to 11 bits
            np.testing.assert_allclose(b[m], a[0], rtol=2.0**-11, atol=2.0**-24)
    training = results / "training"
    assert sorted(os.listdir(training / "runs")) == [
        "epsdelta-none.json",
        "epsdelta-none.seeds-001-001.json",
    ]
    assert sorted(os.listdir(training / "logs" / "epsdelta-none")) == [
        "seed_000.csv.gz",
        "seed_001.csv.gz",
    ]
    for board in ("epsdelta-none", "epsdelta-none.seeds-001-001"):
        (events,) = os.listdir(training / "tensorboard" / board)  # not the run's scalars.csv
        assert events.startswith("events.out.tfevents.")
    # collecting a range again replaces it, beside the other
    parts.collect(str(later_run), str(results))
    assert parts.collected_seeds(str(results)) == {"epsdelta-none": [0, 1]}

    overlapping = Study(TINY, str(tmp_path / "overlapping"), engines=ENGINES)
    overlapping.write_config()
    files = sorted(p.relative_to(results) for p in results.rglob("*"))
    with pytest.raises(
        ValueError, match=r"seeds 0-1, which overlap seeds 1-1 .* as .epsdelta-none.seeds-001-001."
    ):
        parts.collect(str(tmp_path / "overlapping"), str(results))
    assert sorted(p.relative_to(results) for p in results.rglob("*")) == files
    record = json.loads((training / "runs" / "epsdelta-none.json").read_text())
    record["config"]["steps"] = 999
    (training / "runs" / "epsdelta-binary.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="steps"):
        parts.collect(str(later_run), str(results))
    argv = ["status", str(results), "--frameworks", "epsdelta-none,epsdelta-normal", "--seeds", "2"]
    assert parts.main([*argv, "--complete"]) == 1
    err = capsys.readouterr().err
    assert "not complete" in err and "missing ['epsdelta-normal']" in err
    png = tmp_path / "curves.png"
    assert parts.main(["curves", str(results), str(png)]) == 0
    assert png.read_bytes().startswith(b"\x89PNG")
    assert parts.main(["collect", str(tmp_path / "nothing"), str(results)]) == 2
    assert "no config.json" in capsys.readouterr().err
