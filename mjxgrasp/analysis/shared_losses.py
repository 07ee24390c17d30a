"""Whether frameworks lose the same trials, and how each framework's seeds spread.

Reads an eval.py folder's cases table and prints, per framework, its seeds' success in 10-point
bins (seeds that learned and seeds that did not show as two clusters) with the mean of the seeds
at or above 50 % and of those below; per thesis ordering x > y present, the correlation over
cases of the two frameworks' per-case success (mean over seeds) and the share of x's lost trials
that fall on cases y also loses in more than half its seeds; and the hard cases, those that no
framework holds in more than `--hard` (default 25 %) of its seeds, by object type and
wrist-error letter, how their trials end (every reset try knocked the object over; after step
1, a finger the reset left past the joint limit; later), and the share of every framework's lost
trials they hold. Frameworks whose
losses fall on the same cases are held back by those cases rather than by their rewards, which
is how a missed ordering is measured. Usage:

    .venv/bin/python -m mjxgrasp.analysis.shared_losses studies/thesis-reset/eval-paper [--hard 0.25]
"""

from __future__ import annotations

import argparse

import numpy as np

from mjxgrasp.env.cases import CASE_LETTERS
from mjxgrasp.evaluate import report, thesis
from mjxgrasp.evaluate.stats import frameworks_in, seed_rates


def case_counts(
    table: dict[str, np.ndarray], framework: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(case indices sorted, trials held per case, trials per case) of the framework's seeds."""
    mine = table["framework"] == framework
    index, position = np.unique(table["case_index"][mine].astype(np.int64), return_inverse=True)
    held = np.bincount(position, weights=table["sustained_holding"][mine], minlength=len(index))
    return index, held, np.bincount(position, minlength=len(index)).astype(np.float64)


def seed_spread(per_seed: np.ndarray) -> str:
    """Per-seed success (0-1) in 10-point bins ("80-90 %: 9"; 100 % counts in the last bin),
    then the means of the seeds at or above 50 % and below."""
    # a rate on an edge (e.g. 168 / 240 = 70 %) goes up whatever its float rounding
    counts = np.bincount(np.clip(np.floor(10 * per_seed + 1e-9), 0, 9).astype(int), minlength=10)
    cells = [f"{10 * i}-{10 * i + 10} %: {n}" for i, n in enumerate(counts) if n]
    high, low = per_seed[per_seed >= 0.5], per_seed[per_seed < 0.5]
    means = [
        f"{len(part)} seed{'s' * (len(part) != 1)} {name} 50 % hold {100 * part.mean():.1f} %"
        for name, part in (("at or above", high), ("below", low))
        if len(part)
    ]
    return ", ".join(cells) + "; " + ", ".join(means)


def shared_losses_report(table: dict[str, np.ndarray], hard: float) -> list[str]:
    """The report's lines for one cases table."""
    if not 0.0 <= hard < 1.0:
        raise ValueError(f"hard must be in [0, 1), got {hard}")
    frameworks = frameworks_in(table)
    lines = ["Seeds' success, per framework:"]
    for framework in frameworks:
        mine = table["framework"] == framework
        seeds, per_seed = seed_rates(table["sustained_holding"][mine], table["seed"][mine])
        lines.append(f"  {framework} ({len(seeds)} seeds): {seed_spread(per_seed)}")

    counts = {f: case_counts(table, f) for f in frameworks}
    rates = {f: (index, held / trials) for f, (index, held, trials) in counts.items()}
    lost_on = {f: trials - held for f, (_, held, trials) in counts.items()}  # lost trials per case

    lines.append(
        "Thesis orderings x > y: correlation over cases of per-case success; share of x's lost "
        "trials on cases y loses in more than half its seeds:"
    )
    present = set(frameworks)
    for x, y in thesis.ORDERINGS:
        if x not in present or y not in present:
            continue
        (cx, rx), (cy, ry) = rates[x], rates[y]
        common, ix, iy = np.intersect1d(cx, cy, return_indices=True)
        corr = np.corrcoef(rx[ix], ry[iy])[0, 1] if len(common) > 1 else float("nan")
        lost_x = lost_on[x][ix]
        share = lost_x[ry[iy] < 0.5].sum() / lost_x.sum() if lost_x.sum() else float("nan")
        lines.append(
            f"  {x} > {y}: r = {corr:.2f}, {100 * share:.0f} % of {x}'s "
            f"{int(lost_x.sum())} lost trials"
        )

    index, first = np.unique(table["case_index"].astype(np.int64), return_index=True)
    best = np.zeros(len(index))
    for cx, rx in rates.values():
        where = np.searchsorted(index, cx)
        best[where] = np.maximum(best[where], rx)
    hard_cases = index[best <= hard]
    rows = first[best <= hard]  # each hard case's first row: its object type and letter
    kinds = [
        f"{t} {letter}: {n}"
        for t in dict.fromkeys(table["object_type"])
        for letter in CASE_LETTERS
        if (
            n := int(
                np.sum((table["object_type"][rows] == t) & (table["case_letter"][rows] == letter))
            )
        )
    ]
    lines.append(
        f"Hard cases (no framework holds them in more than {100 * hard:.0f} % of its seeds): "
        f"{len(hard_cases)} of {len(index)}" + (f" ({', '.join(kinds)})" if kinds else "")
    )
    if len(hard_cases):
        trials = np.isin(table["case_index"].astype(np.int64), hard_cases)
        unstable = table["reset_unstable"][trials] > 0.5
        step_one = ~unstable & (table["episode_length"][trials] <= 1)
        lines.append(
            f"  their trials: {100 * unstable.mean():.0f} % knocked over by every reset try, "
            f"{100 * step_one.mean():.0f} % ended after step 1 (a finger the reset left above "
            f"the joint limit), {100 * (1 - unstable.mean() - step_one.mean()):.0f} % later"
        )
    for framework in frameworks:
        cx = rates[framework][0]
        on_hard = np.isin(cx, hard_cases)
        total = lost_on[framework].sum()
        share = lost_on[framework][on_hard].sum() / total if total else float("nan")
        lines.append(
            f"  {framework}: {100 * share:.0f} % of its {int(total)} lost trials are on them"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.shared_losses", description=__doc__.splitlines()[0]
    )
    parser.add_argument("folder", help="eval.py output folder (cases.csv or cases.csv.xz)")
    parser.add_argument(
        "--hard",
        type=float,
        default=0.25,
        help="a case is hard where no framework holds it in more than this share of its seeds",
    )
    args = parser.parse_args(argv)
    if not 0.0 <= args.hard < 1.0:
        parser.error(f"--hard must be in [0, 1), got {args.hard}")
    try:
        table = report.read_cases_csv(report.cases_file(args.folder))
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    print(f"# {args.folder}")
    print("\n".join(shared_losses_report(table, args.hard)))


if __name__ == "__main__":
    main()
