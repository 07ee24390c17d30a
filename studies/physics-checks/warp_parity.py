"""MJX-Warp against MuJoCo C (and MJX-JAX) on the same cases: the zero action and a held cuboid.

Two checks, printed one line each (issue 14's parity):

1. The zero action (eval.py's scripted baseline: close until contact, scripted lift and hold)
   on every case of a suite with each back-end, from the same reset key: success per object
   type, and per case whether `warp` (and `mjx`) gives the same outcome as `c`. Goal: within
   3 points of `c` per type, the same outcome on >= 95 % of cases.
2. The summed contact force on held cuboids (the env's `contact_force_sum`: the sum over links of
   |force the link applies|): scripted grasps (env/grasp_script.py) of the same random cuboids on
   `c` and `warp`, at the end of the hold, per grasp against `c` (goal: within 5 %); beside it
   the net force |sum of the links' forces| against m g (static balance), and the same sum at the
   end of the zero-action episodes on the suite's cuboids that both back-ends hold.

Usage:
    .venv/bin/python studies/physics-checks/warp_parity.py          # suite, c + warp + mjx
    .venv/bin/python studies/physics-checks/warp_parity.py --cases FILE --backends c warp --out DIR

`--out DIR` keeps each back-end's cases table (DIR/BACKEND/cases.csv, eval.py's format). The
record (docs/physics.md, "Parity with the C back-end"), its output in
studies/physics-checks/warp-parity:

    .venv/bin/python studies/physics-checks/warp_parity.py \\
        --out studies/physics-checks/warp-parity/suite
    .venv/bin/python studies/physics-checks/warp_parity.py \\
        --cases studies/physics-checks/warp-parity/cases-seed1414.csv --backends c warp \\
        --cuboids 0 --out studies/physics-checks/warp-parity/seed1414
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.cases import sample_objects
from mjxgrasp.env.grasp_script import object_ground_truth, scripted_grasp
from mjxgrasp.evaluate import report, runner
from mjxgrasp.physics import make_physics

DEFAULT_CASES = str(default_suite_path())


def zero_action_table(cases: case_lib.GraspCase, physics: str) -> tuple[dict, float]:
    """eval.py's scripted baseline on `cases` with one back-end; (cases table, seconds)."""
    started = time.time()
    groups = runner.baseline_groups("scripted", 1)
    table = runner.evaluate_groups(groups, cases, runner.zero_policy, physics, runner.eval_key())
    return table, time.time() - started


def held(table: dict) -> np.ndarray:
    return table["sustained_holding"] > 0.5


def zero_action_line(name: str, table: dict, seconds: float, reference: dict | None) -> str:
    """Success per type (and, against `reference`, the gap per type and the agreement)."""
    types = table["object_type"]
    ok = held(table)
    parts = [f"zero_action physics={name}"]
    for label in OBJECT_TYPES:
        parts.append(f"{label}={100 * ok[types == label].mean():.1f}%")
    parts.append(f"all={100 * ok.mean():.1f}%")
    if reference is not None:
        ref = held(reference)
        gaps = [100 * (ok[types == t].mean() - ref[types == t].mean()) for t in OBJECT_TYPES]
        same = (ok == ref).mean()
        parts.append("gap_vs_c=" + "/".join(f"{g:+.1f}" for g in gaps))
        parts.append(f"same_outcome={100 * same:.1f}%")
        parts.append(f"pass={max(abs(g) for g in gaps) <= 3.0 and same >= 0.95}")
    parts.append(f"unstable_resets={int(table['reset_unstable'].sum())}")
    parts.append(f"seconds={seconds:.0f}")
    return " ".join(parts)


def held_cuboid_forces(physics: str, n: int, seed: int) -> dict[str, np.ndarray]:
    """Scripted grasps of `n` random cuboids: held flags, summed and net contact force, m g."""
    ph = make_physics(None, n, physics, types=np.zeros(n, np.int32))
    obj = sample_objects(jax.random.PRNGKey(seed), ph.types)
    state, trace = jax.jit(lambda o, g: scripted_grasp(ph, o, g))(obj, object_ground_truth(ph, obj))
    force = np.asarray(ph.sense(state).force_world)  # (n, links, 3)
    return {
        "held": np.asarray(trace["held"]),
        "force_sum": np.linalg.norm(force, axis=-1).sum(1),
        "net": np.linalg.norm(force.sum(1), axis=-1),
        "weight": np.asarray(obj.mass) * 9.81,
    }


def force_line(c: dict, other: dict, name: str, tables: dict) -> str:
    both = c["held"] & other["held"]
    rel = np.abs(other["force_sum"][both] / c["force_sum"][both] - 1.0)
    balance = np.abs(other["net"][both] / other["weight"][both] - 1.0)
    # the same sum at the end of the suite's zero-action episodes, cuboids both back-ends hold
    ref, own = tables["c"], tables[name]
    box = (ref["object_type"] == "box") & held(ref) & held(own)
    episode = own["contact_force_sum"][box].mean() / ref["contact_force_sum"][box].mean() - 1.0
    return (
        f"held_cuboid_force physics={name} grasps_held={int(other['held'].sum())}/{len(both)} "
        f"(c {int(c['held'].sum())}) force_sum_vs_c max={100 * rel.max():.2f}% "
        f"mean={100 * rel.mean():.2f}% net_vs_mg max={100 * balance.max():.2f}% "
        f"suite_cuboids_force_sum_vs_c={100 * episode:+.2f}% (n={int(box.sum())}) "
        f"pass={bool(both.all()) and rel.max() <= 0.05}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=DEFAULT_CASES, help="case file (eval.py's format)")
    parser.add_argument("--backends", nargs="+", default=["c", "warp", "mjx"])
    parser.add_argument("--cuboids", type=int, default=12, help="grasps of the force check")
    parser.add_argument("--out", default=None, help="folder for each back-end's cases.csv")
    args = parser.parse_args()
    if "c" not in args.backends:
        parser.error("--backends must include c (the reference)")
    cases = case_lib.load_cases(args.cases)
    print(f"cases: {os.path.relpath(args.cases)} ({cases.num_cases})", flush=True)
    tables = {}
    for name in args.backends:
        table, seconds = zero_action_table(cases, name)
        tables[name] = table
        print(zero_action_line(name, table, seconds, tables.get("c")), flush=True)
        if args.out:
            os.makedirs(os.path.join(args.out, name), exist_ok=True)
            report.write_cases_csv(table, os.path.join(args.out, name, "cases.csv"))
    if "warp" in args.backends and args.cuboids:
        forces = {name: held_cuboid_forces(name, args.cuboids, 5) for name in ("c", "warp")}
        print(force_line(forces["c"], forces["warp"], "warp", tables), flush=True)


if __name__ == "__main__":
    main()
