"""eval.py end to end: train 2 frameworks x 2 seeds briefly, test them on 16 cases, and check that
every output exists and agrees with the others; the statistics against scipy; bad input."""

import json
import os

import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats as scipy_stats

from mjxgrasp.env import cases as case_lib
from mjxgrasp.evaluate import cli, report, runner
from mjxgrasp.evaluate.stats import paired_t_test, success_rate
from mjxgrasp.train.study import config_from_dict, run_study

SUITE = os.path.join(os.path.dirname(__file__), "..", "configs", "test_suite.csv")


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


@pytest.fixture(scope="module")
def evaluated(trained_run, small_suite, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("eval") / "eval")
    argv = ["--run", trained_run, "--cases", small_suite, "--out", out, "--physics", "c"]
    assert cli.main([*argv, "--render", "1", "--export"]) == 0
    return out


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
    # an earlier evaluation is not overwritten without a word (it once was)
    again = ["--policy", "scripted", "--cases", small_suite, "--out", out, "--no-plots"]
    before = os.path.getmtime(os.path.join(out, "cases.csv"))
    assert cli.main(again) == 2
    assert os.path.getmtime(os.path.join(out, "cases.csv")) == before
    # the open-loop close-and-lift holds some boxes and cylinders (physics, not a constant)
    assert 0 < table["sustained_holding"].sum() < 16
    out = str(tmp_path / "random")
    argv = ["--policy", "random", "--seeds", "2", "--cases", small_suite, "--out", out]
    assert cli.main([*argv, "--no-plots"]) == 0
    table = report.read_cases_csv(os.path.join(out, "cases.csv"))
    returns = table["episode_return"].reshape(2, 16)
    assert not np.allclose(returns[0], returns[1])  # different seeds act differently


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


def test_a_policy_function_is_evaluated_like_the_named_policy(small_suite):
    """evaluate_groups takes policy(actor, obs, key) -> actions (brax's policies go in so):
    a function giving the zero action reproduces the scripted baseline's episodes."""
    cases = case_lib.load_cases(small_suite)
    groups = runner.baseline_groups("scripted", 1)
    named = runner.evaluate_groups(groups, cases, "scripted", physics="c")
    calls = []

    def zero(actor, obs, key):
        calls.append(obs.shape)
        return jnp.zeros((obs.shape[0], 9))

    given = runner.evaluate_groups(groups, cases, zero, physics="c")
    assert calls and calls[0] == (16, 70)
    for column in ("sustained_holding", "episode_return", "eps_force"):
        np.testing.assert_array_equal(given[column], named[column])
    with pytest.raises(ValueError, match="or a function policy"):
        runner.evaluate_groups(groups, cases, "greedy", physics="c")
