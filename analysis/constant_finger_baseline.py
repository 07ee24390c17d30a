"""Open-loop baselines that keep closing the fingers: success per object type on a case suite.

Every policy step commands the same finger action (fraction of the 8 deg per step limit; 0 is the
zero-action / scripted baseline) and no wrist motion. Shows whether squeezing harder rescues a
grasp (docs/RESULTS.md, sphere analysis). Usage:

    .venv/bin/python analysis/constant_finger_baseline.py [CASES.csv] [ACTION ...]
"""

from __future__ import annotations

import sys
import time

import jax.numpy as jnp
import numpy as np

from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import ACTION_SIZE
from mjxgrasp.evaluate import runner


def finger_policy(value, obs, key):
    """The same finger action `value` (the model's params) every step, no wrist motion."""
    return jnp.zeros((obs.shape[0], ACTION_SIZE)).at[:, 6:9].set(value)


def main(path: str, actions: list[float]) -> None:
    cases = case_lib.load_cases(path)
    # one model whose params are the finger action: one compile for every value
    group = runner.ModelGroup("constant-finger", np.arange(1), EnvConfig(), jnp.zeros(1))
    (evaluate,) = runner.make_evaluator(
        [group], cases, finger_policy, "c", columns=("sustained_holding",)
    )

    for value in actions:
        start = time.time()
        outcome = evaluate(runner.eval_key(), jnp.asarray([value], jnp.float32))
        held = np.asarray(outcome["sustained_holding"])[0] > 0
        rates = "  ".join(
            f"{name} {100 * held[cases.object_type == t].mean():.1f}%"
            for t, name in enumerate(case_lib.OBJECT_TYPES)
        )
        print(
            f"finger action {value:+.2f}: {rates}  all {100 * held.mean():.1f}%  "
            f"({time.time() - start:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    file = sys.argv[1] if len(sys.argv) > 1 else "configs/test_suite.csv"
    main(file, [float(a) for a in sys.argv[2:]] or [0.0, 0.25, 1.0])
