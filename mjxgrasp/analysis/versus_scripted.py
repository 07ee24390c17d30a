"""Per-case comparison of trained models with the scripted zero action on the same cases.

For each framework of an eval.py output: the (seed, case) trials it holds and the zero action
drops ("won") and the reverse ("lost"), and the success per wrist-error case letter beside the
zero action's (a study report's "Where the goal is missed"). Usage:

    .venv/bin/python -m mjxgrasp.analysis.versus_scripted TRAINED_EVAL SCRIPTED_EVAL
    .venv/bin/python -m mjxgrasp.analysis.versus_scripted studies/squeezed-40/eval-suite \\
        studies/squeezed-40/baselines/scripted-suite
"""

from __future__ import annotations

import argparse
import csv

import numpy as np

from mjxgrasp.env.cases import CASE_LETTERS
from mjxgrasp.evaluate import report


def _true(value: str) -> bool:
    return value in ("1", "1.0", "True", "true")


def compare(trained_dir: str, scripted_dir: str) -> list[str]:
    """One line per framework of the eval.py folder `trained_dir`: its trials won and lost
    against the zero action's evaluation `scripted_dir` of the same cases, and held % per case."""
    with report.open_cases(report.cases_file(scripted_dir)) as handle:
        zero = {int(r["case_index"]): _true(r["sustained_holding"]) for r in csv.DictReader(handle)}
    with report.open_cases(report.cases_file(trained_dir)) as handle:
        rows = list(csv.DictReader(handle))
    lines = []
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
        lines.append(
            f"{framework}: won {int((held & ~base).sum())}, lost {int((~held & base).sum())} of "
            f"{len(own)} trials; held % by case (trained/zero action): {per_letter}"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.versus_scripted", description=__doc__.splitlines()[0]
    )
    parser.add_argument("trained", help="eval.py output folder of the trained models")
    parser.add_argument("scripted", help="eval.py output folder of the zero action (scripted)")
    args = parser.parse_args(argv)
    try:
        lines = compare(args.trained, args.scripted)
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    for line in lines:
        print(line)


if __name__ == "__main__":
    main()
