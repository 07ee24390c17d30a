"""Write a study's tables into its report from eval.py's summary.json and cases files.

Everything between `<!-- tables:begin NAME -->` and `<!-- tables:end NAME -->` in the report is
replaced by tables built from the evaluations under RESULTS (`eval-suite/`, `eval-paper/`,
`eval-fresh/`, `eval-unseen/`: whichever exist) and the baselines (scripted, random) under `--baselines`
(default: `baselines` beside RESULTS); no figure is typed by hand. The squeezed-reset study's
tables (studies/squeezed-40/README.md):

    .venv/bin/python -m mjxgrasp.analysis.tables studies/squeezed-40 studies/squeezed-40/README.md \\
        --baselines studies/squeezed-40/baselines --block summary --headline
    .venv/bin/python -m mjxgrasp.analysis.tables studies/squeezed-40 studies/squeezed-40/README.md \\
        --baselines studies/squeezed-40/baselines --block study-40 --per-case

`--headline` writes the short form (success per object on the project's suite, then all objects
on every evaluated suite side by side); the default, each suite's success, goal and ordering
tables, with `--per-case` also the standing cuboids and cylinders (where some reset left its
object knocked over) and success per error case.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import os

import numpy as np

from mjxgrasp.env.cases import CASE_LETTERS
from mjxgrasp.evaluate import report, thesis

BEGIN, END = "<!-- tables:begin -->", "<!-- tables:end -->"
GROUPS = ("box", "cylinder", "sphere", "all")
SUITES = (
    ("suite", "the project's seeded 240 cases"),
    ("paper", "the thesis's own 240 cases"),
    ("fresh", "a fresh suite drawn after training"),
    ("unseen", "a second fresh suite, drawn once the models were final"),
)
DRAWN = ("fresh", "unseen")  # suites drawn from a seed: their caption names it
# the thesis on success per wrist-error case (4.12-f; the reading of its plots for H)
THESIS_BY_CASE = (
    "the thesis (4.12-f): cuboids and cylinders 'comparatively robust across wrist errors' "
    "(roughly 60-85 % in case H), spheres more sensitive to the error"
)
OBJECTS = ("box", "cylinder", "sphere")
# issue 19's goal for epsdelta-full on every suite (%, cuboid / cylinder / sphere)
STUDY_GOAL = (97.0, 95.0, 75.0)
SIGNIFICANCE = 0.01


def _load(path: str) -> dict | None:
    if not os.path.isfile(path):
        return None
    with open(path) as handle:
        return json.load(handle)


def _baseline(base: str, suffix: str, policy: str = "scripted") -> dict | None:
    """A baseline's summary on a suite (`base`/POLICY-SUFFIX), None where it was not run."""
    return _load(os.path.join(base, f"{policy}-{suffix}", "summary.json"))


def _drawn(suffix: str, meta: dict) -> str:
    """The cases a fresh suite was drawn as, for its caption; nothing for a known suite."""
    return f", cases `{meta['cases']}`" if suffix in DRAWN else ""


def _pct(rate: dict) -> str:
    mean, se2 = rate.get("mean"), rate.get("se2")
    if mean is None:
        return "-"
    return f"{100 * mean:.1f}" + (f" ± {100 * se2:.1f}" if se2 is not None else "")


def _p(value) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2g}"


def _source(meta: dict) -> str:
    """Where an eval's models came from: a run's steps, or an export folder."""
    if "trained_steps" in meta:
        return meta["trained_steps"]
    return f"exported actors `{meta['actors']}`" if "actors" in meta else ""


def success_table(
    run: dict, baselines: list[tuple[str, dict]], folders: dict[str, str] | None = None
) -> list[str]:
    """Success per framework and object type beside the thesis; with `folders` (run and
    baseline labels -> their eval.py output folder) also the cuboids and cylinders the reset
    leaves standing."""
    standing = folders is not None
    extra = " box / cyl, standing |" if standing else ""
    lines = [
        f"| framework | seeds | box | cylinder | sphere | all |{extra} thesis box / cyl / sphere / all |",
        "| --- | --- | --- | --- | --- | --- |" + (" --- |" if standing else "") + " --- |",
    ]
    for name, f in run["frameworks"].items():
        ref = thesis.SUCCESS.get(name, {})
        ref_text = " / ".join(f"{ref[g]:.1f}" if g in ref else "-" for g in GROUPS)
        cells = " | ".join(_pct(f["success"][g]) for g in GROUPS)
        if standing:
            cells += f" | {_standing(folders['run'], name)}"
        lines.append(f"| {name} | {len(f['seeds'])} | {cells} | {ref_text} |")
    for label, summary in baselines:
        for name, f in summary["frameworks"].items():
            cells = " | ".join(_pct(f["success"][g]) for g in GROUPS)
            if standing:
                cells += f" | {_standing(folders[label], name)}"
            lines.append(f"| *{label}* | {len(f['seeds'])} | {cells} | |")
    return lines


def case_table(folder: str, baselines: dict[str, str] | None = None) -> list[str]:
    """Success per wrist-error case A-H and object type (mean over every seed's trials) of
    each framework in an eval.py cases.csv, then of each baseline's (label -> eval folder)."""
    lines = [
        "| framework | object | " + " | ".join(CASE_LETTERS) + " |",
        "| --- | --- |" + " --- |" * len(CASE_LETTERS),
    ]
    sources = [(None, folder), *(baselines or {}).items()]
    for label, path in sources:
        held: dict[tuple[str, str, str], list[bool]] = {}
        for r in _rows(path):
            key = (r["framework"], r["object_type"], r["case_letter"])
            held.setdefault(key, []).append(float(r["sustained_holding"]) > 0.5)
        for framework in dict.fromkeys(key[0] for key in held):
            name = framework if label is None else f"*{label}*"
            for kind in OBJECTS:
                cells = [
                    f"{100 * np.mean(v):.0f}" if (v := held.get((framework, kind, c))) else "-"
                    for c in CASE_LETTERS
                ]
                lines.append(f"| {name} | {kind} | " + " | ".join(cells) + " |")
    return lines


def ordering_table(run: dict) -> list[str]:
    lines = [
        "| ordering (x > y) | diff (pts) | p, paired over trials | p, paired over seeds | "
        f"significant (p < {SIGNIFICANCE}, trials / seeds) | thesis p |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for t in run["t_tests"]:
        trials, seeds = t.get("trials") or {}, t.get("seeds") or {}
        diff = trials.get("mean_difference")
        marks = [
            "yes" if (d.get("p") is not None and d["p"] < SIGNIFICANCE) else "no"
            for d in (trials, seeds)
        ]
        lines.append(
            f"| {t['x']} > {t['y']} | {'-' if diff is None else f'{100 * diff:+.1f}'} | "
            f"{_p(trials.get('p'))} | {_p(seeds.get('p'))} | {' / '.join(marks)} | "
            f"{_p(t.get('thesis_p'))} |"
        )
    return lines


def goal_lines(run: dict, zero: dict | None = None) -> list[str]:
    """epsdelta-full against the thesis's figures and the study's goal; with `zero` (the zero
    action's summary on the same cases) a figure the zero action reaches too is not called met:
    holding it needs no refinement."""
    f = run["frameworks"].get("epsdelta-full")
    if f is None:
        return []
    ref = thesis.SUCCESS["epsdelta-full"]
    scripted = (zero or {}).get("frameworks", {}).get("scripted")
    out = []
    for g in ("box", "cylinder", "sphere"):
        mean = f["success"][g]["mean"]
        ok = mean is not None and 100 * mean >= ref[g]
        verdict = "met" if ok else "not met"
        if scripted is not None and scripted["success"][g]["mean"] is not None:
            z = scripted["success"][g]["mean"]
            if ok and mean <= z:
                verdict = f"above it, as is the zero action alone ({100 * z:.1f} %): not met"
            else:
                verdict += f" (the zero action {100 * z:.1f} %)"
        out.append(
            f"- epsdelta-full {g}: {_pct(f['success'][g])} % vs thesis {ref[g]:.1f} %: {verdict}"
        )
    goal = dict(zip(OBJECTS, STUDY_GOAL, strict=True))
    met = {g: (m := f["success"][g]["mean"]) is not None and 100 * m >= goal[g] for g in OBJECTS}
    out.append(
        "- epsdelta-full at the goal of "
        + " / ".join(f"{goal[g]:.0f}" for g in OBJECTS)
        + " % (cuboid / cylinder / sphere): "
        + ", ".join(
            # two decimals: a rate shown as 75.0 may be 74.97 and miss the goal
            f"{g} {_exact(f['success'][g]['mean'])} {'met' if met[g] else 'not met'}"
            for g in OBJECTS
        )
    )
    return out


def _exact(mean: float | None) -> str:
    return "(no cases)" if mean is None else f"{100 * mean:.2f} %"


def _evaluated_suites(results: str):
    """(suffix, description, folder, summary) of each suite of SUITES evaluated under RESULTS
    (`RESULTS/eval-SUFFIX/summary.json`)."""
    for suffix, description in SUITES:
        folder = os.path.join(results, f"eval-{suffix}")
        run = _load(os.path.join(folder, "summary.json"))
        if run is not None:
            yield suffix, description, folder, run


def build(results: str, base: str, per_case: bool = False) -> str:
    """The success, goal and ordering tables of each suite evaluated under RESULTS; with
    `per_case` also the standing cuboids and cylinders and success per error case and type."""
    parts: list[str] = []
    for suffix, description, folder, run in _evaluated_suites(results):
        found = [
            (policy, os.path.join(base, f"{policy}-{suffix}"))
            for policy in ("scripted", "random")
            if os.path.isfile(os.path.join(base, f"{policy}-{suffix}", "summary.json"))
        ]
        baselines = [(policy, _load(os.path.join(path, "summary.json"))) for policy, path in found]
        # the standing column only where some reset left its object knocked over (the
        # thesis's reset redraws such a case, so there it would repeat the box and cylinder)
        standing = per_case and _knocked_over(folder)
        folders = {"run": folder, **dict(found)} if standing else None
        meta = run["meta"]
        if standing:
            note = "; standing: success on the cuboids and cylinders the reset leaves standing."
        elif per_case:
            note = "; every reset left its object standing."
        else:
            note = "."
        parts += [
            f"### Success on {description} (`{folder}`{_drawn(suffix, meta)})",
            "",
            f"Models: {meta.get('models')} ({_source(meta)}); "
            "% sustained holding, mean over seeds ± 2 SE over seeds" + note,
            "",
            *success_table(run, baselines, folders),
            "",
            *goal_lines(run, dict(baselines).get("scripted")),
            "",
            f"Orderings on {description}:",
            "",
            *ordering_table(run),
            "",
        ]
        if per_case:
            parts += [
                f"Success per wrist-error case on {description}, % of every seed's trials; "
                f"{THESIS_BY_CASE}:",
                "",
                *case_table(folder, dict(found)),
                "",
            ]
    return "\n".join(parts)


def headline(results: str, base: str) -> str:
    """A study's summary tables: success on the project's suite, then all objects on every
    evaluated suite side by side."""
    suites = list(_evaluated_suites(results))
    run = next((run for suffix, _, _, run in suites if suffix == "suite"), None)
    if run is None:
        raise SystemExit(f"no {results}/eval-suite/summary.json")
    scripted = _baseline(base, "suite")
    lines = [
        f"Models: {run['meta'].get('models')} ({_source(run['meta'])}), the "
        "project's 240 cases, % sustained holding ± 2 SE over seeds:",
        "",
        *success_table(run, [("scripted", scripted)] if scripted else []),
    ]
    if len(suites) > 1:
        lines += ["", *suites_table(suites, base)]
    return "\n".join(lines)


def suites_table(suites: list, base: str) -> list[str]:
    """Success on all objects on each evaluated suite side by side (the unseen fresh suite
    beside the known ones), the zero action's (`base`/scripted-SUFFIX) last."""
    header = " | ".join(
        f"{description} (`{suffix}`{_drawn(suffix, run['meta'])})"
        for suffix, description, _, run in suites
    )
    lines = [
        "All objects, % sustained holding ± 2 SE over seeds, on each suite:",
        "",
        f"| framework | {header} |",
        "| --- |" + " --- |" * len(suites),
    ]
    names = list(suites[0][3]["frameworks"])
    for name in names:
        cells = [
            _pct(run["frameworks"][name]["success"]["all"]) if name in run["frameworks"] else "-"
            for _, _, _, run in suites
        ]
        lines.append(f"| {name} | {' | '.join(cells)} |")
    zero = [_baseline(base, suffix) for suffix, *_ in suites]
    if any(zero):
        cells = [
            "-" if z is None else _pct(z["frameworks"]["scripted"]["success"]["all"]) for z in zero
        ]
        lines.append(f"| *zero action* | {' | '.join(cells)} |")
    return lines


@functools.cache
def _rows(folder: str) -> tuple[dict[str, str], ...]:
    """The rows of an eval.py cases.csv or cases.csv.gz (read once per folder)."""
    with report.open_cases(report.cases_file(folder)) as handle:
        return tuple(csv.DictReader(handle))


def _knocked_over(folder: str) -> bool:
    """Whether any trial's reset left its object knocked over (reset_unstable)."""
    return any(float(r["reset_unstable"]) > 0.5 for r in _rows(folder))


def _standing(folder: str, framework: str) -> str:
    """Success on the cuboids and cylinders the reset leaves standing (not reset_unstable)."""
    out = []
    for kind in ("box", "cylinder"):
        held = [
            float(r["sustained_holding"]) > 0.5
            for r in _rows(folder)
            if r["framework"] == framework
            and r["object_type"] == kind
            and float(r["reset_unstable"]) < 0.5
        ]
        out.append(f"{100 * np.mean(held):.1f}" if held else "-")
    return " / ".join(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.tables", description=__doc__.splitlines()[0]
    )
    parser.add_argument("results", help="folder with eval-suite/, eval-paper/, eval-fresh/")
    parser.add_argument("document", help="the study's report, with the marker block")
    parser.add_argument("--headline", action="store_true", help="the short form of the tables")
    parser.add_argument("--baselines", default=None, help="folder of the baselines' eval outputs")
    parser.add_argument("--block", default="", help="name of the marker block")
    parser.add_argument(
        "--per-case",
        action="store_true",
        help="also the standing cuboids and cylinders and success per error case and type",
    )
    args = parser.parse_args(argv)
    base = args.baselines or os.path.join(
        os.path.dirname(os.path.normpath(args.results)), "baselines"
    )
    suffix = f" {args.block}" if args.block else ""
    begin, end = BEGIN.replace(" -->", f"{suffix} -->"), END.replace(" -->", f"{suffix} -->")
    text = open(args.document).read()
    if begin not in text or end not in text:
        parser.error(f"{args.document} has no {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    if args.headline:
        body = headline(args.results, base)
    else:
        body = build(args.results, base, args.per_case)
    with open(args.document, "w") as handle:
        handle.write(f"{head}{begin}\n{body}\n{end}{tail}")


if __name__ == "__main__":
    main()
