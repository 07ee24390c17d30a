"""The pilot's tables, from `run.sh eval-pilot`'s merged evaluations (seeds 0-3 of the study).

Writes the block between `<!-- pilot:begin -->` and `<!-- pilot:end -->` of --report: per suite,
success per framework and object type (mean ± 2 SE over seeds) beside the zero action and the
random policy under the same reset (baselines/) and the thesis's figures; the median summed
contact force at the end of held trials; then the thesis's orderings, as one-sided paired t-tests
over seeds and over trials. No figure is typed by hand.

    python studies/thesis-reset/pilot.py --pilot studies/thesis-reset/pilot \\
        --baselines studies/thesis-reset/baselines --report studies/thesis-reset/README.md
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.evaluate import thesis
from mjxgrasp.evaluate.report import cases_file, read_cases_csv

SUITES = {
    "suite": "the project's suite (mjxgrasp/data/test_suite.csv)",
    "paper": "the thesis's cases (paper_test_cases.csv)",
    "fresh": "the fresh suite (seed 1985471)",
}
GROUPS = (*OBJECT_TYPES, "all")
BEGIN, END = "<!-- pilot:begin -->", "<!-- pilot:end -->"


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


def suite_lines(pilot: str, baselines: str, suite: str) -> list[str]:
    folder = os.path.join(pilot, f"eval-{suite}")
    summary = _load(os.path.join(folder, "summary.json"))
    if summary is None:
        return []
    table = read_cases_csv(cases_file(folder))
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


def ordering_lines(pilot: str) -> list[str]:
    lines = [
        "The thesis's orderings (x above y; difference of all-object success in points; "
        "one-sided paired t-tests over seeds, n - 1 dof, and over trials, seed x case):",
        "",
        "| x > y | "
        + " | ".join(f"{s}: diff, p seeds, p trials" for s in SUITES)
        + " | thesis p |",
        "| --- | " + " | ".join("---" for _ in SUITES) + " | --- |",
    ]
    tests: dict[tuple[str, str], dict[str, dict]] = {}
    for suite in SUITES:
        summary = _load(os.path.join(pilot, f"eval-{suite}", "summary.json"))
        for test in summary["t_tests"] if summary else []:
            tests.setdefault((test["x"], test["y"]), {})[suite] = test
    if not tests:
        return []
    for (x, y), by_suite in tests.items():
        cells = []
        for suite in SUITES:
            test = by_suite.get(suite)
            if test is None:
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


def build(pilot: str, baselines: str) -> str:
    lines = []
    for suite in SUITES:
        lines += suite_lines(pilot, baselines, suite)
    if not lines:
        raise SystemExit(f"no merged evaluations (eval-SUITE/summary.json) under {pilot}")
    return "\n".join([*lines, *ordering_lines(pilot)])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pilot", required=True, help="the pilot's folder (eval-SUITE/)")
    parser.add_argument("--baselines", required=True, help="the baselines' folder")
    parser.add_argument("--report", required=True, help="the report holding the pilot markers")
    args = parser.parse_args(argv)
    with open(args.report) as handle:
        text = handle.read()
    if BEGIN not in text or END not in text:
        print(f"error: {args.report} has no {BEGIN} ... {END} block", file=sys.stderr)
        return 2
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    with open(args.report, "w") as handle:
        handle.write(f"{head}{BEGIN}\n{build(args.pilot, args.baselines)}\n{END}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
