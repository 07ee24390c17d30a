"""What storing the actors in float16 does to an evaluation: two evaluations of the same models on
the same cases (e.g. the float32 per-model files and the packed float16 ones), trial by trial.

    git checkout b67e8d7 -- results/study-40/eval-suite/actors   # the float32 files
    git checkout f384e52 -- studies/squeezed-40/actors                # the float16 ones
    for a in results/study-40/eval-suite/actors studies/squeezed-40/actors; do
        .venv/bin/python eval.py --actors $a --frameworks epsdelta-none \
            --cases mjxgrasp/data/test_suite.csv --no-plots --no-progress \
            --out runs/pack-check/$(basename $(dirname $a))
    done
    .venv/bin/python studies/squeezed-40/pack_check.py runs/pack-check/eval-suite \
        runs/pack-check/squeezed-40 --framework epsdelta-none \
        --record studies/squeezed-40/eval-suite

Prints, for each pair (the record against the float32 re-run, the float32 re-run against float16),
how many trials change outcome and the largest change of a seed's success rate.
"""

from __future__ import annotations

import argparse

import numpy as np

from mjxgrasp.evaluate import report


def _rows(folder: str, framework: str) -> dict[str, np.ndarray]:
    table = report.read_cases_csv(report.cases_file(folder))
    mine = table["framework"] == framework
    if not mine.any():
        raise SystemExit(f"{folder} holds no trials of {framework}")
    order = np.lexsort((table["case_index"][mine], table["seed"][mine]))
    return {key: value[mine][order] for key, value in table.items()}


def compare(a: dict, b: dict) -> str:
    """One line: trials whose outcome differs, success of each, the largest per-seed change."""
    same = np.array_equal(a["seed"], b["seed"]) and np.array_equal(a["case_index"], b["case_index"])
    if not same:
        raise SystemExit("the two evaluations hold different trials")
    held = [x["sustained_holding"] for x in (a, b)]
    changed = int((held[0] != held[1]).sum())
    seeds = np.unique(a["seed"])
    per_seed = [abs(held[0][a["seed"] == s].mean() - held[1][a["seed"] == s].mean()) for s in seeds]
    return (
        f"{changed} of {len(held[0])} trials change outcome ({100 * changed / len(held[0]):.2f} %); "
        f"success {100 * held[0].mean():.2f} -> {100 * held[1].mean():.2f} %; "
        f"largest change of one seed's success {100 * max(per_seed):.2f} points"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("float32", help="eval.py folder of the float32 models")
    parser.add_argument("float16", help="eval.py folder of the same models stored in float16")
    parser.add_argument("--framework", required=True)
    parser.add_argument("--record", help="the study's evaluation of the same models, if any")
    args = parser.parse_args(argv)
    full, half = _rows(args.float32, args.framework), _rows(args.float16, args.framework)
    if args.record:
        print(f"record -> float32 today: {compare(_rows(args.record, args.framework), full)}")
    print(f"float32 -> float16: {compare(full, half)}")


if __name__ == "__main__":
    main()
