"""Open-loop sphere grasps under physics and episode variants (issue 7's sphere investigation).

Every variant runs the zero action (close until contact, scripted lift, hold; no wrist motion,
no finger action), or a fixed `--action` for the first `--action-steps` steps, on the sphere cases of a case file and prints one line: the share of spheres
held, lifted, and knocked over in the reset, beside the zero-error cases alone (with
--all-types also the cuboids and cylinders held). A variant is a
name and `field=value` overrides of `SceneConfig` (scene.*) or `EnvConfig` (env.*). Usage:

    .venv/bin/python studies/physics-checks/sphere_physics.py [--cases FILE] [--variant NAME:k=v,k=v ...]

Without --variant the built-in list below runs (docs/RESULTS.md, "Spheres and the no-slip solver";
the output of `--all-types` on the project's suite and on the thesis's cases is in
studies/physics-checks/sphere-physics).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.constants import SPHERE
from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import ACTION_SIZE
from mjxgrasp.evaluate import runner
from mjxgrasp.scene.mjcf import SceneConfig

NO_SLIP_OFF = "scene.noslip_iterations=0"  # the physics before the no-slip fix
DEFAULT_VARIANTS = (
    f"no_slip_off:{NO_SLIP_OFF}",
    f"no_slip_off+condim_6:{NO_SLIP_OFF},scene.condim=6",
    f"no_slip_off+pyramidal_cone:{NO_SLIP_OFF},scene.cone=pyramidal",
    f"no_slip_off+timestep_5ms:{NO_SLIP_OFF},scene.timestep=0.005",
    f"no_slip_off+friction_1.5:{NO_SLIP_OFF},scene.friction=1.5",
    f"no_slip_off+mount_friction_1:{NO_SLIP_OFF},scene.ground_friction=1.0",
    f"no_slip_off+squeeze_0.5:{NO_SLIP_OFF},env.contact_squeeze=0.5",
    f"no_slip_off+squeeze_1.0:{NO_SLIP_OFF},env.contact_squeeze=1.0",
    f"no_slip_off+finger_kp_30:{NO_SLIP_OFF},scene.finger_kp=30.0",
    f"no_slip_off+flexure_kp_30:{NO_SLIP_OFF},scene.flexure_kp=30.0",
    f"no_slip_off+solimp_0.97_0.995:{NO_SLIP_OFF},scene.contact_solimp=0.97/0.995/0.001",
    "no_slip_1:scene.noslip_iterations=1",
    "no_slip_3 (the default):",
    "no_slip_10:scene.noslip_iterations=10",
    "no_slip_3+solimp_0.97_0.995:scene.contact_solimp=0.97/0.995/0.001",
)


def parse_variant(text: str) -> tuple[str, dict, dict]:
    """'name:scene.k=v,env.k=v' -> (name, scene overrides, env overrides), values typed by field
    (a tuple as a/b/c)."""
    name, _, body = text.partition(":")
    scene, env = {}, {}
    fields = {
        "scene": {f.name: f for f in dataclasses.fields(SceneConfig)},
        "env": {f.name: f for f in dataclasses.fields(EnvConfig)},
    }
    for item in filter(None, body.split(",")):
        key, _, value = item.partition("=")
        group, _, field = key.partition(".")
        if group not in fields or field not in fields[group]:
            raise SystemExit(
                f"unknown override {key!r}: use scene.<SceneConfig field> or env.<...>"
            )
        default = getattr(SceneConfig() if group == "scene" else EnvConfig(), field)
        if isinstance(default, bool):
            typed = value == "true"
        elif isinstance(default, tuple):  # a/b/c
            typed = tuple(float(v) for v in value.split("/"))
        else:
            typed = type(default)(value)
        (scene if group == "scene" else env)[field] = typed
    return name, scene, env


def open_loop_policy(action: np.ndarray | None, action_steps: int) -> runner.StatePolicy:
    """`action` (9; None: zero) in every env for the first `action_steps` policy steps, then zero."""
    scripted = jnp.zeros(ACTION_SIZE) if action is None else jnp.asarray(action)

    def act(params, state, key):
        early = (state.info["step"] < action_steps)[:, None]
        return jnp.where(early, scripted, 0.0)

    return runner.StatePolicy(act)


def run_variant(
    cases: case_lib.GraspCase,
    scene: dict,
    env_overrides: dict,
    action: np.ndarray | None = None,
    action_steps: int = 0,
) -> dict[str, float]:
    """Open-loop episodes on `cases` (spheres) from eval.py's start states: `action` for the
    first `action_steps` policy steps, zero after; shares held / lifted / reset-unstable."""
    config = EnvConfig(scene=SceneConfig(**scene), **env_overrides)
    group = runner.ModelGroup("open-loop", np.arange(1), config)
    columns = ("sustained_holding", "sustained_lifting", "reset_unstable")
    policy = open_loop_policy(action, action_steps)
    (evaluate,) = runner.make_evaluator([group], cases, policy, "c", columns=columns)
    outcome = {c: np.asarray(v)[0] > 0 for c, v in evaluate(runner.eval_key()).items()}
    sphere = cases.object_type == SPHERE
    zero = sphere & (cases.trans_l2_error < 1e-9)
    held = outcome["sustained_holding"]
    result = {
        "held": held[sphere].mean(),
        "lifted": outcome["sustained_lifting"][sphere].mean(),
        "reset_unstable": outcome["reset_unstable"][sphere].mean(),
        "held_zero_error": held[zero].mean() if zero.any() else float("nan"),
    }
    for t, name in enumerate(case_lib.OBJECT_TYPES):
        if t != SPHERE and (cases.object_type == t).any():
            result[f"held_{name}"] = held[cases.object_type == t].mean()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=str(default_suite_path()))
    parser.add_argument("--variant", action="append", help="name:scene.k=v,env.k=v (repeatable)")
    parser.add_argument(
        "--action", help="9 comma-separated values in [-1, 1] for the first --action-steps steps"
    )
    parser.add_argument("--action-steps", type=int, default=0)
    parser.add_argument(
        "--all-types", action="store_true", help="also run the cuboids and cylinders"
    )
    args = parser.parse_args()
    action = None if args.action is None else np.array([float(v) for v in args.action.split(",")])
    if action is not None and (action.shape != (9,) or np.abs(action).max() > 1):
        raise SystemExit(f"--action needs 9 values in [-1, 1], got {args.action!r}")
    all_cases = case_lib.load_cases(args.cases)
    keep = np.ones(all_cases.num_cases, bool) if args.all_types else all_cases.object_type == SPHERE
    spheres = jax.tree.map(lambda a: a[keep] if np.ndim(a) else a, all_cases)
    what = (
        "zero action" if action is None else f"action {args.action} for {args.action_steps} steps"
    )
    print(f"{spheres.num_cases} cases from {args.cases}, {what}", flush=True)
    for text in args.variant or DEFAULT_VARIANTS:
        name, scene, env = parse_variant(text)
        start = time.time()
        r = run_variant(spheres, scene, env, action, args.action_steps)
        print(
            f"variant={name} held={100 * r['held']:.1f}% lifted={100 * r['lifted']:.1f}% "
            f"held_zero_error={100 * r['held_zero_error']:.0f}% "
            f"reset_unstable={100 * r['reset_unstable']:.1f}% "
            + "".join(
                f"{k}={100 * v:.1f}% "
                for k, v in r.items()
                if k.startswith("held_") and k != "held_zero_error"
            )
            + f"({time.time() - start:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
