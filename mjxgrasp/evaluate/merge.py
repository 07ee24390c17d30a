"""One evaluation from several: `python -m mjxgrasp.evaluate.merge OUT PART [PART ...]`.

A study trained in parts (one framework per run) can be evaluated in parts too, each as soon as
its models are final: `eval.py --actors ACTORS --frameworks F --out PARTS/F` for each F, then this
merge. A framework's models are evaluated as one jitted group whatever else is in the call
(`runner.evaluate_groups`), so the merged cases.csv holds exactly the rows one `eval.py --actors
ACTORS` of every framework writes, in its order (frameworks sorted by name), and the summary's
rates and t-tests across frameworks are those of that one evaluation.

A framework's seeds may be split over several parts too (`eval.py --model-seeds`): a model's
episodes depend on its seed and the cases only (`runner.model_key`). Its rows are those of one
evaluation, except that XLA may sum the returns in another order for a vmap of another width
(float32 rounding: tests/test_eval.py).

The parts must agree on what was tested: the same cases (source and every case column), the
same policy and env config (its fingerprint), and no model (framework and seed) in two parts. A part's
cases.csv may be gzipped (cases.csv.gz).
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import shlex
import shutil
import sys

import numpy as np

from mjxgrasp import provenance
from mjxgrasp.evaluate import report, runner
from mjxgrasp.evaluate.cli import refuse_overwrite, write_evaluation
from mjxgrasp.text import counted

# meta entries that describe one part's evaluation run rather than what was tested
PER_PART = ("command", "git_commit", "git_dirty", "seconds", "backend", "note", "trained_steps")
# meta entries every part must share
SHARED = ("policy", "cases", "config_fingerprint")
SUMMED = ("models", "episodes", "seconds")


def read_part(folder: str) -> tuple[dict, dict[str, np.ndarray]]:
    """A part's summary meta and cases table."""
    summary_path = os.path.join(folder, "summary.json")
    if not os.path.isfile(summary_path):
        raise FileNotFoundError(f"{folder}: no summary.json (not an eval.py output)")
    with open(summary_path) as handle:
        meta = json.load(handle).get("meta", {})
    return meta, report.read_cases_csv(report.cases_file(folder))


def merge_tables(
    parts: list[tuple[str, dict, dict[str, np.ndarray]]],
) -> tuple[dict, dict[str, np.ndarray]]:
    """(folder, meta, table) of each part -> the merged meta and table; raises ValueError naming
    the parts and what differs when they did not test the same thing."""
    if not parts:
        raise ValueError("nothing to merge: no parts given")
    first_folder, first_meta, first_table = parts[0]
    for key in SHARED:
        for folder, meta, _ in parts[1:]:
            if meta.get(key) != first_meta.get(key):
                raise ValueError(
                    f"{folder} and {first_folder} differ in {key} ({meta.get(key)!r} vs "
                    f"{first_meta.get(key)!r}): they did not test the same thing"
                )
    reference = report.case_columns(first_table)
    owner: dict[tuple[str, int], str] = {}
    rows: dict[str, list[dict[str, np.ndarray]]] = {}
    for folder, _, table in parts:
        mine = report.case_columns(table)
        for column, values in reference.items():
            if not np.array_equal(mine[column], values):
                raise ValueError(
                    f"{folder} and {first_folder} hold different cases (column {column})"
                )
        for framework in dict.fromkeys(table["framework"].tolist()):
            sel = table["framework"] == framework
            for seed in np.unique(table["seed"][sel]).tolist():
                if (framework, seed) in owner:
                    raise ValueError(
                        f"framework {framework} seed {seed} is in both "
                        f"{owner[framework, seed]} and {folder}"
                    )
                owner[framework, seed] = folder
            rows.setdefault(framework, []).append({c: v[sel] for c, v in table.items()})
    by_framework = []
    for framework in sorted(rows):
        joined = {c: np.concatenate([r[c] for r in rows[framework]]) for c in runner.TABLE_COLUMNS}
        order = np.lexsort((joined["case_index"], joined["seed"]))  # as one eval.py's rows
        by_framework.append({c: v[order] for c, v in joined.items()})
    merged = {c: np.concatenate([r[c] for r in by_framework]) for c in runner.TABLE_COLUMNS}
    meta = {
        k: v
        for k, v in first_meta.items()
        if k not in PER_PART and k not in SUMMED and all(m.get(k) == v for _, m, _ in parts)
    }
    for key in SUMMED:
        if all(key in m for _, m, _ in parts):
            meta[key] = round(sum(m[key] for _, m, _ in parts), 1)
    held: dict[str, dict[str, list[int]]] = {folder: {} for folder, _, _ in parts}
    for (framework, seed), folder in sorted(owner.items()):
        held[folder].setdefault(framework, []).append(seed)
    meta["parts"] = [
        {
            "folder": folder,
            "frameworks": sorted(held[folder]),
            "seeds": held[folder],
            **{k: m[k] for k in PER_PART if k in m},
        }
        for folder, m, _ in parts
    ]
    return meta, merged


def merge(out: str, folders: list[str], plots: bool = True, argv: list[str] | None = None) -> dict:
    """Merge the eval.py outputs in `folders` into `out` (cases.csv, summary.json, summary.md,
    plots; the parts' suite.csv where they drew a suite); returns the summary."""
    parts = [(folder, *read_part(folder)) for folder in folders]
    meta, table = merge_tables(parts)
    suites = [os.path.join(f, "suite.csv") for f in folders if os.path.isfile(f"{f}/suite.csv")]
    for suite in suites[1:]:
        if not filecmp.cmp(suite, suites[0], shallow=False):
            raise ValueError(f"{suite} and {suites[0]} differ: the parts drew different suites")
    os.makedirs(out, exist_ok=True)
    if suites:
        shutil.copyfile(suites[0], os.path.join(out, "suite.csv"))
    meta.update(provenance.git_state())
    meta["command"] = "python -m mjxgrasp.evaluate.merge " + shlex.join(argv or [out, *folders])
    summary, _ = write_evaluation(table, meta, out, plots=plots)
    return summary


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.evaluate.merge",
        allow_abbrev=False,
        description="Merge eval.py outputs of disjoint models on the same cases into one.",
    )
    parser.add_argument("out", help="output folder")
    parser.add_argument("parts", nargs="+", help="eval.py output folders")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--force", action="store_true", help="overwrite an evaluation in OUT")
    args = parser.parse_args(argv)
    if refuse_overwrite(args.out, args.force):
        return 2
    try:
        summary = merge(args.out, args.parts, plots=not args.no_plots, argv=argv)
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    models = summary["meta"].get("models", "?")
    print(
        f"merged {counted(len(args.parts), 'part')} "
        f"({counted(len(summary['frameworks']), 'framework')}, {models} models) -> {args.out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
