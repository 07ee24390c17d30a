"""What 4 or 8 seeds could have shown, from one evaluation of many seeds (issue 19).

Splits each framework's seeds (in order) into disjoint groups of k (default 4 and 8, the earlier
studies' sizes) and, from eval.py's cases.csv, prints per framework the success of all seeds and
the range of the groups' means, then per thesis ordering present the 40-seed difference and
one-sided p (paired over seeds and over trials, as summary.json) beside how many k-seed groups
find the same sign and how many find it significant (p < 0.01). Reads the same rows as
summary.json, so its all-seed figures are the summary's.

    .venv/bin/python -m mjxgrasp.analysis.seed_subsets studies/squeezed-40/eval-suite [--sizes 4 8]
"""

from __future__ import annotations

import argparse

import numpy as np

from mjxgrasp.evaluate import report
from mjxgrasp.evaluate.stats import frameworks_in, seed_rates, select_seeds

ALPHA = 0.01


def subsets_report(table: dict[str, np.ndarray], sizes: list[int]) -> list[str]:
    """The report's lines. Where the frameworks hold different seeds (a study still training),
    only the seeds every framework holds are grouped, and group sizes above their count are
    left out."""
    held = [set(table["seed"][table["framework"] == f].tolist()) for f in frameworks_in(table)]
    common = np.array(sorted(set.intersection(*held)), dtype=np.int64)
    every = len(np.unique(table["seed"]))
    shared = ""
    if len(common) < every:
        table = select_seeds(table, common)
        shared = f" (the seeds every framework holds, of {every})"
    sizes = [k for k in sizes if k <= len(common)]
    seeds = np.unique(table["seed"])
    groups = ", ".join(f"{len(seeds) // k} of {k}" for k in sizes) or "none"
    lines = [f"{len(seeds)} seeds{shared}; groups: {groups}"]
    rates = {k: report.group_rates(table, k) for k in sizes}
    for framework in frameworks_in(table):
        mine = table["framework"] == framework
        _, per_seed = seed_rates(table["sustained_holding"][mine], table["seed"][mine])
        cells = [f"{framework}: {100 * per_seed.mean():.1f} % over all"]
        for k in sizes:
            means = 100 * np.array(rates[k][framework])
            cells.append(f"{k}-seed groups {means.min():.1f}-{means.max():.1f} %")
        lines.append(", ".join(cells))
    agreement = {k: report.group_agreement(table, k, ALPHA) for k in sizes}
    for test in report.t_tests(table):
        pair = (test["x"], test["y"])
        cells = [
            f"{pair[0]} > {pair[1]}: {100 * test['seeds']['mean_difference']:+.1f} pts, "
            f"p {test['seeds']['p']:.2g} over seeds, {test['trials']['p']:.2g} over trials"
        ]
        for k in sizes:
            a = agreement[k][pair]
            n = a["groups"]
            cells.append(
                f"{k} seeds: same sign {a['same_sign']}/{n}, p < {ALPHA} over seeds "
                f"{a['seeds_significant']}/{n}, over trials {a['trials_significant']}/{n}"
            )
        lines.append(" | ".join(cells))
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.seed_subsets", description=__doc__.splitlines()[0]
    )
    parser.add_argument("folder", help="eval.py output folder (cases.csv or cases.csv.gz)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 8])
    args = parser.parse_args(argv)
    if any(k < 2 for k in args.sizes):
        parser.error("--sizes must be 2 or more (a t-test over seeds needs two)")
    try:
        table = report.read_cases_csv(report.cases_file(args.folder))
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    print(f"# {args.folder}")
    print("\n".join(subsets_report(table, args.sizes)))


if __name__ == "__main__":
    main()
