"""Zero-action baseline on a case file: close until contact, scripted lift, hold (no refinement).

Prints the success rate (sustained holding) per object type and wrist-error case, and renders the
final frame of the first held and the first dropped episode of each object type. Usage:

    .venv/bin/python analysis/baseline_paper_cases.py CASES.csv OUT_DIR
"""

from __future__ import annotations

import os
import sys
import time

# offscreen GL must be chosen before mujoco is first imported (the env imports it)
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import jax  # noqa: E402
import numpy as np  # noqa: E402

from mjxgrasp.env import cases as case_lib  # noqa: E402
from mjxgrasp.env.config import EnvConfig  # noqa: E402
from mjxgrasp.evaluate import runner  # noqa: E402


def main(path: str, out: str) -> None:
    cases = case_lib.load_cases(path)
    env = runner.case_env(EnvConfig(physics="c"), cases)
    start = time.time()

    @jax.jit
    def run(key):
        # the zero action from eval.py's start states; the final state, for the frames
        first = runner.start_states(env, cases, key)
        final, _ = runner.rollout(env, runner.zero_policy, None, key, first)  # key unused
        return final

    final = run(runner.eval_key())
    held = np.asarray(final.info["sustained_holding"])
    print(f"{path}: {cases.num_cases} cases in {time.time() - start:.0f} s (compile included)")
    letters = case_lib.case_letter(cases.trans_l2_error)
    for t, name in enumerate(case_lib.OBJECT_TYPES):
        sel = cases.object_type == t
        by_case = " ".join(f"{c}:{held[sel & (letters == c)].mean():.1f}" for c in "ABCDEFGH")
        print(f"  {name:8s} success {held[sel].mean():.3f}  by case {by_case}")
    print(f"  all      success {held.mean():.3f}")
    os.makedirs(out, exist_ok=True)
    from mjxgrasp.render import render_frames, save_png
    from mjxgrasp.scene.objects import ObjectParams

    rows = np.asarray(final.data.core).view(np.float64)
    nq = env.physics.nq
    for t, name in enumerate(case_lib.OBJECT_TYPES):
        for outcome, label in ((True, "held"), (False, "dropped")):
            idx = np.flatnonzero((cases.object_type == t) & (held == outcome))
            if not idx.size:
                continue
            i = int(idx[0])
            obj = ObjectParams(
                type=np.int32(t), size=cases.dims[i], mass=cases.mass[i], inertia_scale=10.0
            )
            frame = render_frames(obj, rows[i, 1 : 1 + nq][None])[0]
            save_png(frame, os.path.join(out, f"{name}_{label}_case{i}.png"))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
