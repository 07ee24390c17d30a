"""From the cases table to cases.csv, summary.json and summary.md (the thesis's result tables).

Success is sustained holding. A framework's rate is the mean over its seeds of each seed's rate,
with 2 standard errors over seeds. The t-tests are one-sided and paired two ways: over trials
(the same seed and case under both frameworks, as the thesis's tables 4.6 and 5.2, whose p-values
of 1e-46 need its 9,600 pairs) and over seeds (each seed's overall rate: the conservative test,
since the trials of one model are not independent).
"""

from __future__ import annotations

import csv
import gzip
import json
import lzma
import math
import os
import time
from typing import IO, Any

import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.env.cases import CASE_LETTERS
from mjxgrasp.evaluate import thesis
from mjxgrasp.evaluate.runner import CASE_COLUMNS, TABLE_COLUMNS, USED_WRIST_COLUMNS, eval_key
from mjxgrasp.evaluate.stats import (
    frameworks_in,
    mass_bins,
    paired_t_test,
    seed_groups,
    seed_rates,
    select_seeds,
    success_rate,
)

GROUPS = (*OBJECT_TYPES, "all")
STRING_COLUMNS = ("framework", "object_type", "case_letter")
INT_COLUMNS = ("seed", "case_index")
# outcome columns added after cases.csv files were first committed: an older file reads NaN there
LATER_COLUMNS = ("reset_tries", "reset_redraws", *USED_WRIST_COLUMNS)


def write_cases_csv(table: dict[str, np.ndarray], path: str) -> None:
    """One row per (model, case), columns TABLE_COLUMNS; written atomically."""
    n = len(table["framework"])
    temporary = path + ".tmp"
    with open(temporary, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(TABLE_COLUMNS)
        for i in range(n):
            row = []
            for c in TABLE_COLUMNS:
                value = table[c][i]
                if c in STRING_COLUMNS:
                    row.append(str(value))
                elif c in INT_COLUMNS:
                    row.append(int(value))
                else:
                    row.append(f"{float(value):.9g}")
            writer.writerow(row)
    os.replace(temporary, path)


CASES_FILES = ("cases.csv", "cases.csv.gz", "cases.csv.xz")


def cases_file(folder: str) -> str:
    """The cases table of an eval.py output folder: cases.csv, or cases.csv.gz where gzipped
    (or cases.csv.xz, as a study's record keeps it: `xz -9` holds the 280 models' rows of each
    case in a third of gzip's size)."""
    for name in CASES_FILES:
        path = os.path.join(folder, name)
        if os.path.isfile(path):
            return path
    raise FileNotFoundError(f"{folder}: no {' or '.join(CASES_FILES)} (not an eval.py output)")


def case_columns(table: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The case columns of a cases table by case index (from any one model's rows)."""
    first = (table["framework"] == table["framework"][0]) & (table["seed"] == table["seed"][0])
    order = np.argsort(table["case_index"][first], kind="stable")
    return {c: table[c][first][order] for c in ("case_index", *CASE_COLUMNS)}


def open_cases(path: str) -> IO[str]:
    """A cases.csv opened as text for csv readers; a path ending .gz or .xz is decompressed."""
    path = os.fspath(path)
    opener = {".gz": gzip.open, ".xz": lzma.open}.get(os.path.splitext(path)[1], open)
    return opener(path, "rt", newline="")


def read_cases_csv(path: str) -> dict[str, np.ndarray]:
    """The cases table back from cases.csv (strings, ints and floats as written; a column of
    LATER_COLUMNS that an older file lacks reads NaN). A path ending .gz or .xz is decompressed."""
    with open_cases(path) as handle:
        reader = csv.DictReader(handle)
        found = reader.fieldnames or []
        missing = [c for c in TABLE_COLUMNS if c not in found and c not in LATER_COLUMNS]
        if missing:
            raise ValueError(f"{path}: not a cases.csv of eval.py, missing columns {missing}")
        rows = list(reader)
    out = {}
    for c in TABLE_COLUMNS:
        if c not in found:
            out[c] = np.full(len(rows), np.nan)
            continue
        values = [r[c] for r in rows]
        if c in STRING_COLUMNS:
            out[c] = np.array(values)
        elif c in INT_COLUMNS:
            out[c] = np.array(values, np.int64)
        else:
            out[c] = np.array(values, np.float64)
    return out


def success_line(held: np.ndarray, types: np.ndarray, letters: np.ndarray) -> str:
    """One line of success rates for the analysis scripts: all, per object type, per error case.

    held (..., cases) bool (a leading model axis is averaged over); types (cases,) object type
    indices; letters (cases,) wrist-error case letters A-H."""
    held = np.asarray(held, float)
    per_type = " / ".join(
        f"{100 * held[..., types == index].mean():.1f}" for index in range(len(OBJECT_TYPES))
    )
    per_letter = " ".join(
        f"{letter} {100 * held[..., letters == letter].mean():.0f}"
        for letter in CASE_LETTERS
        if (letters == letter).any()
    )
    return f"{100 * held.mean():.1f} % (box / cyl / sphere {per_type}); by case {per_letter}"


def print_variant_lines(evaluate, variants, types: np.ndarray, letters: np.ndarray) -> None:
    """For the analysis scripts: run `evaluate(eval_key, params)` (one of make_evaluator's, with
    a sustained_holding column) for each (label, params) of `variants` and print its
    `success_line` and seconds."""
    for label, params in variants:
        began = time.time()
        held = np.asarray(evaluate(eval_key(), params)["sustained_holding"]) > 0
        print(
            f"{label}: {success_line(held, types, letters)} ({time.time() - began:.0f} s)",
            flush=True,
        )


def _bin_labels(edges: np.ndarray) -> list[str]:
    return [f"{a:.2f}-{b:.2f} kg" for a, b in zip(edges[:-1], edges[1:], strict=True)]


def summarise(
    table: dict[str, np.ndarray], meta: dict[str, Any] | None = None, mass_bin_count: int = 3
) -> dict[str, Any]:
    """summary.json's content: rates per framework (overall, per object type, per wrist-error
    case, per object type and mass bin) and the t-tests of the thesis's orderings."""
    success = table["sustained_holding"]
    lifted = table["sustained_lifting"]
    # equal-width bins over the suite's mass range, as the mass plot
    bins, edges = mass_bins(table["mass"], mass_bin_count)
    labels = _bin_labels(edges)
    result: dict[str, Any] = {"meta": dict(meta or {}), "mass_bins": labels, "frameworks": {}}
    for name in frameworks_in(table):
        mine = table["framework"] == name
        seed = table["seed"]

        def rate(mask, values=success, mine=mine, seed=seed):
            sel = mine & mask
            return success_rate(values[sel], seed[sel]).as_dict()

        everything = np.ones_like(mine)
        by_type = {t: table["object_type"] == t for t in OBJECT_TYPES}
        by_type["all"] = everything
        result["frameworks"][name] = {
            "seeds": sorted(int(s) for s in np.unique(seed[mine])),
            "cases": int(np.unique(table["case_index"][mine]).size),
            "success": {g: rate(by_type[g]) for g in GROUPS},
            "lifting": {g: rate(by_type[g], lifted) for g in GROUPS},
            "by_case": {c: rate(table["case_letter"] == c) for c in CASE_LETTERS},
            "by_mass": {
                t: {labels[b]: rate(by_type[t] & (bins == b)) for b in range(len(labels))}
                for t in GROUPS
            },
            "failed_episodes": int(np.sum(table["failed"][mine] > 0)),
            "unstable_resets": int(np.sum(table["reset_unstable"][mine] > 0)),
            # cases whose error was redrawn at reset (a knock); an older cases.csv counts none
            "redrawn_cases": int(
                np.unique(table["case_index"][mine & (table["reset_redraws"] > 0)]).size
            ),
        }
    result["t_tests"] = t_tests(table)
    return result


def _paired(table: dict[str, np.ndarray], x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    """Success of x and y on the (seed, case) trials both have, in the same order."""

    def index(name: str) -> dict[tuple[int, int], float]:
        sel = np.flatnonzero(table["framework"] == name)
        return {
            (int(table["seed"][i]), int(table["case_index"][i])): float(
                table["sustained_holding"][i]
            )
            for i in sel
        }

    a, b = index(x), index(y)
    common = sorted(set(a) & set(b))
    return np.array([a[k] for k in common]), np.array([b[k] for k in common])


def t_tests(table: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """One-sided paired t-tests of the thesis's orderings present in the table, both pairings."""
    present = set(frameworks_in(table))
    out = []
    for x, y in thesis.ORDERINGS:
        if x not in present or y not in present:
            continue
        trials_x, trials_y = _paired(table, x, y)
        entry: dict[str, Any] = {"x": x, "y": y, "thesis_p": thesis.T_TESTS.get((x, y))}
        for pairing, (vx, vy) in (
            ("trials", (trials_x, trials_y)),
            ("seeds", _seed_pairs(table, x, y)),
        ):
            if len(vx) < 2:
                entry[pairing] = None
                continue
            test = paired_t_test(vx, vy)
            entry[pairing] = {
                "t": test.t,
                "p": test.p,
                "n": test.n,
                "mean_difference": test.mean_difference,
            }
        out.append(entry)
    return out


def group_rates(table: dict[str, np.ndarray], size: int) -> dict[str, list[float]]:
    """Each framework's success (mean over its seeds) in each disjoint group of `size`
    consecutive seeds of the table (stats.seed_groups): what `size`-seed studies would report."""
    groups = seed_groups(np.unique(table["seed"]), size)
    out = {}
    for framework in frameworks_in(table):
        mine = table["framework"] == framework
        own, rates = seed_rates(table["sustained_holding"][mine], table["seed"][mine])
        out[framework] = [float(rates[np.isin(own, g)].mean()) for g in groups]
    return out


def group_agreement(
    table: dict[str, np.ndarray], size: int, alpha: float
) -> dict[tuple[str, str], dict[str, int]]:
    """Per thesis ordering of the table: how many disjoint `size`-seed groups find the whole
    table's sign (over seeds) and how many find it at p < alpha over seeds and over trials."""
    groups = [t_tests(select_seeds(table, g)) for g in seed_groups(np.unique(table["seed"]), size)]
    out = {}
    for whole in t_tests(table):
        pair = (whole["x"], whole["y"])
        sign = np.sign(whole["seeds"]["mean_difference"])
        found = [next(t for t in g if (t["x"], t["y"]) == pair) for g in groups]
        out[pair] = {
            "groups": len(found),
            "same_sign": sum(np.sign(t["seeds"]["mean_difference"]) == sign for t in found),
            "seeds_significant": sum(t["seeds"]["p"] < alpha for t in found),
            "trials_significant": sum(t["trials"]["p"] < alpha for t in found),
        }
    return out


def _seed_pairs(table: dict[str, np.ndarray], x: str, y: str) -> tuple[np.ndarray, np.ndarray]:
    def rates(name):
        sel = table["framework"] == name
        seeds, values = seed_rates(table["sustained_holding"][sel], table["seed"][sel])
        return dict(zip(seeds.tolist(), values.tolist(), strict=True))

    a, b = rates(x), rates(y)
    common = sorted(set(a) & set(b))
    return np.array([a[s] for s in common]), np.array([b[s] for s in common])


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_summary_json(summary: dict[str, Any], path: str) -> None:
    temporary = path + ".tmp"
    with open(temporary, "w") as handle:
        json.dump(_json_safe(summary), handle, indent=2, allow_nan=False)
    os.replace(temporary, path)


def _pct(rate: dict[str, Any]) -> str:
    mean, se2 = rate["mean"], rate["se2"]
    if mean is None or not math.isfinite(mean):
        return "-"
    if se2 is None or not math.isfinite(se2):
        return f"{100 * mean:.1f}"
    return f"{100 * mean:.1f} ± {100 * se2:.1f}"


def _p(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.3g}"


def summary_markdown(summary: dict[str, Any]) -> str:
    """The tables of summary.md."""
    meta = summary["meta"]
    fws = summary["frameworks"]
    lines = ["# Evaluation summary", ""]
    for key, value in meta.items():
        lines.append(f"- {key}: {value}")
    lines += [
        "",
        "Success = sustained holding (lifted at the end of the lift stage and still held at the "
        "end of the hold stage), in %, mean over seeds ± 2 standard errors over seeds. "
        "Thesis figures: its test results over 240 cases x 40 seeds (thesis tables 4.6 and 5.2, "
        "figures 4.12 and 5.x; quoted in mjxgrasp/evaluate/thesis.py).",
        "",
        "## Success per framework and object type",
        "",
        "| framework | seeds | box | cylinder | sphere | all | thesis box / cyl / sphere / all |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, f in fws.items():
        ref = thesis.SUCCESS.get(name, {})
        ref_text = " / ".join(f"{ref[g]:.1f}" if g in ref else "-" for g in GROUPS)
        cells = " | ".join(_pct(f["success"][g]) for g in GROUPS)
        lines.append(f"| {name} | {len(f['seeds'])} | {cells} | {ref_text} |")
    lines += [
        "",
        "## Success per wrist-error case (A = 0 cm / 0 deg ... H = 7 cm / 14 deg)",
        "",
        "| framework | " + " | ".join(CASE_LETTERS) + " |",
        "| --- | " + " | ".join("---" for _ in CASE_LETTERS) + " |",
    ]
    for name, f in fws.items():
        lines.append(
            f"| {name} | " + " | ".join(_pct(f["by_case"][c]) for c in CASE_LETTERS) + " |"
        )
    labels = summary["mass_bins"]
    lines += ["", "## Success per mass bin", ""]
    lines += ["| framework | object | " + " | ".join(labels) + " |"]
    lines += ["| --- | --- | " + " | ".join("---" for _ in labels) + " |"]
    for name, f in fws.items():
        for g in GROUPS:
            cells = " | ".join(_pct(f["by_mass"][g][b]) for b in labels)
            lines.append(f"| {name} | {g} | {cells} |")
    lines += ["", "## Sustained lifting (end of the lift stage)", ""]
    lines += ["| framework | box | cylinder | sphere | all |", "| --- | --- | --- | --- | --- |"]
    for name, f in fws.items():
        lines.append(f"| {name} | " + " | ".join(_pct(f["lifting"][g]) for g in GROUPS) + " |")
    if summary["t_tests"]:
        lines += [
            "",
            "## One-sided paired t-tests (H1: x above y)",
            "",
            "Paired over trials (seed, case), as the thesis; and over seeds (per-seed rates).",
            "",
            "| x > y | mean diff (pts) | p (trials) | n | p (seeds) | n | thesis p |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for t in summary["t_tests"]:
            trials, seeds = t["trials"] or {}, t["seeds"] or {}
            diff = trials.get("mean_difference")
            diff_text = "-" if diff is None else f"{100 * diff:+.1f}"
            lines.append(
                f"| {t['x']} > {t['y']} | {diff_text} | {_p(trials.get('p'))} | "
                f"{trials.get('n', '-')} | {_p(seeds.get('p'))} | {seeds.get('n', '-')} | "
                f"{_p(t['thesis_p'])} |"
            )
    redrawn = [f"{name}: {f['redrawn_cases']}" for name, f in fws.items() if f.get("redrawn_cases")]
    lines += [
        "",
        "## Redrawn cases",
        "",
        "Cases whose reset knocked the object over and that ran with a redrawn wrist error of "
        "the same norms (cases.csv: reset_redraws, used_wrist_*): "
        + ("; ".join(redrawn) if redrawn else "none")
        + ".",
    ]
    issues = [
        f"{name}: {f['failed_episodes']} blown-up episodes, {f['unstable_resets']} unstable resets"
        for name, f in fws.items()
        if f["failed_episodes"] or f["unstable_resets"]
    ]
    if issues:
        lines += ["", "## Physics incidents (counted as failures)", ""]
        lines += [f"- {text}" for text in issues]
    return "\n".join(lines) + "\n"


def write_summary_markdown(summary: dict[str, Any], path: str) -> None:
    temporary = path + ".tmp"
    with open(temporary, "w") as handle:
        handle.write(summary_markdown(summary))
    os.replace(temporary, path)
