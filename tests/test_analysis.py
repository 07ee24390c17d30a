"""Analysis scripts of docs/RESULTS.md that compute figures from committed evaluations."""

import gzip
import importlib.util
import json
import os
import shutil

import jax
import numpy as np
import pytest
from scipy import stats

from mjxgrasp.data import default_suite_path
from mjxgrasp.evaluate import report
from mjxgrasp.evaluate.runner import TABLE_COLUMNS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _script(name: str):
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(ROOT, "analysis", f"{name}.py")
    )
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
    subsets = _script("seed_subsets")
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
    lines = subsets.subsets_report(table, [4])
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


def test_seed_subsets_refuse_a_folder_without_cases(tmp_path, capsys):
    subsets = _script("seed_subsets")
    with pytest.raises(SystemExit):
        subsets.main([str(tmp_path)])
    assert "no cases.csv or cases.csv.gz" in capsys.readouterr().err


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


def test_earlier_studies_table_puts_the_seed_groups_beside_the_earlier_studies(tmp_path):
    tables = _script("results_tables")
    rng = np.random.default_rng(5)
    many = {"epsdelta-full": rng.uniform(0.8, 0.95, 8), "delta-full": rng.uniform(0.3, 0.5, 8)}
    _eval_folder(tmp_path / "study" / "eval-suite", _table(rng, many, cases=48))
    earlier = tmp_path / "earlier"
    # the 4-seed study has only epsdelta-full; the 8-seed one is not evaluated on this suite
    four = _table(rng, {"epsdelta-full": rng.uniform(0.2, 0.3, 4)}, cases=48)
    _eval_folder(earlier / "cpu-study-suite", four)
    zero = _table(rng, {"scripted": np.array([0.5])}, cases=48)
    _eval_folder(earlier / "scripted-suite", zero)
    # the study's cases gzipped, as study40.sh eval leaves a merge of 280 models
    plain = tmp_path / "study" / "eval-suite" / "cases.csv"
    with open(plain, "rb") as src, gzip.open(f"{plain}.gz", "wb") as dst:
        shutil.copyfileobj(src, dst)
    rows_plain = tables._rows(str(plain.parent))
    plain.unlink()
    tables._rows.cache_clear()
    assert tables._rows(str(plain.parent)) == rows_plain
    text = tables.earlier_studies(str(tmp_path / "study"), str(earlier), sizes=(4,))
    assert "thesis's own" not in text  # no eval-paper: that suite is left out
    rows = {line.split(" | ")[0]: line.split(" | ") for line in text.splitlines() if "|" in line}
    held = report.read_cases_csv(f"{plain}.gz")

    def seed_means(name):
        mine = held["framework"] == name
        return np.array(
            [held["sustained_holding"][mine & (held["seed"] == s)].mean() for s in range(8)]
        )

    epsdelta, delta = seed_means("epsdelta-full"), seed_means("delta-full")
    row = rows["| epsdelta-full"]
    four_held = four["sustained_holding"]
    assert row[1].startswith(f"{100 * four_held.mean():.1f} ± ")
    assert row[2] == "not evaluated"
    assert row[3].startswith(f"{100 * epsdelta.mean():.1f} ± ")
    groups = sorted([100 * epsdelta[:4].mean(), 100 * epsdelta[4:].mean()])
    assert row[4] == f"{groups[0]:.1f}-{groups[1]:.1f} |"
    assert rows["| delta-full"][1] == "not evaluated"
    zero_row = rows["| *zero action*"]
    # one policy for every column of models, no seed groups
    zero_held = f"{100 * zero['sustained_holding'].mean():.1f}"
    assert [cell.split(" ±")[0] for cell in zero_row[1:4]] == [zero_held] * 3
    assert zero_row[4] == "- |"
    ordering = rows["| epsdelta-full > delta-full"]
    p = stats.ttest_rel(epsdelta, delta, alternative="greater").pvalue
    assert ordering[3] == f"{100 * (epsdelta - delta).mean():+.1f}, p {p:.2g}"
    assert ordering[1] == "-"  # the 4-seed study had no delta-full to order against
    halves = (slice(0, 4), slice(4, 8))
    assert (epsdelta - delta).mean() > 0
    same = sum((epsdelta - delta)[h].mean() > 0 for h in halves)
    significant = sum(
        stats.ttest_rel(epsdelta[h], delta[h], alternative="greater").pvalue < 0.01 for h in halves
    )
    assert (same, significant) == (2, 2)  # a 45-point gap: each 4-seed group finds it
    assert ordering[4] == f"{same} / {significant} |"


def test_readme_table_puts_the_fresh_suite_beside_the_known_ones(tmp_path):
    tables = _script("results_tables")
    rng = np.random.default_rng(9)
    study, base = tmp_path / "study", tmp_path / "baselines"
    held = {}
    for suffix in ("suite", "fresh"):  # no eval-paper: that column is left out
        rates = {"epsdelta-full": rng.uniform(0.6, 0.9, 4), "delta-full": rng.uniform(0.2, 0.4, 4)}
        table = _table(rng, rates, cases=48)
        _eval_folder(study / f"eval-{suffix}", table)
        held[suffix] = {
            name: table["sustained_holding"][table["framework"] == name].mean() for name in rates
        }
        zero = _table(rng, {"scripted": np.array([0.5])}, cases=48)
        _eval_folder(base / f"scripted-{suffix}", zero)
        held[suffix]["zero"] = zero["sustained_holding"].mean()
    summary = study / "eval-fresh" / "summary.json"
    with open(summary) as handle:
        fresh = json.load(handle)
    fresh["meta"]["cases"] = "generate_test_suite(seed=77, objects_per_type=2)"
    with open(summary, "w") as handle:
        json.dump(fresh, handle)
    lines = tables.suites_table(list(tables._evaluated_suites(str(study))), str(base))
    header = lines[2]
    assert "(`fresh`, cases `generate_test_suite(seed=77, objects_per_type=2)`)" in header
    assert "(`suite`)" in header and "(`paper`" not in header
    rows = {line.split(" | ")[0]: line.split(" | ")[1:] for line in lines if line.startswith("| ")}
    for name in ("epsdelta-full", "delta-full"):
        cells = rows[f"| {name}"]
        assert [cell.split(" ±")[0] for cell in cells] == [
            f"{100 * held[suffix][name]:.1f}" for suffix in ("suite", "fresh")
        ]
    zero_cells = [cell.rstrip(" |") for cell in rows["| *zero action*"]]
    assert zero_cells == [f"{100 * held[s]['zero']:.1f}" for s in ("suite", "fresh")]


def test_physics_fix_table_leaves_out_the_suites_nothing_was_re_run_on(tmp_path):
    tables = _script("results_tables")
    rng = np.random.default_rng(11)
    fixed = _table(rng, {"epsdelta-full": rng.uniform(0.6, 0.9, 4)}, cases=48)
    committed = _table(rng, {"epsdelta-full": rng.uniform(0.2, 0.4, 4)}, cases=48)
    _eval_folder(tmp_path / "physics-fix" / "cpu-study-suite", fixed)
    _eval_folder(tmp_path / "cpu-study" / "eval-suite", committed)
    text = tables.physics_fix(str(tmp_path / "physics-fix"))
    assert text.startswith("On the project's seeded 240 cases")
    assert "thesis's own" not in text and "fresh" not in text  # nothing re-run on those
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| cpu-study")]
    by_name = {row[0]: row for row in rows}
    row = by_name["| cpu-study (thesis settings, 4 seeds)"]
    assert row[5].startswith(f"{100 * fixed['sustained_holding'].mean():.1f} ± ")
    assert row[6].startswith(f"{100 * committed['sustained_holding'].mean():.1f} ± ")
    # a study of an evaluated suite that was not re-run is named, not dropped
    assert by_name["| cpu-study-wrist (half wrist, 8 seeds)"][1] == "not evaluated yet"


def test_episode_ends_find_the_cases_no_policy_can_hold(tmp_path):
    """The zero action on three of the project's cases: one the reset knocks over on every try,
    one where a finger closes to its limit in the reset, one it holds (docs/RESULTS.md)."""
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
    assert cli.main([*argv, "--no-plots", "--no-progress"]) == 0
    ends = _script("episode_ends")
    table = report.read_cases_csv(str(out / "cases.csv"))
    index, cases = ends.suite_cases(table)
    np.testing.assert_allclose(cases.mass, picked.mass, rtol=1e-8)
    classes = ends.reset_classes(ends.EnvConfig(), cases)
    np.testing.assert_array_equal(classes["knocked over"], [True, False, False])
    np.testing.assert_array_equal(classes["finger at its limit"], [True, True, False])
    row = np.searchsorted(index, table["case_index"])
    stage = ends.trial_stages(table, classes, row, ends.EnvConfig())
    np.testing.assert_array_equal(stage, [0, 1, -1])
    lines = ends.stage_report(str(out))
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
        ends.check(table, stage, classes, row)


def test_episode_ends_name_the_rule_that_ended_each_early_refinement(tmp_path):
    """Committed models (results/study-40) on two cuboids that their seed 0 pushes out of the
    grasp in refinement on the project's suite (rows 167 and 239) and a sphere it holds: the
    re-run gives eval.py's episodes, and each early end is one of the env's two rules."""
    from mjxgrasp.env import cases as case_lib
    from mjxgrasp.evaluate import cli

    actors = os.path.join(ROOT, "results", "study-40", "eval-suite", "actors")
    suite = case_lib.load_cases(default_suite_path())
    picked = jax.tree_util.tree_map(lambda x: np.asarray(x)[[167, 239, 0]], suite)
    case_lib.save_cases(tmp_path / "cases.csv", picked)
    out = tmp_path / "eval"
    argv = [
        "--actors",
        actors,
        "--frameworks",
        "epsdelta-full",
        "--cases",
        str(tmp_path / "cases.csv"),
    ]
    assert cli.main([*argv, "--out", str(out), "--no-plots", "--no-progress"]) == 0
    table = report.read_cases_csv(str(out / "cases.csv"))
    seed0 = table["seed"] == 0
    order = np.argsort(table["case_index"][seed0])
    lengths = table["episode_length"][seed0][order]
    assert lengths[0] <= 15 and lengths[1] <= 15 and lengths[2] == 27  # 2 refinements end early
    lines = _script("episode_ends").refine_end_causes(str(out), actors, "epsdelta-full", [0])
    box = next(line for line in lines if line.startswith("box"))
    counts = [int(cell.rsplit(" ", 1)[1]) for cell in box.split(": ", 1)[1].split(", ")]
    assert box.startswith("box (2 trials)") and sum(counts) == 2
    assert "sphere (1 trials): object moved 0, finger past its limit 0, both 0" in lines


def test_reset_protocol_report_counts_each_kind_of_reset():
    protocol = _script("reset_protocol")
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
