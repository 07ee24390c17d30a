"""How long the measured close-until-contact runs on draws from the TRAINING distribution.

The close's time-out (EnvConfig.close_max_time) is a setting: it is chosen here, on training
draws (GraspRefineEnv.sample_cases with seed --seed), never on a test suite. The close runs under
a long time-out (--max-time) and the script prints the quantiles of the time at which it stopped,
how many closes timed out, and how many fingers touched.

    python studies/thesis-reset/close_time.py --envs 60 --seed 1
"""

from __future__ import annotations

import argparse
import sys

import jax
import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=60, help="draws (a multiple of 3)")
    parser.add_argument("--seed", type=int, default=1, help="the training draws' seed")
    parser.add_argument("--max-time", type=float, default=6.0, help="time-out to measure under")
    parser.add_argument("--physics", default="c")
    args = parser.parse_args(argv)
    if args.envs < 3 or args.envs % 3:
        parser.error(f"--envs must be a positive multiple of 3, got {args.envs}")
    config = EnvConfig(num_envs=args.envs, physics=args.physics, close_max_time=args.max_time)
    types = np.arange(args.envs) % 3
    env = GraspRefineEnv(config, types=types)
    cases = env.sample_cases(jax.random.key(args.seed))

    _, info = jax.jit(lambda c: env.close_on(c, with_info=True))(cases)
    chunk = env.grasp_script.substeps * env.dt
    seconds = np.asarray(info["close_chunks"]) * chunk
    touched = np.asarray(info["touched"]).sum(-1)
    timed_out = np.asarray(info["close_chunks"]) >= env.grasp_script.close
    print(f"{args.envs} training draws (seed {args.seed}), time-out {args.max_time} s")
    for t in range(3):
        mine = types == t
        q = np.quantile(seconds[mine], [0.5, 0.9, 0.99, 1.0])
        print(
            f"  {OBJECT_TYPES[t]:8s} close time median {q[0]:.2f} s, 90 % {q[1]:.2f}, "
            f"99 % {q[2]:.2f}, max {q[3]:.2f}; timed out {int(timed_out[mine].sum())}; "
            f"fingers touched {np.bincount(touched[mine], minlength=4).tolist()} (0..3)"
        )
    q = np.quantile(seconds, [0.5, 0.9, 0.99, 1.0])
    print(f"  all      median {q[0]:.2f} s, 90 % {q[1]:.2f}, 99 % {q[2]:.2f}, max {q[3]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
