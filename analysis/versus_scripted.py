"""Per-case comparison of trained models with the scripted zero action on the same cases.

For each framework of an eval.py output: the (seed, case) trials it holds and the zero action
drops ("won") and the reverse ("lost"), and the success per wrist-error case letter beside the
zero action's (a study report's "Where the goal is missed"). Usage:

    .venv/bin/python analysis/versus_scripted.py RESULTS/eval-suite BASELINES/scripted-suite
"""

from __future__ import annotations

import csv
import sys

import numpy as np

from mjxgrasp.env.cases import CASE_LETTERS
from mjxgrasp.evaluate import report


def _true(value: str) -> bool:
    return value in ("1", "1.0", "True", "true")


def main(trained_dir: str, scripted_dir: str) -> None:
    with report.open_cases(report.cases_file(scripted_dir)) as handle:
        zero = {int(r["case_index"]): _true(r["sustained_holding"]) for r in csv.DictReader(handle)}
    with report.open_cases(report.cases_file(trained_dir)) as handle:
        rows = list(csv.DictReader(handle))
    for framework in dict.fromkeys(r["framework"] for r in rows):
        own = [r for r in rows if r["framework"] == framework]
        held = np.array([_true(r["sustained_holding"]) for r in own])
        base = np.array([zero[int(r["case_index"])] for r in own])
        letter = np.array([r["case_letter"] for r in own])
        per_letter = " ".join(
            f"{c} {100 * held[letter == c].mean():.0f}/{100 * base[letter == c].mean():.0f}"
            for c in CASE_LETTERS
            if (letter == c).any()
        )
        print(
            f"{framework}: won {int((held & ~base).sum())}, lost {int((~held & base).sum())} of "
            f"{len(own)} trials; held % by case (trained/zero action): {per_letter}"
        )


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
