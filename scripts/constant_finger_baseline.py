"""Open-loop baselines that keep closing the fingers: success per object type on a case suite.

Every policy step commands the same finger action (fraction of the 8 deg per step limit; 0 is the
zero-action / scripted baseline) and no wrist motion. Shows whether squeezing harder rescues a
grasp (docs/RESULTS.md, sphere analysis). Usage:

    .venv/bin/python scripts/constant_finger_baseline.py [CASES.csv] [ACTION ...]
"""

from __future__ import annotations

import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.grasp_env import EnvConfig, GraspRefineEnv


def main(path: str, actions: list[float]) -> None:
    cases = case_lib.load_cases(path)
    n = cases.num_cases
    env = GraspRefineEnv(EnvConfig(num_envs=n, physics="c"), types=cases.object_type)
    batch = case_lib.to_jax(cases)

    @jax.jit
    def run(finger_action):
        state = env.reset_to_case(jax.random.key(0), batch)
        action = jnp.zeros((n, env.action_size)).at[:, 6:9].set(finger_action)
        state, _ = jax.lax.scan(
            lambda s, _: (env.step(s, action), None), state, None, env.config.episode_length
        )
        return state.info["sustained_holding"]

    for value in actions:
        start = time.time()
        held = np.asarray(run(value))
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
