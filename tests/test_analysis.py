"""The analyses of mjxgrasp.analysis (and the squeezed study's own in studies/squeezed-40/) on
evaluations and models the tests make themselves."""

import dataclasses
import gzip
import importlib.util
import json
import os
import shutil

import jax
import numpy as np
import pytest
from scipy import stats

from mjxgrasp.analysis import (
    action_ablation,
    episode_ends,
    held_grip,
    seed_subsets,
    shared_losses,
    tables,
    versus_scripted,
)
from mjxgrasp.data import default_suite_path
from mjxgrasp.evaluate import export, report
from mjxgrasp.evaluate.runner import TABLE_COLUMNS
from mjxgrasp.train.config import load_config_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SQUEEZED_FILE = os.path.join(ROOT, "configs", "squeezed-reset.toml")


def _study_script(name: str, folder: str):
    """A study's own analysis script, loaded from its file (studies/ is no package)."""
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, folder, f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _table(rng: np.random.Generator, rates: dict[str, np.ndarray], cases: int) -> dict:
    """A cases table: each framework's seed s holds each case with probability rates[name][s]."""
    columns: dict[str, list] = {"framework": [], "seed": [], "case_index": [], "held": []}
    for name, per_seed in rates.items():
        for seed, rate in enumerate(per_seed):
            columns["framework"] += [name] * cases
            columns["seed"] += [seed] * cases
            columns["case_index"] += list(range(cases))
            columns["held"] += list(rng.random(cases) < rate)
    return {
        "framework": np.array(columns["framework"]),
        "seed": np.array(columns["seed"], np.int64),
        "case_index": np.array(columns["case_index"], np.int64),
        "sustained_holding": np.array(columns["held"], np.float64),
    }


def test_seed_subsets_report_the_groups_means_and_the_orderings_over_seeds():
    rng = np.random.default_rng(3)
    seeds = 8
    table = _table(
        rng,
        {
            "epsdelta-full": rng.uniform(0.8, 0.95, seeds),
            "delta-full": rng.uniform(0.3, 0.5, seeds),
        },
        cases=60,
    )
    lines = seed_subsets.subsets_report(table, [4])
    assert lines[0] == "8 seeds; groups: 2 of 4"
    held = table["sustained_holding"]
    rates = {
        name: np.array(
            [held[(table["framework"] == name) & (table["seed"] == s)].mean() for s in range(8)]
        )
        for name in ("epsdelta-full", "delta-full")
    }
    for name, per_seed in rates.items():
        groups = sorted([100 * per_seed[:4].mean(), 100 * per_seed[4:].mean()])
        line = next(line for line in lines if line.startswith(f"{name}:"))
        assert line == (
            f"{name}: {100 * per_seed.mean():.1f} % over all, "
            f"4-seed groups {groups[0]:.1f}-{groups[1]:.1f} %"
        )
    (ordering,) = [line for line in lines if " > " in line]
    # an independent reference: scipy's one-sided paired t-test over the 8 seeds
    p = stats.ttest_rel(rates["epsdelta-full"], rates["delta-full"], alternative="greater").pvalue
    diff = 100 * (rates["epsdelta-full"] - rates["delta-full"]).mean()
    assert ordering.startswith(f"epsdelta-full > delta-full: {diff:+.1f} pts, p {p:.2g} over seeds")
    # both 4-seed groups see a 45-point gap, and significantly so over their 240 trials
    assert "4 seeds: same sign 2/2" in ordering and "over trials 2/2" in ordering
    # a study still training: delta-full's seeds 4-7 are not there yet, so only seeds 0-3 group
    partial = {c: v[(table["framework"] == "epsdelta-full") | (table["seed"] < 4)]
               for c, v in table.items()}  # fmt: skip
    lines = seed_subsets.subsets_report(partial, [4, 8])
    assert lines[0] == "4 seeds (the seeds every framework holds, of 8); groups: 1 of 4"
    line = next(line for line in lines if line.startswith("epsdelta-full:"))
    mean = 100 * rates["epsdelta-full"][:4].mean()
    assert line == f"epsdelta-full: {mean:.1f} % over all, 4-seed groups {mean:.1f}-{mean:.1f} %"


def test_seed_subsets_refuse_a_folder_without_cases(tmp_path, capsys):
    with pytest.raises(SystemExit):
        seed_subsets.main([str(tmp_path)])
    assert "no cases.csv" in capsys.readouterr().err


def _eval_folder(folder, table: dict) -> None:
    """An eval.py output folder (cases.csv, summary.json) of a synthetic cases table."""
    n = len(table["framework"])
    full = {column: np.zeros(n) for column in TABLE_COLUMNS}
    full.update(table)
    full["object_type"] = np.array(["box", "cylinder", "sphere"])[table["case_index"] % 3]
    full["case_letter"] = np.array(list("ABCDEFGH"))[table["case_index"] % 8]
    full["mass"] = 0.1 + 0.01 * (table["case_index"] % 7)
    full["sustained_lifting"] = table["sustained_holding"]
    os.makedirs(folder, exist_ok=True)
    report.write_cases_csv(full, os.path.join(folder, "cases.csv"))
    report.write_summary_json(report.summarise(full), os.path.join(folder, "summary.json"))


def test_tables_read_a_gzipped_cases_file_as_the_plain_one(tmp_path):
    rng = np.random.default_rng(5)
    rates = {"epsdelta-full": rng.uniform(0.8, 0.95, 4), "delta-full": rng.uniform(0.3, 0.5, 4)}
    _eval_folder(tmp_path / "eval-suite", _table(rng, rates, cases=48))
    # the cases gzipped, as study40.sh eval leaves a merge of 280 models
    plain = tmp_path / "eval-suite" / "cases.csv"
    with open(plain, "rb") as src, gzip.open(f"{plain}.gz", "wb") as dst:
        shutil.copyfileobj(src, dst)
    rows_plain = tables._rows(str(plain.parent))
    plain.unlink()
    tables._rows.cache_clear()
    assert tables._rows(str(plain.parent)) == rows_plain
    assert len(rows_plain) == 2 * 4 * 48


def test_goal_lines_do_not_call_met_what_the_zero_action_holds_too(tmp_path):
    """epsdelta-full above the thesis's sphere figure but below the zero action: not met."""
    rng = np.random.default_rng(7)
    _eval_folder(tmp_path / "eval-suite", _table(rng, {"epsdelta-full": [0.85] * 4}, cases=48))
    zero = _table(rng, {"scripted": np.array([1.0])}, cases=48)
    _eval_folder(tmp_path / "baselines" / "scripted-suite", zero)
    with open(tmp_path / "eval-suite" / "summary.json") as handle:
        run = json.load(handle)
    with open(tmp_path / "baselines" / "scripted-suite" / "summary.json") as handle:
        scripted = json.load(handle)
    mean = run["frameworks"]["epsdelta-full"]["success"]["sphere"]["mean"]
    assert 0.623 < mean < 1.0  # above the thesis's 62.3 %, below the zero action's 100 %
    (sphere,) = [line for line in tables.goal_lines(run) if " sphere: " in line]
    assert sphere.endswith(": met")
    (sphere,) = [line for line in tables.goal_lines(run, scripted) if " sphere: " in line]
    assert sphere.endswith("as is the zero action alone (100.0 %): not met")
    text = tables.build(str(tmp_path), str(tmp_path / "baselines"))
    assert sphere in text.splitlines()


def test_the_standing_column_only_where_a_reset_left_its_object_knocked_over(tmp_path):
    """Under a reset that redraws knocked-over cases the standing success is the box and
    cylinder success again: the per-case tables leave that column out, and bring it back where
    some reset left its object over, with the success over the other trials."""
    rng = np.random.default_rng(5)
    table = _table(rng, {"epsdelta-full": [0.6, 0.8]}, cases=48)
    _eval_folder(tmp_path / "eval-suite", table)
    text = tables.build(str(tmp_path), str(tmp_path / "baselines"), per_case=True)
    assert "box / cyl, standing" not in text and "every reset left its object standing." in text
    knocked = dict(table, reset_unstable=(table["case_index"] == 0).astype(float))
    _eval_folder(tmp_path / "eval-suite", knocked)
    tables._rows.cache_clear()
    text = tables.build(str(tmp_path), str(tmp_path / "baselines"), per_case=True)
    assert "box / cyl, standing" in text
    (row,) = [line for line in text.splitlines() if line.startswith("| epsdelta-full | 2 |")]
    boxes = table["case_index"] % 3 == 0  # _eval_folder's object types
    want = 100 * table["sustained_holding"][boxes & (table["case_index"] != 0)].mean()
    assert row.split(" | ")[6].split(" / ")[0] == f"{want:.1f}"


def test_suites_table_puts_the_fresh_suite_beside_the_known_ones(tmp_path):
    rng = np.random.default_rng(9)
    study, base = tmp_path / "study", tmp_path / "baselines"
    held = {}
    evaluated = ("suite", "fresh", "unseen")
    for suffix in evaluated:  # no eval-paper: that column is left out
        rates = {"epsdelta-full": rng.uniform(0.6, 0.9, 4), "delta-full": rng.uniform(0.2, 0.4, 4)}
        table = _table(rng, rates, cases=48)
        _eval_folder(study / f"eval-{suffix}", table)
        held[suffix] = {
            name: table["sustained_holding"][table["framework"] == name].mean() for name in rates
        }
        zero = _table(rng, {"scripted": np.array([0.5])}, cases=48)
        _eval_folder(base / f"scripted-{suffix}", zero)
        held[suffix]["zero"] = zero["sustained_holding"].mean()
    for suffix, seed in (("fresh", 77), ("unseen", 78)):
        summary = study / f"eval-{suffix}" / "summary.json"
        with open(summary) as handle:
            fresh = json.load(handle)
        fresh["meta"]["cases"] = f"generate_test_suite(seed={seed}, objects_per_type=2)"
        with open(summary, "w") as handle:
            json.dump(fresh, handle)
    lines = tables.suites_table(list(tables._evaluated_suites(str(study))), str(base))
    header = lines[2]
    assert "(`fresh`, cases `generate_test_suite(seed=77, objects_per_type=2)`)" in header
    assert "(`unseen`, cases `generate_test_suite(seed=78, objects_per_type=2)`)" in header
    assert "(`suite`)" in header and "(`paper`" not in header
    rows = {line.split(" | ")[0]: line.split(" | ")[1:] for line in lines if line.startswith("| ")}
    for name in ("epsdelta-full", "delta-full"):
        cells = rows[f"| {name}"]
        assert [cell.split(" ±")[0] for cell in cells] == [
            f"{100 * held[suffix][name]:.1f}" for suffix in evaluated
        ]
    zero_cells = [cell.rstrip(" |") for cell in rows["| *zero action*"]]
    assert zero_cells == [f"{100 * held[s]['zero']:.1f}" for s in evaluated]


def test_episode_ends_find_the_cases_no_policy_can_hold(tmp_path, capsys):
    """The zero action on three of the project's cases under the squeezed reset (the cases were
    found under it): one the reset knocks over on every try, one where a finger closes to its
    limit in the reset, one it holds."""
    from mjxgrasp.env import cases as case_lib
    from mjxgrasp.evaluate import cli

    # knocked over (and a finger at its limit), a finger at its limit, held; a retry's approach
    # is drawn for the batch, so a case's reset can differ in another batch (213 stands here)
    rows = (93, 7, 0)
    suite = case_lib.load_cases(default_suite_path())
    picked = jax.tree_util.tree_map(lambda x: np.asarray(x)[list(rows)], suite)
    case_lib.save_cases(tmp_path / "cases.csv", picked)
    out = tmp_path / "eval"
    argv = ["--policy", "scripted", "--cases", str(tmp_path / "cases.csv"), "--out", str(out)]
    assert cli.main([*argv, "--config", SQUEEZED_FILE, "--no-plots", "--no-progress"]) == 0
    squeezed = load_config_file(SQUEEZED_FILE).env
    table = report.read_cases_csv(str(out / "cases.csv"))
    index, cases = episode_ends.suite_cases(table)
    np.testing.assert_allclose(cases.mass, picked.mass, rtol=1e-8)
    classes = episode_ends.reset_classes(squeezed, cases)
    np.testing.assert_array_equal(classes["knocked over"], [True, False, False])
    np.testing.assert_array_equal(classes["finger at its limit"], [True, True, False])
    row = np.searchsorted(index, table["case_index"])
    stage = episode_ends.trial_stages(table, classes, row, squeezed)
    np.testing.assert_array_equal(stage, [0, 1, -1])
    capsys.readouterr()
    episode_ends.main([str(out), "--config", SQUEEZED_FILE])  # the reset re-run under its config
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"# {out}: 3 cases"
    assert "cylinder: 1 cases, knocked over 1, a finger at its limit 0" in lines
    assert "sphere: 2 cases, knocked over 0, a finger at its limit 1" in lines
    assert any(
        line.startswith("scripted sphere: held 50.0 %, of the cases that start 100.0 %")
        for line in lines
    )
    assert any(
        line.startswith("scripted cylinder: held 0.0 %, of the cases that start -;")
        for line in lines
    )
    # an evaluation whose reset differs from this one's is refused, not tabulated
    table["reset_unstable"][:] = 0.0
    with pytest.raises(SystemExit, match="knocks over other cases"):
        episode_ends.check(table, stage, classes, row)


def _closing_export(out) -> str:
    """One epsdelta-full model that closes every finger at full speed and keeps the wrist still
    (zero weights, the head's bias only), saved under the squeezed reset's config."""
    template = export._actor_template("epsdelta-full", (256, 256))
    params = jax.tree_util.tree_map(lambda x: np.zeros((1, *x.shape), np.float32), template)
    params["head"]["b"][0, 6:9] = 10.0  # tanh(10) = 1: the proximal commands' largest step
    params["head"]["b"][0, 9:] = -5.0
    config = dataclasses.replace(
        load_config_file(SQUEEZED_FILE), frameworks=("epsdelta-full",), seeds=1
    )
    meta = {"study_config": config.to_dict(), "fingerprint": config.fingerprint()}
    export.export_actors({"epsdelta-full": (np.array([0]), params)}, str(out), meta)
    return str(out)


@pytest.fixture(scope="module")
def closing_eval(tmp_path_factory):
    """The closing model's export, three cases of the project's suite (rows 167 and 239, two
    cuboids where closing ends the refinement early, and row 0, a sphere it holds) and eval.py's
    output of the model on them: (actors folder, cases file, eval folder)."""
    from mjxgrasp.env import cases as case_lib
    from mjxgrasp.evaluate import cli

    root = tmp_path_factory.mktemp("closing")
    actors = _closing_export(root / "actors")
    suite = case_lib.load_cases(default_suite_path())
    picked = jax.tree_util.tree_map(lambda x: np.asarray(x)[[167, 239, 0]], suite)
    cases = str(root / "cases.csv")
    case_lib.save_cases(cases, picked)
    out = root / "eval"
    argv = ["--actors", actors, "--frameworks", "epsdelta-full", "--cases", cases]
    assert cli.main([*argv, "--out", str(out), "--no-plots", "--no-progress"]) == 0
    return actors, cases, out


def test_episode_ends_name_the_rule_that_ended_each_early_refinement(closing_eval):
    """A model that closes its fingers throughout (trained, and so tested, under the squeezed
    reset), on two cuboids where that ends the refinement early and a sphere it holds: the re-run
    gives eval.py's episodes, and each early end is one of the env's two rules."""
    actors, _, out = closing_eval
    table = report.read_cases_csv(str(out / "cases.csv"))
    seed0 = table["seed"] == 0
    order = np.argsort(table["case_index"][seed0])
    lengths = table["episode_length"][seed0][order]
    assert lengths[0] <= 15 and lengths[1] <= 15 and lengths[2] == 27  # 2 refinements end early
    lines = episode_ends.refine_end_causes(str(out), actors, "epsdelta-full", [0])
    box = next(line for line in lines if line.startswith("box"))
    counts = [int(cell.rsplit(" ", 1)[1]) for cell in box.split(": ", 1)[1].split(", ")]
    assert box.startswith("box (2 trials)") and sum(counts) == 2
    assert "sphere (1 trials): object moved 0, finger past its limit 0, both 0" in lines


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # no cylinder: its rate is nan
def test_action_ablation_reproduces_eval_and_masks_each_part(closing_eval, capsys):
    """The closing model (wrist still, fingers closing) with parts of its action zeroed: the
    whole policy gives eval.py's success case by case, the fingers alone the same, and the
    wrist alone the zero action's, which differs (it keeps the cuboids' refinement going)."""
    from mjxgrasp.env import cases as case_lib

    actors, cases_path, out = closing_eval
    variants = "policy,fingers,wrist,zero"
    argv = [actors, "--frameworks", "epsdelta-full", "--variants", variants, "--cases", cases_path]
    action_ablation.main(argv)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"epsdelta-full, 1 seeds, 3 cases ({cases_path})"
    success = {
        line.split(": ", 1)[0]: line.split(": ", 1)[1].rsplit(" (", 1)[0] for line in lines[1:]
    }
    assert list(success) == [action_ablation.VARIANTS[v][0] for v in variants.split(",")]
    table = report.read_cases_csv(str(out / "cases.csv"))
    held = table["sustained_holding"][np.argsort(table["case_index"])] > 0.5
    cases = case_lib.load_cases(cases_path)
    letters = case_lib.case_letter(cases.trans_l2_error)
    expected = report.success_line(held, np.asarray(cases.object_type), letters)
    assert success["the policy"] == expected
    assert success["fingers only"] == expected
    assert success["wrist only"] == success["zero action"] != expected


def test_held_grip_splits_the_force_of_eval_s_own_episodes(closing_eval, capsys):
    """The closing model's held sphere ends with its fingers commanded to their limit: every
    finger that touches is at its effort limit, the force per link sums to eval.py's summed
    contact force, and a table whose held trials differ is refused."""
    from mjxgrasp.env import cases as case_lib
    from mjxgrasp.evaluate import export, runner

    actors, cases_path, out = closing_eval
    table = report.read_cases_csv(str(out / "cases.csv"))
    study = export.exported_study_config(actors)
    config = study.env_config("epsdelta-full")
    seeds, params = export.load_exported_actors(actors)["epsdelta-full"]
    cases = case_lib.load_cases(cases_path)
    figures = held_grip.run_models(config, cases, runner.trained_policy, params, seeds)
    order = np.argsort(table["case_index"])
    np.testing.assert_array_equal(figures["held"][0], table["sustained_holding"][order])
    sphere = 2  # row 0 of the project's suite, the one case it holds
    assert figures["held"][0, sphere] == 1
    parts = sum(figures[k][0, sphere] for k in ("palm", "proximal", "distal"))
    np.testing.assert_allclose(parts, figures["total"][0, sphere], rtol=1e-5)
    np.testing.assert_allclose(
        figures["total"][0, sphere], table["contact_force_sum"][order][sphere], rtol=1e-4
    )
    assert figures["saturated"][0, sphere] >= 2  # commanded to pi, stopped at the sphere
    held_grip.main([actors, "--cases", cases_path, "--seeds", "0", "--check", str(out)])
    lines = capsys.readouterr().out.splitlines()
    (line,) = [line for line in lines if line.startswith("epsdelta-full sphere:")]
    assert line.startswith("epsdelta-full sphere: 1 held trials; median force palm ")
    assert "(100 % of trials 2 or 3)" in line
    assert "epsdelta-full box: no held trials" in lines
    assert any(line.startswith("zero action sphere:") for line in lines)
    flipped = dict(table)
    flipped["sustained_holding"] = 1.0 - table["sustained_holding"]
    with pytest.raises(ValueError, match="not the same episodes"):
        held_grip.check_held(figures, flipped, "epsdelta-full", seeds)


def _versus_folders(tmp_path, rng) -> tuple[dict, dict]:
    """A trained evaluation (two frameworks, three seeds) and the zero action's (one seed) of
    the same 48 cases, as eval.py folders under tmp_path; their tables."""
    trained = _table(rng, {"epsdelta-full": [0.9, 0.8, 0.85], "delta-full": [0.4, 0.5, 0.3]}, 48)
    zero = _table(rng, {"scripted": np.array([0.6])}, cases=48)
    _eval_folder(tmp_path / "eval-suite", trained)
    _eval_folder(tmp_path / "scripted-suite", zero)
    return trained, zero


def test_versus_scripted_counts_trials_won_and_lost_against_the_zero_action(tmp_path, capsys):
    rng = np.random.default_rng(11)
    trained, zero = _versus_folders(tmp_path, rng)
    # the zero action's cases gzipped: read as the plain file
    plain = tmp_path / "scripted-suite" / "cases.csv"
    with open(plain, "rb") as src, gzip.open(f"{plain}.gz", "wb") as dst:
        shutil.copyfileobj(src, dst)
    plain.unlink()
    versus_scripted.main([str(tmp_path / "eval-suite"), str(tmp_path / "scripted-suite")])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":", 1)[0] for line in lines] == ["epsdelta-full", "delta-full"]
    base = zero["sustained_holding"][np.argsort(zero["case_index"])] > 0.5
    letters = np.array(list("ABCDEFGH"))
    for name, line in zip(("epsdelta-full", "delta-full"), lines, strict=True):
        mine = trained["framework"] == name
        held = trained["sustained_holding"][mine] > 0.5
        theirs = base[trained["case_index"][mine]]
        letter = letters[trained["case_index"][mine] % 8]
        by_case = " ".join(
            f"{c} {100 * held[letter == c].mean():.0f}/{100 * theirs[letter == c].mean():.0f}"
            for c in letters
        )
        assert line == (
            f"{name}: won {np.sum(held & ~theirs)}, lost {np.sum(~held & theirs)} of "
            f"{mine.sum()} trials; held % by case (trained/zero action): {by_case}"
        )


def test_versus_scripted_refuses_a_folder_without_cases(tmp_path, capsys):
    _versus_folders(tmp_path, np.random.default_rng(12))
    with pytest.raises(SystemExit):
        versus_scripted.main([str(tmp_path / "eval-suite"), str(tmp_path / "nothing")])
    assert "no cases.csv" in capsys.readouterr().err


def _held_table(held: dict[str, np.ndarray]) -> dict:
    """A cases table from each framework's (seeds, cases) 0/1 matrix of held trials."""
    columns: dict[str, list] = {"framework": [], "seed": [], "case_index": [], "held": []}
    for name, matrix in held.items():
        for seed, row in enumerate(matrix):
            columns["framework"] += [name] * len(row)
            columns["seed"] += [seed] * len(row)
            columns["case_index"] += list(range(len(row)))
            columns["held"] += list(row)
    return {
        "framework": np.array(columns["framework"]),
        "seed": np.array(columns["seed"], np.int64),
        "case_index": np.array(columns["case_index"], np.int64),
        "sustained_holding": np.array(columns["held"], np.float64),
    }


def test_shared_losses_find_the_cases_every_framework_loses(tmp_path, capsys):
    ones = np.ones((4, 10))
    ones[:, 8:] = 0  # cases 8 and 9: no framework holds them
    eps = ones.copy()
    eps[2:, 0] = 0  # eps-full loses case 0 in seeds 2-3
    binary = ones.copy()
    binary[3, 1:] = 0  # binary-full's seed 3 holds only case 0
    table = _held_table({"epsdelta-full": ones, "eps-full": eps, "binary-full": binary})
    cases = table["case_index"]
    table["reset_unstable"] = (cases == 8).astype(np.float64)  # every reset try knocked it over
    table["episode_length"] = np.where(cases == 9, 1.0, 27.0)  # ended after step 1
    _eval_folder(tmp_path / "eval-paper", table)
    shared_losses.main([str(tmp_path / "eval-paper")])
    lines = capsys.readouterr().out.splitlines()
    spread = {line.split(" (")[0].strip(): line for line in lines if "seeds):" in line}
    assert spread["binary-full"].endswith(
        "10-20 %: 1, 80-90 %: 3; 3 seeds at or above 50 % hold 80.0 %, "
        "1 seed below 50 % hold 10.0 %"
    )
    assert spread["epsdelta-full"].endswith("80-90 %: 4; 4 seeds at or above 50 % hold 80.0 %")
    per_case = {
        "epsdelta-full": ones.mean(0),
        "eps-full": eps.mean(0),
        "binary-full": binary.mean(0),
    }
    # an independent reference for the correlation: scipy's Pearson r over the 10 cases
    r = stats.pearsonr(per_case["epsdelta-full"], per_case["eps-full"]).statistic
    # x's lost trials: 8 on cases 8-9, which eps-full loses in every seed
    assert (
        f"  epsdelta-full > eps-full: r = {r:.2f}, 100 % of epsdelta-full's 8 lost trials" in lines
    )
    # eps-full loses 10 trials, 8 of them on cases binary-full loses in more than half its seeds
    r = stats.pearsonr(per_case["eps-full"], per_case["binary-full"]).statistic
    assert f"  eps-full > binary-full: r = {r:.2f}, 80 % of eps-full's 10 lost trials" in lines
    # case 8 is a sphere of letter A, case 9 a box of letter B (_eval_folder's types and letters)
    assert (
        "Hard cases (no framework holds them in more than 25 % of its seeds): 2 of 10 "
        "(box B: 1, sphere A: 1)" in lines
    )
    assert (
        "  their trials: 50 % knocked over by every reset try, 50 % ended after step 1 (a finger "
        "the reset left above the joint limit), 0 % later" in lines
    )
    assert "  binary-full: 53 % of its 15 lost trials are on them" in lines
    assert "  eps-full: 80 % of its 10 lost trials are on them" in lines
    # every other case is held in at least half the seeds: --hard 0 finds the same two cases
    full = report.read_cases_csv(report.cases_file(str(tmp_path / "eval-paper")))
    assert any("2 of 10 (box B" in line for line in shared_losses.shared_losses_report(full, 0.0))


def test_shared_losses_refuse_a_share_outside_zero_to_one(tmp_path, capsys):
    with pytest.raises(SystemExit):
        shared_losses.main([str(tmp_path), "--hard", "1.5"])
    assert "--hard must be in [0, 1), got 1.5" in capsys.readouterr().err
    with pytest.raises(ValueError, match="hard must be in"):
        shared_losses.shared_losses_report(_held_table({"eps-full": np.ones((2, 3))}), -0.1)


def test_reset_protocol_report_counts_each_kind_of_reset():
    protocol = _study_script("reset_protocol", os.path.join("studies", "squeezed-40"))
    cases = type("Cases", (), {"object_type": np.array([0, 0, 0, 0, 1, 2])})()
    outcome = {
        "held": np.array([True, False, False, True, True, False]),
        "unstable": np.array([False, True, False, False, False, False]),
        "tries": np.array([1, 8, 1, 3, 1, 2]),
        "length": np.array([27, 1, 1, 27, 27, 21]),
    }
    line = protocol.report("suite", cases, outcome)
    assert line == (
        "suite: box 50.0 % (standing 66.7 % of 3; knocked over 1, stood on a retry 1, "
        "standing but over at the first step 1) | cylinder 100.0 % (standing 100.0 % of 1; "
        "knocked over 0, stood on a retry 0, standing but over at the first step 0) | "
        "sphere 0.0 % (standing 0.0 % of 1; knocked over 0, stood on a retry 1, standing but "
        "over at the first step 0)"
    )


def test_thesis_reset_goals_test_the_margin_and_the_zero_action_over_seeds():
    """Issue 34's goals in the thesis-reset report: 'x above y by 30 points' is a one-sided
    paired test over seeds of x - 0.30 against y, and a framework against the zero action a test
    of its per-seed rates against that one rate; both as scipy computes them."""
    goals = _study_script("report", "studies/thesis-reset")
    rng = np.random.default_rng(3)
    x_rates, y_rates = rng.uniform(0.75, 0.9, 12), rng.uniform(0.35, 0.5, 12)
    table = _table(rng, {"epsdelta-full": x_rates, "binary-full": y_rates}, cases=240)
    mine = {
        name: np.array(
            [
                table["sustained_holding"][
                    (table["framework"] == name) & (table["seed"] == s)
                ].mean()
                for s in range(12)
            ]
        )
        for name in ("epsdelta-full", "binary-full")
    }
    diff, p, met = goals.ordering_goal(table, "epsdelta-full", "binary-full", 30.0)
    expected = stats.ttest_rel(
        mine["epsdelta-full"] - 0.30, mine["binary-full"], alternative="greater"
    )
    assert diff == pytest.approx(100 * np.mean(mine["epsdelta-full"] - mine["binary-full"]))
    assert p == pytest.approx(expected.pvalue) and met == (expected.pvalue < 0.01)
    # the same pair against a margin it cannot clear is not met, however small its p without one
    _, p_far, met_far = goals.ordering_goal(table, "epsdelta-full", "binary-full", 60.0)
    assert p_far > 0.99 and not met_far
    diff, p, met = goals.zero_goal(table, "binary-full", 0.30)
    expected = stats.ttest_1samp(mine["binary-full"], 0.30, alternative="greater")
    assert diff == pytest.approx(100 * (mine["binary-full"].mean() - 0.30))
    assert p == pytest.approx(expected.pvalue) and met
    assert not goals.zero_goal(table, "binary-full", 0.60)[2]
    # the held force: the median over held trials only, per object type ("-" where none held)
    table["object_type"] = np.array(["box", "cylinder", "sphere"])[table["case_index"] % 3]
    table["contact_force_sum"] = rng.uniform(5.0, 120.0, len(table["seed"]))
    table["sustained_holding"][table["object_type"] == "sphere"] = 0.0
    mine = (table["framework"] == "epsdelta-full") & (table["sustained_holding"] > 0.5)
    box = np.median(table["contact_force_sum"][mine & (table["object_type"] == "box")])
    cylinder = np.median(table["contact_force_sum"][mine & (table["object_type"] == "cylinder")])
    assert goals.held_force(table, "epsdelta-full") == f"{box:.1f} / {cylinder:.1f} / -"
    with pytest.raises(ValueError, match="give seeds as 'A-B'"):
        goals.parse_seeds("3-1")
