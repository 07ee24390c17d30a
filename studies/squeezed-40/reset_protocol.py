"""The test protocol's reset, before and after issue 19, on case suites: the zero action's success.

For each suite (the project's, the thesis's 240 cases, and suites drawn with `--fresh SEED`) and
each protocol it runs eval.py's start states (the reset with eval.py's key) and the zero action
(close until contact, scripted lift and hold), and prints per object type: success over all cases,
success over the cases the reset leaves standing, how many cases are still knocked over after the
last try, how many stood only on a retry, and how many standing ones end at the first step (a
finger closed to its limit in the reset: the 3-rad rule ends the episode whatever the policy
does; mjxgrasp.analysis.episode_ends reads the joints). The protocols:

- before: the grip squeezes 0.2 rad past the contact, a knocked-over case is retried 3 times along
  the same straight approach (the same physics: it falls every time);
- after (the defaults): 0.4 rad, up to 8 tries along varied approaches (ApproachVariation).

With `--squeeze 0.2 0.3 ...` it instead sweeps the grip's squeeze under the after protocol (its
retries as they are), the sweep behind the choice of 0.4 (studies/squeezed-40/README.md).

    .venv/bin/python studies/squeezed-40/reset_protocol.py [--fresh 777 ...] [--squeeze 0.2 0.3 ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.evaluate import runner

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THESIS_CASES = os.path.join(ROOT, "..", "shared", "reference", "paper_test_cases.csv")
PROTOCOLS = {
    "before": dict(contact_squeeze=0.2, case_reset_tries=3, retry_max_bow=0.0, retry_min_pace=1.0),
    "after": {},
}


def protocol_outcome(config: EnvConfig, cases: case_lib.GraspCase) -> dict[str, np.ndarray]:
    """Per case: reset tries, still knocked over, held by the zero action, episode length."""
    columns = ("sustained_holding", "reset_unstable", "reset_tries", "episode_length")
    outcome = runner.zero_action_outcomes(config, cases, columns)
    return {
        "tries": outcome["reset_tries"].astype(int),
        "unstable": outcome["reset_unstable"] > 0.5,
        "held": outcome["sustained_holding"] > 0.5,
        "length": outcome["episode_length"].astype(int),
    }


def report(name: str, cases: case_lib.GraspCase, outcome: dict[str, np.ndarray]) -> str:
    held, unstable, tries = outcome["held"], outcome["unstable"], outcome["tries"]
    first_step = ~unstable & (outcome["length"] <= 1)
    parts = []
    for t, type_name in enumerate(case_lib.OBJECT_TYPES):
        rows = np.asarray(cases.object_type) == t
        standing = rows & ~unstable
        parts.append(
            f"{type_name} {100 * held[rows].mean():.1f} % (standing {100 * held[standing].mean():.1f} % "
            f"of {standing.sum()}; knocked over {unstable[rows].sum()}, "
            f"stood on a retry {(rows & ~unstable & (tries > 1)).sum()}, "
            f"standing but over at the first step {(rows & first_step).sum()})"
        )
    return f"{name}: " + " | ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fresh", type=int, nargs="*", default=[], help="seeds of fresh suites")
    parser.add_argument(
        "--squeeze", type=float, nargs="*", default=[], help="sweep these contact_squeeze values"
    )
    args = parser.parse_args()
    suites = {
        "project suite": case_lib.load_cases(default_suite_path()),
        "thesis's cases": case_lib.load_cases(THESIS_CASES),
        **{f"fresh suite {s}": case_lib.generate_test_suite(s) for s in args.fresh},
    }
    protocols = PROTOCOLS
    if args.squeeze:
        protocols = {f"squeeze {q:g}": {"contact_squeeze": q} for q in args.squeeze}
    for suite, cases in suites.items():
        for protocol, changes in protocols.items():
            started = time.time()
            outcome = protocol_outcome(dataclasses.replace(EnvConfig(), **changes), cases)
            line = report(f"{suite}, {protocol}", cases, outcome)
            print(f"{line} [{time.time() - started:.0f} s]", flush=True)
            if protocol == "after":
                still = np.flatnonzero(outcome["unstable"])
                print(
                    f"  still knocked over after {EnvConfig().case_reset_tries} tries: rows {still.tolist()}"
                )


if __name__ == "__main__":
    main()
