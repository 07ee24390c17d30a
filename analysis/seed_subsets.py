"""What 4 or 8 seeds could have shown, from one evaluation of many seeds (issue 19).

Splits each framework's seeds (in order) into disjoint groups of k (default 4 and 8, the earlier
studies' sizes) and, from eval.py's cases.csv, prints per framework the success of all seeds and
the range of the groups' means, then per thesis ordering present the 40-seed difference and
one-sided p (paired over seeds and over trials, as summary.json) beside how many k-seed groups
find the same sign and how many find it significant (p < 0.01). Reads the same rows as
summary.json, so its all-seed figures are the summary's.

    .venv/bin/python analysis/seed_subsets.py results/study-40/eval-suite [--sizes 4 8]
"""

from __future__ import annotations

import argparse

import numpy as np

from mjxgrasp.evaluate import report
from mjxgrasp.evaluate.stats import frameworks_in, seed_groups, seed_rates, select_seeds

ALPHA = 0.01


def subsets_report(table: dict[str, np.ndarray], sizes: list[int]) -> list[str]:
    seeds = np.unique(table["seed"])
    lines = [f"{len(seeds)} seeds; groups: {', '.join(f'{len(seeds) // k} of {k}' for k in sizes)}"]
    for framework in frameworks_in(table):
        mine = table["framework"] == framework
        own, rates = seed_rates(table["sustained_holding"][mine], table["seed"][mine])
        cells = [f"{framework}: {100 * rates.mean():.1f} % over all"]
        for k in sizes:
            means = [100 * rates[np.isin(own, g)].mean() for g in seed_groups(seeds, k)]
            cells.append(f"{k}-seed groups {min(means):.1f}-{max(means):.1f} %")
        lines.append(", ".join(cells))
    full = {(t["x"], t["y"]): t for t in report.t_tests(table)}
    groups = {
        k: [report.t_tests(select_seeds(table, g)) for g in seed_groups(seeds, k)] for k in sizes
    }
    for (x, y), test in full.items():
        diff = 100 * test["seeds"]["mean_difference"]
        cells = [
            f"{x} > {y}: {diff:+.1f} pts, p {test['seeds']['p']:.2g} over seeds, "
            f"{test['trials']['p']:.2g} over trials"
        ]
        for k in sizes:
            found = [next(t for t in g if (t["x"], t["y"]) == (x, y)) for g in groups[k]]
            same = sum(np.sign(t["seeds"]["mean_difference"]) == np.sign(diff) for t in found)
            seeds_sig = sum(t["seeds"]["p"] < ALPHA for t in found)
            trials_sig = sum(t["trials"]["p"] < ALPHA for t in found)
            cells.append(
                f"{k} seeds: same sign {same}/{len(found)}, p < {ALPHA} over seeds "
                f"{seeds_sig}/{len(found)}, over trials {trials_sig}/{len(found)}"
            )
        lines.append(" | ".join(cells))
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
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
