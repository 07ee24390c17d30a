"""Fingers the reset closes to their limit, per object type, on a case suite.

A finger that touches nothing in the close runs on to its limit (pi); its proximal angle is then
above the public code's joint_lim (3 rad, EnvConfig.max_proximal_angle), so the episode ends
after the first step unless that step opens the finger below 3 rad. The script runs eval.py's
reset (runner.start_states, the same key) on the suite and writes the counts as JSON.

    python studies/thesis-reset/limits.py --cases mjxgrasp/data/test_suite.csv --out runs/x/limits.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import jax
import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.evaluate import runner
from mjxgrasp.train.config import load_config_file


def finger_limits(config: EnvConfig, cases: case_lib.GraspCase, physics: str = "c") -> dict:
    """Per object type: cases, cases with a finger above max_proximal_angle after the reset,
    cases with a finger whose command reached its limit, and cases redrawn."""
    env = runner.case_env(config, cases, physics)
    start = jax.jit(lambda: runner.start_states(env, cases))()
    joints = np.asarray(start.data.readout.joint_pos)[:, :3]
    command = np.asarray(start.info["command"])[:, 6:9]
    over = np.any(joints > config.max_proximal_angle, -1)
    at_limit = np.any(command >= config.finger_limit - 1e-4, -1)
    redrawn = np.asarray(start.info["reset_tries"]) > 1
    types = np.asarray(cases.object_type)
    out = {}
    for t, name in enumerate(OBJECT_TYPES):
        mine = types == t
        out[name] = {
            "cases": int(mine.sum()),
            "finger_over_3_rad": int((over & mine).sum()),
            "finger_command_at_limit": int((at_limit & mine).sum()),
            "retried": int((redrawn & mine).sum()),
        }
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=None, help="case file (paper_test_cases.csv format)")
    parser.add_argument("--suite-seed", type=int, default=None, help="or a fresh suite's seed")
    parser.add_argument("--config", default=None, help="TOML config (default: the defaults)")
    parser.add_argument("--out", required=True, help="JSON file to write")
    args = parser.parse_args(argv)
    if (args.cases is None) == (args.suite_seed is None):
        parser.error("give --cases FILE or --suite-seed SEED (one of them)")
    try:
        if args.cases:
            cases = case_lib.load_cases(args.cases)
        else:
            cases = case_lib.generate_test_suite(args.suite_seed)
        config = load_config_file(args.config).env if args.config else EnvConfig()
    except (FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    counts = finger_limits(config, cases)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out + ".tmp", "w") as handle:
        json.dump(counts, handle, indent=2)
    os.replace(args.out + ".tmp", args.out)
    print(json.dumps(counts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
