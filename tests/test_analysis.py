"""Analysis scripts of docs/RESULTS.md that compute figures from committed evaluations."""

import importlib.util
import os

import numpy as np
import pytest
from scipy import stats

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
