"""eval.py end to end: train 2 frameworks x 2 seeds briefly, test them on 16 cases, and check that
every output exists and agrees with the others; the statistics against scipy; bad input."""

import csv
import dataclasses
import gzip
import json
import os
import shlex
import subprocess

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats as scipy_stats

from mjxgrasp import provenance
from mjxgrasp.agent.networks import NetworkConfig, actor_apply, init_actor
from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.frameworks import observation_size
from mjxgrasp.env.grasp_env import ACTION_SIZE, TEST_PROTOCOL_FIELDS
from mjxgrasp.evaluate import cli, merge, pack, report, runner
from mjxgrasp.evaluate.export import (
    export_actors,
    load_exported_actors,
    load_run_actors,
    run_metadata,
)
from mjxgrasp.evaluate.numpy_actor import NumpyActor
from mjxgrasp.evaluate.stats import paired_t_test, success_rate
from mjxgrasp.train.config import StudyConfig, config_from_dict
from mjxgrasp.train.study import run_study

SUITE = str(default_suite_path())


def test_paired_t_test_matches_scipy():
    rng = np.random.default_rng(0)
    for n, shift in ((5, 0.3), (40, 0.05), (240, -0.1)):
        x = rng.normal(size=n)
        y = x - shift + rng.normal(scale=0.5, size=n)
        ours = paired_t_test(x, y)
        ref = scipy_stats.ttest_rel(x, y, alternative="greater")
        assert ours.t == pytest.approx(ref.statistic, rel=1e-12)
        assert ours.p == pytest.approx(ref.pvalue, rel=1e-10)
        assert ours.n == n and ours.mean_difference == pytest.approx(np.mean(x - y))
    # binary outcomes, the thesis's case: known data by hand
    x = np.array([1, 1, 1, 0, 1, 1, 0, 1], float)
    y = np.array([1, 0, 0, 0, 1, 0, 0, 1], float)
    d = x - y  # mean 3/8, sample std sqrt(15/56)
    t = (3 / 8) / (np.sqrt(15 / 56) / np.sqrt(8))
    assert paired_t_test(x, y).t == pytest.approx(t)
    assert paired_t_test(x, y).p == pytest.approx(scipy_stats.t.sf(t, 7))
    assert np.mean(d) == 3 / 8
    # no variance in the differences: decided without a t distribution
    assert paired_t_test(np.ones(4), np.zeros(4)).p == 0.0
    assert paired_t_test(np.zeros(4), np.ones(4)).p == 1.0
    assert np.isnan(paired_t_test(np.ones(4), np.ones(4)).p)
    with pytest.raises(ValueError, match="same length"):
        paired_t_test(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="at least 2 pairs"):
        paired_t_test(np.ones(1), np.zeros(1))


def test_success_line_breaks_down_by_object_and_case():
    # 2 models x 4 cases: a box at A and H, a cylinder at A, a sphere at H
    types = np.array([0, 0, 1, 2])
    letters = np.array(["A", "H", "A", "H"])
    held = np.array([[1, 0, 1, 0], [1, 1, 0, 0]], bool)
    assert report.success_line(held, types, letters) == (
        "50.0 % (box / cyl / sphere 75.0 / 50.0 / 0.0); by case A 75 H 25"
    )


def test_success_rate_is_the_mean_over_seeds_with_two_standard_errors():
    success = np.array([1, 0, 1, 1, 1, 1, 0, 0, 0])
    seed = np.array([0, 0, 0, 0, 1, 1, 2, 2, 2])  # rates 3/4, 1, 0
    rate = success_rate(success, seed)
    rates = np.array([0.75, 1.0, 0.0])
    assert rate.mean == pytest.approx(rates.mean())
    assert rate.se2 == pytest.approx(2 * rates.std(ddof=1) / np.sqrt(3))
    assert (rate.seeds, rate.trials) == (3, 9)
    assert np.isnan(success_rate(np.array([1, 0]), np.array([5, 5])).se2)  # one seed: unknown


@pytest.fixture(scope="module")
def small_suite(tmp_path_factory):
    """16 cases of the project's suite: every object type and wrist-error case."""
    cases = case_lib.load_cases(SUITE)
    picked = cases.take(np.arange(0, 240, 15))
    path = str(tmp_path_factory.mktemp("suite") / "cases16.csv")
    case_lib.save_cases(path, picked)
    assert set(np.unique(picked.object_type)) == {0, 1, 2}
    return path


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    config = config_from_dict(
        {
            "frameworks": "epsdelta-full,epsdelta-none",
            "seeds": 2,
            "steps": 96,
            "learning_starts": 32,
            "chunk_iters": 1,
            "checkpoint_every": 1,
            "physics": "c",
            "sac": {"batch_size": 16, "gradient_steps": 4, "hidden": [32, 32]},
        }
    )
    out = str(tmp_path_factory.mktemp("run") / "run")
    run_study(config, out, progress=False)
    return out


EVAL_ARGS = ["--render", "1", "--export"]


@pytest.fixture(scope="module")
def evaluated(trained_run, small_suite, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("eval") / "eval")
    argv = ["--run", trained_run, "--cases", small_suite, "--out", out, "--physics", "c"]
    assert cli.main([*argv, *EVAL_ARGS]) == 0
    return out


def _head() -> tuple[str | None, bool | None]:
    """This checkout's commit and whether tracked files changed, by git itself (None without)."""
    try:
        run = lambda *a: subprocess.run(  # noqa: E731
            ["git", *a], cwd=provenance.PACKAGE_ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        return run("rev-parse", "HEAD"), bool(run("status", "--porcelain", "-uno"))
    except (OSError, subprocess.SubprocessError):
        return None, None


def test_summary_records_its_provenance(evaluated, trained_run, small_suite):
    """summary.json's meta: the git commit (and a dirty tree), the config fingerprint of the
    run, and the command line; summary.md lists them too."""
    with open(os.path.join(evaluated, "summary.json")) as handle:
        meta = json.load(handle)["meta"]
    with open(os.path.join(trained_run, "config.json")) as handle:
        assert meta["config_fingerprint"] == json.load(handle)["fingerprint"]
    commit, dirty = _head()
    assert (meta["git_commit"], meta["git_dirty"]) == (commit, dirty)
    argv = ["--run", trained_run, "--cases", small_suite, "--out", evaluated, "--physics", "c"]
    assert meta["command"] == shlex.join(["eval.py", *argv, *EVAL_ARGS])
    assert shlex.split(meta["command"])[1:] == [*argv, *EVAL_ARGS]
    text = open(os.path.join(evaluated, "summary.md")).read()
    assert f"- config_fingerprint: {meta['config_fingerprint']}" in text
    assert f"- command: {meta['command']}" in text


def test_git_state_without_git_or_a_repository(tmp_path, monkeypatch):
    assert provenance.git_state(str(tmp_path)) == {"git_commit": None, "git_dirty": None}
    monkeypatch.setenv("PATH", str(tmp_path))  # no git on the path
    assert provenance.git_state() == {"git_commit": None, "git_dirty": None}


def test_a_trained_run_loads_and_exports_for_numpy(trained_run):
    """A run as train.py writes it (not a hand-made checkpoint): every framework and seed of its
    config.json loads, and each exported numpy actor acts as the JAX actor."""
    with open(os.path.join(trained_run, "config.json")) as handle:
        config = json.load(handle)["config"]
    actors = load_run_actors(trained_run)
    assert list(actors) == config["frameworks"]
    for seeds, params in actors.values():
        np.testing.assert_array_equal(seeds, np.arange(config["seeds"]) + config["first_seed"])
        assert jax.tree.leaves(params)[0].shape[0] == config["seeds"]
    out = os.path.join(os.path.dirname(trained_run), "numpy-actors")
    paths = export_actors(actors, out, run_metadata(trained_run))
    assert len(paths) == len(actors) * config["seeds"] + 1  # and numpy_actor.py
    rng = np.random.default_rng(4)
    for path in paths[:-1]:
        actor = NumpyActor.load(path)
        seeds, params = actors[actor.meta["framework"]]
        m = int(np.flatnonzero(seeds == actor.meta["seed"])[0])
        model = jax.tree.map(lambda x, m=m: x[m], params)
        obs = rng.random((4, actor.obs_size)).astype(np.float32)
        expected = np.asarray(jnp.tanh(actor_apply(model, jnp.asarray(obs))[0]))
        np.testing.assert_allclose(actor.act(obs), expected, atol=1e-5)
    # packed in float16 (one file per framework), the trained policies keep their actions
    packed = os.path.join(os.path.dirname(trained_run), "packed-actors")
    pack.pack_actors(out, packed)
    for framework, (seeds, params) in load_exported_actors(packed).items():
        np.testing.assert_array_equal(seeds, actors[framework][0])
        obs = jnp.asarray(rng.random((256, params["trunk"][0]["w"].shape[1])), jnp.float32)
        act = jax.vmap(lambda model, obs=obs: jnp.tanh(actor_apply(model, obs)[0]))
        change = np.abs(act(params) - act(actors[framework][1]))
        assert 0 < change.max() <= pack.FLOAT16_ACTION_TOLERANCE


def test_eval_writes_every_output_and_they_agree(evaluated, small_suite):
    files = set(os.listdir(evaluated))
    for name in (
        "cases.csv",
        "summary.json",
        "summary.md",
        "success_vs_wrist_error.png",
        "success_by_object.png",
        "success_vs_mass.png",
        "training_curves.png",
        "videos",
        "actors",
    ):
        assert name in files, name
    table = report.read_cases_csv(os.path.join(evaluated, "cases.csv"))
    assert len(table["framework"]) == 2 * 2 * 16
    cases = case_lib.load_cases(small_suite)
    # the case columns are the suite's own
    first = table["framework"] == "epsdelta-full"
    first &= table["seed"] == 0
    np.testing.assert_allclose(table["mass"][first], cases.mass, rtol=1e-7)
    np.testing.assert_array_equal(
        table["case_letter"][first], case_lib.case_letter(cases.trans_l2_error)
    )
    tries = table["reset_tries"]
    assert tries.min() >= 1 and np.all(tries == np.round(tries))
    # a cases.csv written before reset_tries existed still reads, with NaN there
    with open(os.path.join(evaluated, "cases.csv"), newline="") as handle:
        rows = list(csv.reader(handle))
    drop = rows[0].index("reset_tries")
    older = os.path.join(os.path.dirname(evaluated), "older-cases.csv")
    with open(older, "w", newline="") as handle:
        csv.writer(handle).writerows([r[:drop] + r[drop + 1 :] for r in rows])
    old = report.read_cases_csv(older)
    assert np.all(np.isnan(old["reset_tries"]))
    np.testing.assert_array_equal(old["sustained_holding"], table["sustained_holding"])
    with open(os.path.join(evaluated, "summary.json")) as handle:
        summary = json.load(handle)
    assert summary["meta"]["trained_steps"] == "99 of 99 per model"  # 3 iterations of 33
    for name in ("epsdelta-full", "epsdelta-none"):
        mine = table["framework"] == name
        entry = summary["frameworks"][name]
        assert entry["seeds"] == [0, 1]
        for group in ("box", "cylinder", "sphere", "all"):
            sel = mine & ((table["object_type"] == group) | (group == "all"))
            per_seed = [
                table["sustained_holding"][sel & (table["seed"] == s)].mean() for s in (0, 1)
            ]
            assert entry["success"][group]["mean"] == pytest.approx(np.mean(per_seed))
            se2 = 2 * np.std(per_seed, ddof=1) / np.sqrt(2)
            assert entry["success"][group]["se2"] == pytest.approx(se2)
        for letter in "ABCDEFGH":
            sel = mine & (table["case_letter"] == letter)
            assert entry["by_case"][letter]["trials"] == int(sel.sum()) == 4
    # held implies lifted; outcomes are 0/1
    assert np.all(table["sustained_holding"] <= table["sustained_lifting"])
    assert set(np.unique(table["sustained_holding"])) <= {0.0, 1.0}
    (test,) = [
        t for t in summary["t_tests"] if (t["x"], t["y"]) == ("epsdelta-full", "epsdelta-none")
    ]
    x = table["sustained_holding"][table["framework"] == "epsdelta-full"]
    y = table["sustained_holding"][table["framework"] == "epsdelta-none"]
    assert test["trials"]["n"] == 32
    assert test["trials"]["mean_difference"] == pytest.approx(np.mean(x) - np.mean(y))
    text = open(os.path.join(evaluated, "summary.md")).read()
    for heading in ("per framework and object type", "wrist-error case", "mass bin", "t-tests"):
        assert heading in text
    assert len(os.listdir(os.path.join(evaluated, "videos"))) == 2  # 1 per framework


def test_exported_actors_give_the_same_results(evaluated, small_suite, tmp_path):
    """The exported actors, run one model at a time (lax.map over chunks of 1 instead of one
    vmap over both models), give the checkpoint's episodes: the same outcomes exactly, the
    metric values to float32 rounding (XLA rounds by batch shape; delta_cur, a least-squares
    margin, amplifies it to ~1e-5 relative)."""
    out = str(tmp_path / "from_actors")
    actors = os.path.join(evaluated, "actors")
    argv = ["--actors", actors, "--cases", small_suite, "--out", out, "--physics", "c"]
    assert cli.main([*argv, "--no-plots", "--models-per-pass", "1"]) == 0
    a = report.read_cases_csv(os.path.join(evaluated, "cases.csv"))
    b = report.read_cases_csv(os.path.join(out, "cases.csv"))
    exact = ("sustained_lifting", "sustained_holding", "failed", "num_contacts", "episode_length")
    for column in runner.TABLE_COLUMNS:
        if a[column].dtype.kind == "f" and column not in exact:
            np.testing.assert_allclose(a[column], b[column], rtol=1e-4, atol=1e-6, err_msg=column)
        else:
            np.testing.assert_array_equal(a[column], b[column], err_msg=column)


def test_baselines_run_without_a_run(small_suite, tmp_path):
    out = str(tmp_path / "scripted")
    assert (
        cli.main(["--policy", "scripted", "--cases", small_suite, "--out", out, "--no-plots"]) == 0
    )
    table = report.read_cases_csv(os.path.join(out, "cases.csv"))
    assert set(table["framework"]) == {"scripted"} and len(table["seed"]) == 16
    with open(os.path.join(out, "summary.json")) as handle:  # the default config's envs
        assert json.load(handle)["meta"]["config_fingerprint"] == StudyConfig().fingerprint()
    # an earlier evaluation is not overwritten without a word (it once was)
    again = ["--policy", "scripted", "--cases", small_suite, "--out", out, "--no-plots"]
    before = os.path.getmtime(os.path.join(out, "cases.csv"))
    assert cli.main(again) == 2
    assert os.path.getmtime(os.path.join(out, "cases.csv")) == before
    # the open-loop close-and-lift holds some boxes and cylinders (physics, not a constant)
    assert 0 < table["sustained_holding"].sum() < 16
    # the analyses' shortcut to the zero action gives eval.py's episodes
    columns = ("sustained_holding", "reset_tries")
    zero = runner.zero_action_outcomes(EnvConfig(), case_lib.load_cases(small_suite), columns)
    for column in columns:
        np.testing.assert_array_equal(zero[column], table[column], err_msg=column)
    out = str(tmp_path / "random")
    argv = ["--policy", "random", "--seeds", "2", "--cases", small_suite, "--out", out]
    assert cli.main([*argv, "--no-plots"]) == 0
    table = report.read_cases_csv(os.path.join(out, "cases.csv"))
    returns = table["episode_return"].reshape(2, 16)
    assert not np.allclose(returns[0], returns[1])  # different seeds act differently


def test_a_fresh_suite_is_drawn_from_its_seed_and_written(tmp_path):
    out = str(tmp_path / "fresh")
    argv = ["--policy", "scripted", "--suite-seed", "31", "--suite-objects", "1", "--out", out]
    assert cli.main([*argv, "--no-plots"]) == 0
    drawn = case_lib.load_cases(os.path.join(out, "suite.csv"))
    expected = case_lib.generate_test_suite(31, 1)
    assert drawn.num_cases == 24
    for name in ("object_type", "dims", "mass", "wrist_error", "trans_l2_error"):
        np.testing.assert_array_equal(getattr(drawn, name), getattr(expected, name), name)
    table = report.read_cases_csv(os.path.join(out, "cases.csv"))
    np.testing.assert_allclose(table["mass"], expected.mass)
    with open(os.path.join(out, "summary.json")) as handle:
        meta = json.load(handle)["meta"]
    assert meta["cases"] == "generate_test_suite(seed=31, objects_per_type=1)"
    # another seed, other cases
    other = case_lib.generate_test_suite(32, 1)
    assert not np.allclose(other.mass, expected.mass)
    with pytest.raises(SystemExit):
        cli.main([*argv, "--cases", str(tmp_path / "other.csv")])


def test_bad_input_gives_clear_errors(small_suite, tmp_path, capsys):
    missing = str(tmp_path / "nope")
    assert cli.main(["--run", missing, "--cases", small_suite]) == 2
    assert f"run folder not found: {missing}" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    lines = open(small_suite).read().splitlines()
    cells = lines[3].split(",")
    cells[12] = "heavy"  # the mass column
    bad.write_text("\n".join([*lines[:3], ",".join(cells), *lines[4:]]) + "\n")
    assert cli.main(["--policy", "scripted", "--cases", str(bad)]) == 2
    assert "row 3, column 'mass': expected a number, got 'heavy'" in capsys.readouterr().err
    empty_run = tmp_path / "empty"
    empty_run.mkdir()
    assert cli.main(["--run", str(empty_run), "--cases", small_suite]) == 2
    assert "has no config.json" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--policy", "trained"])
    assert "needs --run RUN or --actors DIR" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--policy", "scripted", "--export"])
    assert "--export writes a run's actors" in capsys.readouterr().err


def test_named_policies_are_their_functions(small_suite):
    """eval.py's --policy names map to the public policy functions, which act as documented."""
    assert runner.POLICY_FUNCTIONS == {
        "trained": runner.trained_policy,
        "scripted": runner.zero_policy,
        "random": runner.random_policy,
    }
    assert runner.POLICIES == ("trained", "scripted", "random")
    for name, function in runner.POLICY_FUNCTIONS.items():
        assert runner.named_policy(name) is function
    with pytest.raises(ValueError, match="unknown policy 'greedy'; valid: trained, scripted"):
        runner.named_policy("greedy")
    obs = jax.random.uniform(jax.random.key(1), (5, 70))
    actor = init_actor(jax.random.key(2), NetworkConfig(obs_size=70, act_size=9, hidden=(8,)))
    key = jax.random.key(3)
    np.testing.assert_array_equal(
        runner.trained_policy(actor, obs, key), jnp.tanh(actor_apply(actor, obs)[0])
    )
    np.testing.assert_array_equal(runner.zero_policy(None, obs, key), np.zeros((5, 9)))
    random = runner.random_policy(None, obs, key)
    np.testing.assert_array_equal(random, jax.random.uniform(key, (5, 9), minval=-1.0, maxval=1.0))
    assert np.all(np.abs(random) <= 1) and not np.array_equal(
        random, runner.random_policy(None, obs, jax.random.key(4))
    )
    # the evaluator takes functions; a name is refused with the way to its function
    cases = case_lib.load_cases(small_suite)
    groups = runner.baseline_groups("scripted", 1)
    with pytest.raises(TypeError, match=r"named_policy\('scripted'\)"):
        runner.evaluate_groups(groups, cases, "scripted", physics="c")
    with pytest.raises(ValueError, match="columns must name outcome columns"):
        runner.make_evaluator(groups, cases, runner.zero_policy, "c", columns=("held",))


def test_start_states_are_the_evaluators(small_suite):
    """start_states and rollout with a model's key re-run the evaluator's episodes (the same
    outcomes; the random policy shows the policy keys too), and a StatePolicy is evaluated like
    the function it wraps."""
    cases = case_lib.load_cases(small_suite)
    (group,) = runner.baseline_groups("random", 1)
    table = runner.evaluate_groups([group], cases, runner.random_policy, physics="c")
    env = runner.case_env(group.env_config, cases, "c")
    calls = []

    def state_random(params, state, key):
        calls.append(state.info["step"].shape)
        return runner.random_policy(params, state.obs, key)

    @jax.jit
    def episodes(key):
        start = runner.start_states(env, cases, key)
        _, key_policy = runner.split_eval_key(key)
        model = runner.model_key(key_policy, jnp.uint32(0))

        def one(params):  # one model's vmap, as the evaluator's
            return runner.rollout(env, runner.StatePolicy(state_random), params, model, start)

        final, ret = jax.vmap(one)(jnp.zeros(1))
        return start, final, ret

    start, final, ret = episodes(runner.eval_key())
    assert calls and calls[0] == (16,)
    np.testing.assert_array_equal(start.info["reset_unstable"], table["reset_unstable"] > 0)
    np.testing.assert_array_equal(start.info["reset_tries"], table["reset_tries"])
    assert table["reset_tries"].min() >= 1
    for column in ("sustained_lifting", "sustained_holding", "failed", "episode_length"):
        given = final.info["step" if column == "episode_length" else column][0]
        np.testing.assert_array_equal(np.asarray(given, np.float64), table[column], column)
    # values to float32 rounding: XLA rounds the rewards' sums by the graph around them
    np.testing.assert_allclose(ret[0], table["episode_return"], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(
        final.metrics["eps_force"][0], table["eps_force"], rtol=1e-6, atol=1e-7
    )
    # a StatePolicy, and an evaluator of two columns (XLA drops the rest of the work)
    wrapped = runner.StatePolicy(lambda p, state, k: runner.random_policy(p, state.obs, k))
    columns = ("sustained_holding", "episode_return")
    (evaluate,) = runner.make_evaluator([group], cases, wrapped, "c", columns=columns)
    again = evaluate(runner.eval_key())
    assert set(again) == set(columns)
    np.testing.assert_array_equal(again["sustained_holding"][0], table["sustained_holding"])
    np.testing.assert_allclose(again["episode_return"][0], table["episode_return"], rtol=1e-6)


def test_frameworks_evaluated_apart_merge_into_the_joint_evaluation(
    evaluated, trained_run, small_suite, tmp_path, capsys
):
    """Each framework evaluated on its own, then merged, gives the joint evaluation's cases.csv
    byte for byte and its summary (rates and the t-test across the two); a framework's seeds
    evaluated apart (given last seed first) merge into its rows, the returns to float32
    rounding; parts that did not test the same thing are refused."""
    parts = {}
    for framework, seeds in (
        ("epsdelta-none", None),
        ("epsdelta-full", None),
        ("epsdelta-full", "1"),
        ("epsdelta-full", "0"),
    ):
        out = str(tmp_path / f"{framework}-{seeds or 'all'}")
        argv = ["--run", trained_run, "--frameworks", framework, "--cases", small_suite]
        argv += [] if seeds is None else ["--model-seeds", seeds]
        assert cli.main([*argv, "--out", out, "--physics", "c", "--no-plots"]) == 0
        parts[framework, seeds] = out
    split = [parts["epsdelta-none", None], parts["epsdelta-full", "1"], parts["epsdelta-full", "0"]]
    parts = [parts["epsdelta-none", None], parts["epsdelta-full", None]]
    by_seed = str(tmp_path / "by-seed")
    assert merge.main([by_seed, *split]) == 0
    joint_table = report.read_cases_csv(os.path.join(evaluated, "cases.csv"))
    seed_table = report.read_cases_csv(os.path.join(by_seed, "cases.csv"))
    for column in runner.TABLE_COLUMNS:
        if column == "episode_return":  # a vmap of one model or two sums them apart
            np.testing.assert_allclose(seed_table[column], joint_table[column], rtol=1e-6)
        else:
            np.testing.assert_array_equal(seed_table[column], joint_table[column], column)
    with open(os.path.join(by_seed, "summary.json")) as handle:
        seed_meta = json.load(handle)["meta"]
    assert [p["seeds"] for p in seed_meta["parts"]] == [
        {"epsdelta-none": [0, 1]},
        {"epsdelta-full": [1]},
        {"epsdelta-full": [0]},
    ]
    with open(os.path.join(parts[0], "cases.csv"), "rb") as source:  # a part may be gzipped
        with gzip.open(os.path.join(parts[0], "cases.csv.gz"), "wb") as target:
            target.write(source.read())
    os.remove(os.path.join(parts[0], "cases.csv"))
    merged = str(tmp_path / "merged")
    assert merge.main([merged, *parts]) == 0
    with open(os.path.join(merged, "cases.csv"), "rb") as a:
        with open(os.path.join(evaluated, "cases.csv"), "rb") as b:
            assert a.read() == b.read()
    with open(os.path.join(merged, "summary.json")) as handle:
        summary = json.load(handle)
    with open(os.path.join(evaluated, "summary.json")) as handle:
        joint = json.load(handle)
    assert summary["frameworks"] == joint["frameworks"]
    assert summary["t_tests"] == joint["t_tests"] and summary["t_tests"]
    meta = summary["meta"]
    assert meta["models"] == 4 and meta["episodes"] == 64
    assert meta["config_fingerprint"] == joint["meta"]["config_fingerprint"]
    assert [p["frameworks"] for p in meta["parts"]] == [["epsdelta-none"], ["epsdelta-full"]]
    assert meta["command"].startswith("python -m mjxgrasp.evaluate.merge")
    for name in ("summary.md", "success_vs_wrist_error.png", "success_by_object.png"):
        assert os.path.getsize(os.path.join(merged, name)) > 0
    assert merge.main([merged, *parts]) == 2  # no overwrite without --force
    capsys.readouterr()
    # a framework twice; other cases; another policy; not an evaluation at all
    assert merge.main([str(tmp_path / "twice"), parts[1], parts[1]]) == 2
    assert "epsdelta-full seed 0 is in both" in capsys.readouterr().err
    assert merge.main([str(tmp_path / "twice"), parts[1], split[1]]) == 2
    assert "epsdelta-full seed 1 is in both" in capsys.readouterr().err
    table = report.read_cases_csv(os.path.join(parts[1], "cases.csv"))
    table["framework"][:] = "eps-full"
    table["mass"] = table["mass"] * 1.5
    other = tmp_path / "other-cases"
    other.mkdir()
    report.write_cases_csv(table, str(other / "cases.csv"))
    (other / "summary.json").write_text(open(os.path.join(parts[1], "summary.json")).read())
    assert merge.main([str(tmp_path / "bad"), parts[1], str(other)]) == 2
    assert "hold different cases (column mass)" in capsys.readouterr().err
    base = str(tmp_path / "scripted")
    assert (
        cli.main(["--policy", "scripted", "--cases", small_suite, "--out", base, "--no-plots"]) == 0
    )
    capsys.readouterr()
    assert merge.main([str(tmp_path / "bad"), parts[1], base]) == 2
    assert "differ in policy" in capsys.readouterr().err
    assert merge.main([str(tmp_path / "bad"), parts[1], str(tmp_path)]) == 2
    assert "no summary.json" in capsys.readouterr().err


def _older_export(out) -> str:
    """An epsdelta-full model (zero weights) carrying the saved config of the 4-seed study of
    before issue 19 (tests/data/saved_configs.json, as committed then)."""
    with open(os.path.join(os.path.dirname(__file__), "data", "saved_configs.json")) as handle:
        fixture = json.load(handle)
    entry = fixture["exports"]["cpu-study/eval-suite"]["epsdelta-full/seed_000"]
    saved = fixture["configs"][entry["config"]]
    hidden = tuple(saved["sac"]["hidden"])
    net = NetworkConfig(obs_size=observation_size("full"), act_size=ACTION_SIZE, hidden=hidden)
    params = jax.tree_util.tree_map(
        lambda x: np.zeros((1, *x.shape), np.float32), init_actor(jax.random.key(0), net)
    )
    meta = {"study_config": saved, "fingerprint": entry["fingerprint"]}
    export_actors({"epsdelta-full": (np.array([0]), params)}, str(out), meta)
    return str(out)


def test_test_protocol_current_puts_todays_reset_on_older_models(tmp_path):
    """A model trained (and evaluated by default) under the protocol before issue 19;
    --test-protocol current gives it today's grip and retries, nothing else."""
    actors = _older_export(tmp_path / "actors")
    parser = cli.build_parser()
    base = ["--actors", actors, "--frameworks", "epsdelta-full"]
    groups, info, config = cli._groups(parser.parse_args(base))
    (trained,) = groups
    assert (trained.env_config.contact_squeeze, trained.env_config.case_reset_tries) == (0.2, 3)
    groups, info, current = cli._groups(parser.parse_args([*base, "--test-protocol", "current"]))
    (today,) = groups
    assert info["test_protocol"] == "current"
    for field in TEST_PROTOCOL_FIELDS:
        assert getattr(today.env_config, field) == getattr(EnvConfig(), field)
    untouched = dataclasses.replace(
        today.env_config, **{f: getattr(trained.env_config, f) for f in TEST_PROTOCOL_FIELDS}
    )
    assert untouched == trained.env_config  # the action scales, rewards, physics as trained
    assert current.fingerprint() != config.fingerprint()
    with pytest.raises(SystemExit):
        parser.parse_args([*base, "--test-protocol", "newest"])
    with pytest.raises(ValueError, match="valid: trained, current"):
        runner.with_test_protocol(config, "newest")


def test_model_seeds_pick_some_seeds_of_each_framework(tmp_path, capsys):
    """--model-seeds: a study's first seeds, evaluated while the rest train; a seed a framework
    lacks, a malformed list, or a baseline given it is refused by name."""
    net = NetworkConfig(obs_size=observation_size("none"), act_size=ACTION_SIZE, hidden=(8,))
    params = jax.vmap(lambda k: init_actor(k, net))(jax.random.split(jax.random.key(2), 5))
    export_actors({"epsdelta-none": (np.arange(5), params)}, str(tmp_path / "actors"))
    parser = cli.build_parser()
    base = ["--actors", str(tmp_path / "actors")]
    with pytest.warns(UserWarning, match="no study_config"):
        (group,), info, _ = cli._groups(parser.parse_args([*base, "--model-seeds", "1-2,4"]))
    np.testing.assert_array_equal(group.seeds, [1, 2, 4])
    assert info["model_seeds"] == "1-2,4"
    for leaf, full in zip(jax.tree.leaves(group.actors), jax.tree.leaves(params), strict=True):
        np.testing.assert_array_equal(np.asarray(leaf), np.asarray(full)[[1, 2, 4]])
    with (
        pytest.warns(UserWarning),
        pytest.raises(
            ValueError,
            match=r"has no models of seeds \[5, 6, 7\] \(it has seeds \[0, 1, 2, 3, 4\]\)",
        ),
    ):
        cli._groups(parser.parse_args([*base, "--model-seeds", "3-7"]))
    for argv in (
        [*base, "--model-seeds", "3-1"],
        ["--policy", "scripted", "--model-seeds", "0-3"],
    ):
        with pytest.raises(SystemExit):
            cli._check_args(parser, parser.parse_args(argv))
    err = capsys.readouterr().err
    assert "give seeds as 'A-B' (A <= B)" in err and "--model-seeds picks trained models" in err
