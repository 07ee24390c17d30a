"""The thesis-reset study's tables, from merged evaluations (eval-SUITE/ folders).

Writes the block between `<!-- NAME:begin -->` and `<!-- NAME:end -->` of --report: per suite,
success per framework and object type (mean ± 2 SE over seeds) beside the zero action and the
random policy under the same reset (--baselines) and the thesis's figures; the median summed
contact force at the end of held trials; the thesis's orderings as one-sided paired t-tests over
seeds (n - 1 dof) and over trials; with --goals, issue 34's goals checked one by one
(--goals-only: the held force and the goals alone, for the study, whose success tables and
orderings analysis.tables writes). Every figure is computed from the cases tables (--seeds keeps
some seeds only: the pilot is seeds 0-3 of the study), none is typed by hand.

    python studies/thesis-reset/report.py --evals studies/thesis-reset --seeds 0-3 \\
        --baselines studies/thesis-reset/baselines --report studies/thesis-reset/README.md \\
        --block pilot
    python studies/thesis-reset/report.py --evals studies/thesis-reset --goals-only \\
        --baselines studies/thesis-reset/baselines --report studies/thesis-reset/README.md \\
        --block goals
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.evaluate import thesis
from mjxgrasp.evaluate.report import cases_file, read_cases_csv, summarise
from mjxgrasp.evaluate.stats import paired_t_test, seed_rates, select_seeds

SUITES = {
    "suite": "the project's suite (mjxgrasp/data/test_suite.csv)",
    "paper": "the thesis's cases (paper_test_cases.csv)",
    "fresh": "the fresh suite (seed 1985471)",
    "unseen": "the unseen suite, drawn once the models were final",
}
GROUPS = (*OBJECT_TYPES, "all")
# issue 34's goals: on these suites, at this significance over seeds
GOAL_SUITES = ("paper", "fresh", "unseen")
SIGNIFICANCE = 0.01
GOAL_ORDERINGS = (  # (x, y, margin in points): x above y by more than the margin
    ("epsdelta-full", "binary-full", 30.0),
    ("epsdelta-full", "eps-full", 0.0),
    ("epsdelta-full", "delta-full", 0.0),
    ("epsdelta-normal", "epsdelta-none", 0.0),
    ("epsdelta-normal", "epsdelta-binary", 0.0),
)
AIM = {"box": 97.0, "cylinder": 95.0, "sphere": 75.0}


def _load(path: str) -> dict | None:
    if not os.path.isfile(path):
        return None
    with open(path) as handle:
        return json.load(handle)


def _rate(entry: dict) -> str:
    mean, se2 = entry.get("mean"), entry.get("se2")
    if mean is None:
        return "-"
    return f"{100 * mean:.1f}" + (f" ± {100 * se2:.1f}" if se2 else "")


def parse_seeds(text: str | None) -> np.ndarray | None:
    """'A-B' -> the seeds A..B; None -> every seed."""
    if text is None:
        return None
    first, _, last = text.partition("-")
    if not (first.isdigit() and last.isdigit() and int(first) <= int(last)):
        raise ValueError(f"--seeds {text!r}: give seeds as 'A-B' with A <= B")
    return np.arange(int(first), int(last) + 1)


def load_suite(evals: str, suite: str, seeds: np.ndarray | None):
    """(folder, cases table, summary) of a merged evaluation, restricted to `seeds`; None where
    the suite was not evaluated."""
    folder = os.path.join(evals, f"eval-{suite}")
    if not os.path.isfile(os.path.join(folder, "summary.json")):
        return None
    table = read_cases_csv(cases_file(folder))
    if seeds is not None:
        missing = sorted(set(seeds.tolist()) - set(np.unique(table["seed"]).tolist()))
        if missing:
            raise ValueError(f"{folder} has no models of seeds {missing}")
        table = select_seeds(table, seeds)
    return folder, table, summarise(table)


def held_force(table: dict[str, np.ndarray], framework: str) -> str:
    """Median summed contact force (N) at the end of a framework's held trials, per object."""
    mine = (table["framework"] == framework) & (table["sustained_holding"] > 0.5)
    cells = []
    for name in OBJECT_TYPES:
        held = mine & (table["object_type"] == name)
        cells.append(f"{np.median(table['contact_force_sum'][held]):.1f}" if held.any() else "-")
    return " / ".join(cells)


def _thesis(framework: str) -> str:
    figures = thesis.SUCCESS.get(framework, {})
    return " / ".join(f"{figures[g]:.1f}" if g in figures else "-" for g in GROUPS)


def _zero(baselines: str, suite: str) -> float | None:
    """The zero action's success on all objects of a suite."""
    base = _load(os.path.join(baselines, f"scripted-{suite}", "summary.json"))
    return None if base is None else base["frameworks"]["scripted"]["success"]["all"]["mean"]


def suite_lines(loaded, baselines: str, suite: str) -> list[str]:
    folder, table, summary = loaded
    lines = [
        f"**{SUITES[suite]}** (`{folder}`), % sustained holding:",
        "",
        "| framework | seeds | box | cylinder | sphere | all | held force box / cyl / sphere (N) "
        "| thesis box / cyl / sphere / all |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, entry in sorted(summary["frameworks"].items()):
        cells = " | ".join(_rate(entry["success"][g]) for g in GROUPS)
        lines.append(
            f"| {name} | {len(entry['seeds'])} | {cells} | {held_force(table, name)} | "
            f"{_thesis(name)} |"
        )
    for policy, label in (("scripted", "*zero action*"), ("random", "*random*")):
        base = _load(os.path.join(baselines, f"{policy}-{suite}", "summary.json"))
        if base is None:
            continue
        (entry,) = base["frameworks"].values()
        cells = " | ".join(_rate(entry["success"][g]) for g in GROUPS)
        lines.append(f"| {label} | {len(entry['seeds'])} | {cells} | (baselines.md) | |")
    lines.append("")
    return lines


def ordering_lines(loaded: dict[str, tuple]) -> list[str]:
    lines = [
        "The thesis's orderings (x above y; difference of all-object success in points; "
        "one-sided paired t-tests over seeds, n - 1 dof, and over trials, seed x case):",
        "",
        "| x > y | "
        + " | ".join(f"{s}: diff, p seeds, p trials" for s in loaded)
        + " | thesis p |",
        "| --- | " + " | ".join("---" for _ in loaded) + " | --- |",
    ]
    tests: dict[tuple[str, str], dict[str, dict]] = {}
    for suite, (_, _, summary) in loaded.items():
        for test in summary["t_tests"]:
            tests.setdefault((test["x"], test["y"]), {})[suite] = test
    if not tests:
        return []
    for (x, y), by_suite in tests.items():
        cells = []
        for suite in loaded:
            test = by_suite.get(suite)
            if test is None or test["seeds"] is None:
                cells.append("-")
                continue
            seeds, trials = test["seeds"], test["trials"]
            cells.append(
                f"{100 * seeds['mean_difference']:+.1f}, {seeds['p']:.2g}, {trials['p']:.2g}"
            )
        thesis_p = thesis.T_TESTS.get((x, y))
        lines.append(
            f"| {x} > {y} | " + " | ".join(cells) + f" | {'-' if thesis_p is None else thesis_p} |"
        )
    lines.append("")
    return lines


def _per_seed(table: dict[str, np.ndarray], framework: str) -> dict[int, float]:
    mine = table["framework"] == framework
    seeds, rates = seed_rates(table["sustained_holding"][mine], table["seed"][mine])
    return dict(zip(seeds.tolist(), rates.tolist(), strict=True))


def ordering_goal(table, x: str, y: str, margin: float) -> tuple[float, float, bool]:
    """(difference in points, one-sided p over seeds of 'x above y by more than margin points',
    met) of two frameworks' paired per-seed rates."""
    a, b = _per_seed(table, x), _per_seed(table, y)
    common = sorted(set(a) & set(b))
    va, vb = np.array([a[s] for s in common]), np.array([b[s] for s in common])
    test = paired_t_test(va - margin / 100, vb)
    return 100 * float(np.mean(va - vb)), test.p, test.p < SIGNIFICANCE


def zero_goal(table, framework: str, zero: float) -> tuple[float, float, bool]:
    """(difference in points, one-sided p over seeds, met) of a framework's per-seed rates
    against the zero action's rate on the same cases (one deterministic trial per case)."""
    rates = np.array(list(_per_seed(table, framework).values()))
    test = paired_t_test(rates, np.full_like(rates, zero))
    return 100 * float(np.mean(rates) - zero), test.p, test.p < SIGNIFICANCE


def goal_lines(loaded: dict[str, tuple], baselines: str) -> list[str]:
    """Issue 34's goals, each on the suites of GOAL_SUITES evaluated."""
    suites = [s for s in GOAL_SUITES if s in loaded]
    if not suites:
        return []
    yes = {True: "met", False: "not met"}
    lines = [
        f"Issue 34's goals, on {', '.join(f'`{s}`' for s in suites)}: each cell the difference "
        f"(points) and the one-sided p over seeds (n - 1 dof); met where p < {SIGNIFICANCE} "
        "(for a margin, p of exceeding it).",
        "",
        "| goal | " + " | ".join(suites) + " |",
        "| --- | " + " | ".join("---" for _ in suites) + " |",
    ]
    for x, y, margin in GOAL_ORDERINGS:
        cells = []
        for suite in suites:
            diff, p, met = ordering_goal(loaded[suite][1], x, y, margin)
            cells.append(f"{diff:+.1f}, p {p:.2g}: {yes[met]}")
        by = f" by {margin:.0f} points or more" if margin else ""
        lines.append(f"| {x} above {y}{by} | " + " | ".join(cells) + " |")
    cells = []
    for suite in suites:
        zero = _zero(baselines, suite)
        if zero is None:
            cells.append("-")
            continue
        results = {
            f: zero_goal(loaded[suite][1], f, zero) for f in sorted(loaded[suite][2]["frameworks"])
        }
        worst = min(results, key=lambda f: results[f][0])
        missed = [f for f, r in results.items() if not r[2]]
        cells.append(
            f"lowest {worst} {results[worst][0]:+.1f}, p {results[worst][1]:.2g}: "
            + (yes[True] if not missed else f"not met ({', '.join(missed)})")
        )
    lines.append("| every framework above the zero action | " + " | ".join(cells) + " |")
    if "paper" in loaded:
        entry = loaded["paper"][2]["frameworks"].get("epsdelta-full")
        if entry is not None:
            figures = {g: 100 * entry["success"][g]["mean"] for g in OBJECT_TYPES}
            ref = thesis.SUCCESS["epsdelta-full"]
            for label, target in (("the thesis's", ref), ("the aim of", AIM)):
                verdicts = ", ".join(
                    f"{g} {figures[g]:.2f} vs {target[g]:.1f}: {yes[figures[g] >= target[g]]}"
                    for g in OBJECT_TYPES
                )
                lines.append(
                    f"| epsdelta-full on the thesis's cases at or above {label} "
                    + " / ".join(f"{target[g]:.1f}" for g in OBJECT_TYPES)
                    + f" % | {verdicts} |"
                    + " |" * (len(suites) - 1)
                )
    lines.append("")
    return lines


def force_lines(loaded: dict[str, tuple]) -> list[str]:
    """The held force alone, a framework a row and a suite a column."""
    frameworks = sorted({f for _, _, summary in loaded.values() for f in summary["frameworks"]})
    lines = [
        "Median summed contact force at the end of held trials, box / cylinder / sphere (N):",
        "",
        "| framework | " + " | ".join(f"`{s}`" for s in loaded) + " |",
        "| --- | " + " | ".join("---" for _ in loaded) + " |",
    ]
    for name in frameworks:
        cells = [held_force(table, name) for _, table, _ in loaded.values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def build(
    evals: str, baselines: str, seeds: np.ndarray | None, goals: bool, goals_only: bool = False
) -> str:
    loaded = {}
    for suite in SUITES:
        found = load_suite(evals, suite, seeds)
        if found is not None:
            loaded[suite] = found
    if not loaded:
        raise SystemExit(f"no merged evaluations (eval-SUITE/summary.json) under {evals}")
    if goals_only:
        return "\n".join(force_lines(loaded) + goal_lines(loaded, baselines))
    lines = []
    for suite, found in loaded.items():
        lines += suite_lines(found, baselines, suite)
    lines += ordering_lines(loaded)
    if goals:
        lines += goal_lines(loaded, baselines)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evals", required=True, help="folder of the merged eval-SUITE/")
    parser.add_argument("--baselines", required=True, help="the baselines' folder")
    parser.add_argument("--report", required=True, help="the report holding the markers")
    parser.add_argument("--block", required=True, help="the marker block's name")
    parser.add_argument("--seeds", default=None, help="keep seeds A-B only (default: all)")
    parser.add_argument("--goals", action="store_true", help="check issue 34's goals too")
    parser.add_argument(
        "--goals-only",
        action="store_true",
        help="the held force and the goals only (beside analysis.tables' tables and orderings)",
    )
    args = parser.parse_args(argv)
    begin, end = f"<!-- {args.block}:begin -->", f"<!-- {args.block}:end -->"
    with open(args.report) as handle:
        text = handle.read()
    if begin not in text or end not in text:
        print(f"error: {args.report} has no {begin} ... {end} block", file=sys.stderr)
        return 2
    try:
        body = build(
            args.evals, args.baselines, parse_seeds(args.seeds), args.goals, args.goals_only
        )
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(args.report, "w") as handle:
        handle.write(f"{head}{begin}\n{body}\n{end}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
