"""Where the force of a held grasp comes from: per link, finger servos at their limit, the wrist.

Re-runs exported actors on a case file exactly as eval.py does (its start states and keys: the
same episodes) and, at the end of every held trial, splits the summed contact force into the
palm, the proximal and the distal links, counts the fingers whose servo is at its effort limit
(finger_kp x (target - angle) >= finger_effort: a command past the contact angle by more than
effort / kp saturates it), and measures how far the wrist's command is from where the wrist is
(the wrist servo pushes with wrist_kp_lin per metre of that offset). The zero action runs beside
them from the same start states. Printed per framework and object type: medians over held
trials. With `--check EVAL_FOLDER` the held trials are checked against that evaluation's cases
table first (the same episodes). Usage:

    .venv/bin/python -m mjxgrasp.analysis.held_grip studies/thesis-reset/study/actors \\
        --cases ../shared/reference/paper_test_cases.csv --seeds 0-3 \\
        [--frameworks all] [--check studies/thesis-reset/eval-paper]
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.evaluate import export, report, runner
from mjxgrasp.evaluate.cli import parse_seed_list, select_model_seeds
from mjxgrasp.train.frameworks import parse_frameworks

FIGURES = ("palm", "proximal", "distal", "total", "saturated", "wrist_offset_mm")
MODELS_PER_PASS = 4


def grip_figures(final, config: EnvConfig) -> dict[str, jax.Array]:
    """Per env of a final state: held, the contact force per link group (N), the fingers at
    their effort limit, and the wrist command's distance from the wrist (mm)."""
    readout = final.data.readout
    force = jnp.linalg.norm(readout.force_world, axis=-1)  # (B, 7): palm, proximal, distal
    scene = config.scene
    torque = scene.finger_kp * (final.data.ctrl[:, 6:9] - readout.joint_pos[:, 0:3])
    return {
        "held": final.info["sustained_holding"].astype(jnp.float32),
        "palm": force[:, 0],
        "proximal": force[:, 1:4].sum(-1),
        "distal": force[:, 4:7].sum(-1),
        "total": force.sum(-1),
        "saturated": (torque >= 0.999 * scene.finger_effort).sum(-1).astype(jnp.float32),
        "wrist_offset_mm": 1e3
        * jnp.linalg.norm(final.data.ctrl[:, :3] - readout.wrist_pose[:, :3], axis=-1),
    }


def run_models(config: EnvConfig, cases, policy, actors, seeds) -> dict[str, np.ndarray]:
    """grip_figures of each model (leaves (models, cases)), from eval.py's start states with
    each model's eval.py key; `actors` has a leading model axis (None for the zero action)."""
    env = runner.case_env(config, cases, config.physics)
    batch = case_lib.to_jax(cases)

    @jax.jit
    def run(actors, seeds):
        # the start states once, shared by every model (as eval.py's evaluator does)
        start = runner.start_states(env, batch, runner.eval_key())
        _, key_policy = runner.split_eval_key(runner.eval_key())

        def one(args):
            actor, seed = args
            final, _ = runner.rollout(env, policy, actor, runner.model_key(key_policy, seed), start)
            return grip_figures(final, config)

        # vmapped chunks of MODELS_PER_PASS models, one after another (bounded memory)
        return jax.lax.map(one, (actors, seeds), batch_size=MODELS_PER_PASS)

    seeds = jnp.asarray(np.asarray(seeds, np.uint32))
    if actors is None:
        actors = jnp.zeros((len(seeds),))
    return jax.device_get(run(actors, seeds))


def check_held(figures, table, framework: str, seeds) -> None:
    """ValueError unless the held trials are those of the evaluation's table."""
    mine = table["framework"] == framework
    for row, seed in enumerate(seeds):
        rows = mine & (table["seed"] == seed)
        if not rows.any():
            raise ValueError(f"the evaluation has no trials of {framework} seed {seed}")
        want = np.zeros(figures["held"].shape[1])
        want[table["case_index"][rows].astype(int)] = table["sustained_holding"][rows]
        if not np.array_equal(want, figures["held"][row]):
            raise ValueError(
                f"{framework} seed {seed}: held trials differ from the evaluation's "
                f"({int(np.sum(want != figures['held'][row]))} cases): not the same episodes"
            )


def grip_lines(name: str, figures: dict[str, np.ndarray], types: np.ndarray) -> list[str]:
    """One line per object type: held trials and the medians of FIGURES over them."""
    lines = []
    held = figures["held"] > 0.5
    for t, kind in enumerate(OBJECT_TYPES):
        sel = held & (types == t)[None, :]
        if not sel.any():
            lines.append(f"{name} {kind}: no held trials")
            continue
        med = {k: float(np.median(figures[k][sel])) for k in FIGURES}
        lines.append(
            f"{name} {kind}: {int(sel.sum())} held trials; median force palm {med['palm']:.1f} / "
            f"proximal {med['proximal']:.1f} / distal {med['distal']:.1f} / total "
            f"{med['total']:.1f} N; fingers at their effort limit {med['saturated']:.0f} "
            f"({100 * np.mean(figures['saturated'][sel] >= 2):.0f} % of trials 2 or 3); wrist "
            f"command {med['wrist_offset_mm']:.1f} mm from the wrist"
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m mjxgrasp.analysis.held_grip", description=__doc__.splitlines()[0]
    )
    parser.add_argument("actors", help="the exported models (eval.py --export, --actors)")
    parser.add_argument("--cases", required=True, help="a cases CSV (eval.py --cases)")
    parser.add_argument("--frameworks", default="all", help="names, or all")
    parser.add_argument("--seeds", default="0-3", help="model seeds, 'A-B' or 'A,B,...'")
    parser.add_argument("--check", help="eval.py folder of the same cases: check the held trials")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seed_list(args.seeds)
        actors = export.load_exported_actors(args.actors)
        names = list(actors) if args.frameworks == "all" else parse_frameworks(args.frameworks)
        missing = [f for f in names if f not in actors]
        if missing:
            raise ValueError(f"frameworks {missing} are not exported there; it has {list(actors)}")
        actors = select_model_seeds({f: actors[f] for f in names}, seeds)
        cases = case_lib.load_cases(args.cases)
        table = report.read_cases_csv(report.cases_file(args.check)) if args.check else None
    except (FileNotFoundError, ValueError) as error:
        parser.error(str(error))
    study = export.exported_study_config(args.actors)
    types = np.asarray(cases.object_type, np.int32)
    print(f"# {args.actors} on {args.cases}, seeds {args.seeds}: medians over held trials")
    zero = run_models(study.env_config(names[0]), cases, runner.zero_policy, None, [0])
    for line in grip_lines("zero action", zero, types):
        print(line, flush=True)
    for framework in names:
        held_seeds, params = actors[framework]
        figures = run_models(
            study.env_config(framework), cases, runner.trained_policy, params, held_seeds
        )
        if table is not None:
            try:
                check_held(figures, table, framework, held_seeds)
            except ValueError as error:
                parser.error(str(error))
        for line in grip_lines(framework, figures, types):
            print(line, flush=True)


if __name__ == "__main__":
    main()
