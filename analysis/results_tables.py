"""Regenerate the tables of docs/RESULTS.md from eval.py's summary.json files under results/.

Everything between `<!-- tables:begin -->` and `<!-- tables:end -->` in RESULTS.md is replaced
by tables built from the summaries (no figure is typed by hand). Usage:

    .venv/bin/python analysis/results_tables.py results/cpu-study docs/RESULTS.md
    .venv/bin/python analysis/results_tables.py results/cpu-study README.md --headline
    .venv/bin/python analysis/results_tables.py results/cpu-study-no-slip-off docs/RESULTS.md \
        --baselines results/baselines-no-slip-off --block no-slip-off
    .venv/bin/python analysis/results_tables.py results/attempts docs/RESULTS.md --attempts \
        --reference results/cpu-study/eval-suite --block attempts
    .venv/bin/python analysis/results_tables.py results/physics-fix docs/RESULTS.md \
        --physics-fix --block physics-fix
    .venv/bin/python analysis/results_tables.py results/study-40 docs/RESULTS.md \
        --baselines results/study-40/baselines --block study-40 --per-case
    .venv/bin/python analysis/results_tables.py results/study-40 docs/RESULTS.md \
        --earlier results/earlier-studies --block study-40-earlier

Baselines (scripted, random) come from `--baselines` (default: `baselines` beside RESULTS); with
`--block NAME` the markers are `<!-- tables:begin NAME -->` and `<!-- tables:end NAME -->`.
`--earlier FOLDER` puts the 4- and 8-seed studies, re-run under today's physics and protocol
(FOLDER, `OUT=FOLDER PROTOCOL=current bash analysis/physics_fix_reeval.sh`), beside the 40 seeds of RESULTS and
the range of its disjoint 4-seed groups. `--attempts` tabulates every `fix-NAME/` folder of eval.py output under RESULTS (the attempts of
analysis/attempts.sh, configs/fix-NAME.toml) against the same framework in `--reference`, the
trained models paired with the reference's on the same (seed, case) trials; a reference named
`...paper` is compared with the baselines' `scripted-paper`, any other with `scripted-suite`.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import os
import tomllib

import numpy as np

from mjxgrasp.env.cases import CASE_LETTERS
from mjxgrasp.evaluate import report, stats, thesis

BEGIN, END = "<!-- tables:begin -->", "<!-- tables:end -->"
GROUPS = ("box", "cylinder", "sphere", "all")
SUITES = (
    ("suite", "the project's seeded 240 cases"),
    ("paper", "the thesis's own 240 cases"),
    ("fresh", "a fresh suite drawn after training"),
)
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
    return f", cases `{meta['cases']}`" if suffix == "fresh" else ""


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


def goal_lines(run: dict) -> list[str]:
    f = run["frameworks"].get("epsdelta-full")
    if f is None:
        return []
    ref = thesis.SUCCESS["epsdelta-full"]
    out = []
    for g in ("box", "cylinder", "sphere"):
        mean = f["success"][g]["mean"]
        ok = mean is not None and 100 * mean >= ref[g]
        out.append(
            f"- epsdelta-full {g}: {_pct(f['success'][g])} % vs thesis {ref[g]:.1f} %: "
            f"{'met' if ok else 'not met'}"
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
        folders = {"run": folder, **dict(found)} if per_case else None
        meta = run["meta"]
        parts += [
            f"### Success on {description} (`{folder}`{_drawn(suffix, meta)})",
            "",
            f"Models: {meta.get('models')} ({_source(meta)}); "
            "% sustained holding, mean over seeds ± 2 SE over seeds"
            + (
                "; standing: success on the cuboids and cylinders the reset leaves standing."
                if per_case
                else "."
            ),
            "",
            *success_table(run, baselines, folders),
            "",
            *goal_lines(run),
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
    """The README's tables: success on the project's suite, then all objects on every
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


def _held(folder: str) -> dict[tuple[str, int, int], bool]:
    """(framework, seed, case index) -> sustained holding, from an eval.py cases.csv."""
    return {
        (r["framework"], int(r["seed"]), int(r["case_index"])): float(r["sustained_holding"]) > 0.5
        for r in _rows(folder)
    }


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


def _changes(name: str) -> str:
    """The settings an attempt's config file changes, as `section.key = value`; a run named
    with analysis/attempts.sh's SUFFIX (fix-NAME-SUFFIX) reads configs/fix-NAME.toml."""
    configs = os.path.join(os.path.dirname(__file__), "..", "configs")
    parts = name.split("-")
    while parts and not os.path.isfile(os.path.join(configs, "-".join(parts) + ".toml")):
        parts.pop()
    if not parts:
        return "?"
    path = os.path.join(configs, "-".join(parts) + ".toml")
    with open(path, "rb") as handle:
        values = tomllib.load(handle)

    def flat(prefix: str, table: dict) -> list[str]:
        out = []
        for key, value in table.items():
            if isinstance(value, dict):
                out += flat(f"{prefix}{key}.", value)
            else:
                out.append(
                    f"{prefix}{key} = {value:.4g}"
                    if isinstance(value, float)
                    else f"{prefix}{key} = {value}"
                )
        return out

    return ", ".join(flat("", values))


def attempts(results: str, reference: str, base: str) -> str:
    """One row per attempt beside the reference run's models of the same framework."""
    ref_summary = _load(os.path.join(reference, "summary.json"))
    if ref_summary is None:
        raise SystemExit(f"no {reference}/summary.json")
    ref_held = _held(reference)
    suite = "paper" if os.path.basename(os.path.normpath(reference)).endswith("paper") else "suite"
    scripted_dir = os.path.join(base, f"scripted-{suite}")
    described = dict(SUITES)[suite]
    zero = {k[2]: v for k, v in _held(scripted_dir).items()}

    def versus_zero(held: dict, framework: str) -> str:
        own = [(v, zero[k[2]]) for k, v in held.items() if k[0] == framework]
        won = sum(1 for v, z in own if v and not z)
        lost = sum(1 for v, z in own if z and not v)
        return f"{won} / {lost}"

    names = sorted(
        n
        for n in os.listdir(results)
        if n.startswith("fix-") and os.path.isfile(os.path.join(results, n, "summary.json"))
    )
    seeds = sorted({k[1] for n in names for k in _held(os.path.join(results, n))})
    steps = sorted(
        {
            _load(os.path.join(results, n, "summary.json"))["meta"].get("trained_steps")
            for n in names
        }
    )
    lines = [
        f"Each attempt: its framework, seeds {', '.join(map(str, seeds))}, "
        f"steps trained {' or '.join(map(str, steps))}, on {described}; "
        f'"vs study" pairs every (seed, case) trial with the models of `{reference}` '
        '(one-sided paired t-test over trials that the attempt holds more); "won / lost" counts '
        f"the trials held and dropped where the zero action (`{scripted_dir}`) drops and holds; "
        '"standing": box / cylinder success on the cases whose reset leaves the object standing.',
        "",
        "| attempt | change | box | cylinder | sphere | all | E / F / G / H | vs study (pts, p) "
        "| won / lost vs zero action | standing |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def row(label: str, change: str, summary: dict, framework: str, extra: str) -> str:
        f = summary["frameworks"][framework]
        cells = " | ".join(_pct(f["success"][g]) for g in GROUPS)
        hard = " / ".join(
            f"{100 * f['by_case'][c]['mean']:.0f}" for c in CASE_LETTERS[4:] if c in f["by_case"]
        )
        return f"| {label} | {change} | {cells} | {hard} | {extra} |"

    for framework in ref_summary["frameworks"]:
        found = [
            n
            for n in names
            if framework in _load(os.path.join(results, n, "summary.json"))["frameworks"]
        ]
        if not found:
            continue
        lines.append(
            row(
                f"study ({framework})",
                "none (the thesis's settings)",
                ref_summary,
                framework,
                f"- | {versus_zero(ref_held, framework)} | {_standing(reference, framework)}",
            )
        )
        for name in found:
            summary = _load(os.path.join(results, name, "summary.json"))
            held = _held(os.path.join(results, name))
            keys = sorted(k for k in held if k[0] == framework and k in ref_held)
            x = np.array([held[k] for k in keys], np.float64)
            y = np.array([ref_held[k] for k in keys], np.float64)
            test = stats.paired_t_test(x, y)
            folder = os.path.join(results, name)
            extra = (
                f"{100 * test.mean_difference:+.1f}, p {_p(test.p)} | "
                f"{versus_zero(held, framework)} | {_standing(folder, framework)}"
            )
            lines.append(row(name, _changes(name), summary, framework, extra))
    return "\n".join(lines)


def physics_fix(results: str) -> str:
    """The committed models and the zero action re-run under the corrected physics (RESULTS
    = results/physics-fix, made by analysis/physics_fix_reeval.sh) beside their committed
    evaluations (results/cpu-study*, results/baselines)."""
    root = os.path.dirname(os.path.normpath(results))
    studies = (
        ("cpu-study", "thesis settings, 4 seeds"),
        ("cpu-study-wrist", "half wrist, 8 seeds"),
    )
    out = []
    for suite, label in SUITES:
        rows = [
            (
                name,
                note,
                _load(os.path.join(results, f"{name}-{suite}", "summary.json")),
                _load(os.path.join(root, name, f"eval-{suite}", "summary.json")),
            )
            for name, note in studies
        ]
        rows.append(
            (
                "zero action",
                "scripted",
                _baseline(results, suite),
                _baseline(os.path.join(root, "baselines"), suite),
            )
        )
        if all(fixed is None for _, _, fixed, _ in rows):
            continue  # a suite nothing was re-run on (the fresh one, before a FRESH_SEED run)
        out += [
            f"On {label}, % sustained holding ± 2 SE over seeds (committed: the same models "
            "under the old physics):",
            "",
            "| models | framework | box | cylinder | sphere | all | all, committed |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for name, note, fixed, committed in rows:
            if fixed is None:
                out.append(f"| {name} ({note}) | not evaluated yet | | | | | |")
                continue
            for framework, f in fixed["frameworks"].items():
                cells = " | ".join(_pct(f["success"][g]) for g in GROUPS)
                old = (committed or {}).get("frameworks", {}).get(framework)
                old_all = _pct(old["success"]["all"]) if old else "-"
                out.append(f"| {name} ({note}) | {framework} | {cells} | {old_all} |")
        out.append("")
    return "\n".join(out).rstrip()


EARLIER_STUDIES = (
    (
        "cpu-study",
        "cpu-study: 4 seeds, thesis settings, trained under the old physics and protocol",
    ),
    ("cpu-study-wrist", "cpu-study-wrist: 8 seeds, half wrist scales, the same"),
)


def _ordering_cell(test: dict | None) -> str:
    if test is None:
        return "-"
    seeds = test.get("seeds") or {}
    diff = seeds.get("mean_difference")
    return "-" if diff is None else f"{100 * diff:+.1f}, p {_p(seeds.get('p'))}"


def earlier_studies(results: str, earlier: str, sizes: tuple[int, ...] = (4, 8)) -> str:
    """The seeds of RESULTS beside the earlier 4- and 8-seed studies (EARLIER: their models and
    the zero action under today's physics and test protocol, the same cases), per framework and
    per thesis ordering, with what disjoint groups of `sizes` of RESULTS's seeds find."""
    out = []
    for suite, label, folder, run in _evaluated_suites(results):
        others = [
            (note, _load(os.path.join(earlier, f"{name}-{suite}", "summary.json")))
            for name, note in EARLIER_STUDIES
        ]
        table = report.read_cases_csv(report.cases_file(folder))
        seeds = len(np.unique(table["seed"]))
        rates = {k: report.group_rates(table, k) for k in sizes}
        heads = [note for note, _ in others] + [f"{seeds} seeds, these models"]
        heads += [f"{seeds // k} groups of {k} seeds" for k in sizes]
        rule = "| --- |" + " --- |" * len(heads)
        out += [
            f"On {label}, % sustained holding of all objects ± 2 SE over seeds, every model under "
            f"today's physics and test protocol; groups of k seeds: the range of the means of "
            f"disjoint groups of consecutive seeds of the {seeds}:",
            "",
            "| framework | " + " | ".join(heads) + " |",
            rule,
        ]
        for framework, f in run["frameworks"].items():
            cells = [
                _pct(o["frameworks"][framework]["success"]["all"])
                if o and framework in o["frameworks"]
                else "not evaluated"
                for _, o in others
            ]
            cells.append(_pct(f["success"]["all"]))
            for k in sizes:
                means = 100 * np.array(rates[k][framework])
                cells.append(f"{means.min():.1f}-{means.max():.1f}")
            out.append(f"| {framework} | " + " | ".join(cells) + " |")
        zero = _baseline(earlier, suite)
        for z in (zero or {}).get("frameworks", {}).values():
            cells = [_pct(z["success"]["all"])] * (len(others) + 1) + ["-"] * len(sizes)
            out.append("| *zero action* | " + " | ".join(cells) + " |")
        out += [
            "",
            f"The thesis's orderings on {label}: difference (points) and one-sided p paired over "
            f"seeds; groups: how many find the {seeds} seeds' sign / p < {SIGNIFICANCE} "
            "over seeds:",
            "",
            "| ordering (x > y) | " + " | ".join(heads) + " |",
            rule,
        ]
        agreement = {k: report.group_agreement(table, k, SIGNIFICANCE) for k in sizes}
        for t in run["t_tests"]:
            pair = (t["x"], t["y"])
            cells = []
            for _, o in others:
                found = [u for u in (o or {}).get("t_tests", []) if (u["x"], u["y"]) == pair]
                cells.append(_ordering_cell(found[0] if found else None))
            cells.append(_ordering_cell(t))
            for k in sizes:
                a = agreement[k][pair]
                cells.append(f"{a['same_sign']} / {a['seeds_significant']}")
            out.append(f"| {t['x']} > {t['y']} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out).rstrip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="folder with eval-suite/ and eval-paper/")
    parser.add_argument("document", help="markdown file with the marker block")
    parser.add_argument("--headline", action="store_true", help="the README's short table")
    parser.add_argument("--baselines", default=None, help="folder of the baselines' eval outputs")
    parser.add_argument("--block", default="", help="name of the marker block")
    parser.add_argument("--attempts", action="store_true", help="the table of fix-* attempts")
    parser.add_argument("--reference", default=None, help="eval.py output the attempts beat")
    parser.add_argument(
        "--physics-fix", action="store_true", help="results/physics-fix beside the committed"
    )
    parser.add_argument(
        "--earlier", default=None, help="the 4- and 8-seed studies re-run today, beside RESULTS"
    )
    parser.add_argument(
        "--per-case",
        action="store_true",
        help="also the standing cuboids and cylinders and success per error case and type",
    )
    args = parser.parse_args()
    if args.attempts and not args.reference:
        parser.error("--attempts needs --reference (an eval.py output folder)")
    base = args.baselines or os.path.join(
        os.path.dirname(os.path.normpath(args.results)), "baselines"
    )
    suffix = f" {args.block}" if args.block else ""
    begin, end = BEGIN.replace(" -->", f"{suffix} -->"), END.replace(" -->", f"{suffix} -->")
    text = open(args.document).read()
    if begin not in text or end not in text:
        raise SystemExit(f"{args.document} has no {begin} ... {end} block")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    if args.physics_fix:
        body = physics_fix(args.results)
    elif args.earlier:
        body = earlier_studies(args.results, args.earlier)
    elif args.attempts:
        body = attempts(args.results, args.reference, base)
    elif args.headline:
        body = headline(args.results, base)
    else:
        body = build(args.results, base, args.per_case)
    with open(args.document, "w") as handle:
        handle.write(f"{head}{begin}\n{body}\n{end}{tail}")


if __name__ == "__main__":
    main()
