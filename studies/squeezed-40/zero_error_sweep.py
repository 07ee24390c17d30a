"""The zero action at zero wrist error, over objects spanning the training ranges (issue 19).

Draws `--objects` objects per type uniformly from the training ranges (`SamplingRanges`, the
config's `[env.ranges]`) with a numpy seed, all at zero wrist error, and runs eval.py's scripted
baseline (the zero action: close until contact, scripted lift and hold) on them. Prints the
success per type, then per equal-width bin of height, size (the cuboid's x and y sides, the
cylinder's and sphere's diameter) and mass, and the objects that dropped. Usage:

    .venv/bin/python studies/squeezed-40/zero_error_sweep.py [--objects 300] [--seed 20261219] [--bins 3]
        [--types box cylinder]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from mjxgrasp.constants import BOX, CYLINDER, OBJECT_TYPES, SPHERE
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.evaluate import runner


def draw_objects(
    rng: np.random.Generator, kinds: list[int], n: int, ranges: case_lib.SamplingRanges
) -> case_lib.GraspCase:
    """`n` objects of each type in `kinds`, uniform in `ranges`, at zero wrist error."""
    types = np.repeat(np.asarray(kinds, np.int32), n)
    count = len(types)
    height = rng.uniform(*ranges.height, count)
    sides = rng.uniform(*ranges.box_side, (count, 2))
    radius = rng.uniform(*ranges.cylinder_radius, count)
    sphere = rng.uniform(*ranges.sphere_radius, count)
    zero = np.zeros(count)
    dims = np.where(
        (types == BOX)[:, None],
        np.stack([sides[:, 0], sides[:, 1], height], -1),
        np.where(
            (types == CYLINDER)[:, None],
            np.stack([radius, height, zero], -1),
            np.stack([sphere, zero, zero], -1),
        ),
    )
    return case_lib.GraspCase(
        object_type=types,
        dims=dims,
        mass=rng.uniform(*ranges.mass, count),
        inertia_scale=np.full(count, ranges.inertia_scale),
        wrist_error=np.zeros((count, 6)),
        trans_l2_error=zero,
        rot_l2_error=zero,
    )


def env_overrides(pairs: list[str]) -> EnvConfig:
    """EnvConfig with the numeric fields named in `pairs` ("key=value") replaced."""
    base = EnvConfig()
    changes = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        current = getattr(base, key, None)
        if not isinstance(current, (int, float)) or isinstance(current, bool) or not value:
            numeric = [
                f.name
                for f in dataclasses.fields(base)
                if type(getattr(base, f.name)) in (int, float)
            ]
            raise SystemExit(f"--env {pair!r}: not a numeric EnvConfig field; valid: {numeric}")
        changes[key] = type(current)(value)
    return dataclasses.replace(base, **changes)


def binned(name: str, values: np.ndarray, held: np.ndarray, bins: int) -> str:
    edges = np.linspace(values.min(), values.max(), bins + 1)
    index = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
    parts = []
    for b in range(bins):
        rows = index == b
        rate = 100 * held[rows].mean() if rows.any() else float("nan")
        parts.append(f"{edges[b]:.3f}-{edges[b + 1]:.3f}: {rate:.1f}% of {rows.sum()}")
    return f"  {name:<7} " + " | ".join(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=300, help="objects per type")
    parser.add_argument("--seed", type=int, default=20261219)
    parser.add_argument("--bins", type=int, default=3)
    parser.add_argument("--types", nargs="+", default=["box", "cylinder"], choices=OBJECT_TYPES)
    parser.add_argument(
        "--env",
        nargs="*",
        default=[],
        metavar="KEY=VALUE",
        help="EnvConfig numbers to override, e.g. contact_squeeze=0.4",
    )
    args = parser.parse_args()
    config = env_overrides(args.env)
    kinds = [OBJECT_TYPES.index(t) for t in args.types]
    cases = draw_objects(np.random.default_rng(args.seed), kinds, args.objects, config.ranges)
    started = time.time()
    columns = ("sustained_holding", "reset_unstable", "failed")
    outcome = runner.zero_action_outcomes(config, cases, columns)
    held = outcome["sustained_holding"] > 0.5
    print(
        f"# zero action, zero wrist error, {args.objects} objects per type, seed {args.seed} "
        f"({time.time() - started:.0f} s)" + (f", env {' '.join(args.env)}" if args.env else "")
    )
    types, dims, mass = cases.object_type, np.asarray(cases.dims), np.asarray(cases.mass)
    height = case_lib.object_height(types, dims)
    for t in kinds:
        rows = types == t
        print(
            f"{OBJECT_TYPES[t]}: held {held[rows].sum()} of {rows.sum()} "
            f"({100 * held[rows].mean():.1f} %), knocked over at reset "
            f"{int(outcome['reset_unstable'][rows].sum())}, blown up {int(outcome['failed'][rows].sum())}"
        )
        if t != SPHERE:
            print(binned("height", height[rows], held[rows], args.bins))
        if t == BOX:
            print(binned("x side", dims[rows, 0], held[rows], args.bins))
            print(binned("y side", dims[rows, 1], held[rows], args.bins))
        else:
            print(binned("diam.", 2.0 * dims[rows, 0], held[rows], args.bins))
        print(binned("mass", mass[rows], held[rows], args.bins))
        for i in np.flatnonzero(rows & ~held):
            print(
                f"    dropped: dims {np.round(dims[i], 4).tolist()} mass {mass[i]:.3f} kg"
                + (" (knocked over at reset)" if outcome["reset_unstable"][i] > 0 else "")
            )


if __name__ == "__main__":
    main()
