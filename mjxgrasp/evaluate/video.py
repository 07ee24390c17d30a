"""Videos of chosen test episodes (best and worst per framework, among the episodes the policy
played: a reset failure ends before the policy acts), as the thesis's video did.

An episode is re-run alone (one env holding its case) with the same reset and policy keys as the
evaluation, recording the physics state after every policy step; frames are rendered offscreen
(mjxgrasp.render) and written as a GIF at real time (one frame per 1/3 s step, the reset's end
first). The re-run's outcome is checked against the table's row: a one-env batch rounds the
actor's matmuls differently, and a marginal grasp can end the other way; such a GIF's name says
`-rerun-differs` (the table stays the authority).
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.env import cases as case_lib
from mjxgrasp.evaluate.runner import (
    ModelGroup,
    Policy,
    case_env,
    model_key,
    rollout,
    split_eval_key,
    start_states,
)


def played(table: dict[str, np.ndarray]) -> np.ndarray:
    """Rows whose episode the policy played: the reset was stable and the episode went past its
    first step (a reset failure ends there, before the policy acts)."""
    n = len(table["framework"])
    stable = np.asarray(table.get("reset_unstable", np.zeros(n))) == 0
    return stable & (np.asarray(table.get("episode_length", np.full(n, 2.0))) > 1)


def choose_episodes(table: dict[str, np.ndarray], per_framework: int) -> list[dict[str, Any]]:
    """Up to `per_framework` episodes per framework, among those the policy played (`played`):
    best (held, highest return) and worst (dropped, lowest return) alternately; labels such as
    `best1-of-played` say so."""
    chosen = []
    acted = played(table)
    for name in dict.fromkeys(table["framework"].tolist()):
        rows = np.flatnonzero((table["framework"] == name) & acted)
        held = table["sustained_holding"][rows]
        ret = table["episode_return"][rows]
        best = rows[np.lexsort((-ret, -held))]
        worst = rows[np.lexsort((ret, held))]
        picked: list[tuple[int, str]] = []
        for rank in range(len(rows)):
            for order, label in ((best, "best"), (worst, "worst")):
                if len(picked) < per_framework and order[rank] not in {i for i, _ in picked}:
                    picked.append((int(order[rank]), f"{label}{rank + 1}-of-played"))
            if len(picked) >= per_framework:
                break
        for row, label in picked:
            chosen.append(
                {
                    "framework": name,
                    "seed": int(table["seed"][row]),
                    "case_index": int(table["case_index"][row]),
                    "held": bool(table["sustained_holding"][row] > 0),
                    "episode_return": float(table["episode_return"][row]),
                    "label": label,
                }
            )
    return chosen


def episode_qpos(
    group: ModelGroup,
    cases: case_lib.GraspCase,
    case_index: int,
    seed: int,
    policy: Policy,
    physics: str,
    key: jax.Array,
) -> tuple[np.ndarray, Any, bool]:
    """qpos after the reset and after every policy step (T + 1, nq) of one model on one case,
    the object it simulated (ObjectParams) and whether it held the object."""
    one = cases.take(np.array([case_index]))
    env = case_env(group.env_config, one, physics)
    position = int(np.flatnonzero(np.asarray(group.seeds) == seed)[0])
    actor = None
    if group.actors is not None:
        actor = jax.tree_util.tree_map(lambda x: x[position], group.actors)
    batch = case_lib.to_jax(one)

    @jax.jit
    def run(key, actor):
        start = start_states(env, batch, key)
        _, key_policy = split_eval_key(key)
        final, _, states = rollout(
            env, policy, actor, model_key(key_policy, jnp.uint32(seed)), start, trajectory=True
        )
        return start.data, final.info["sustained_holding"], states

    start, held, states = run(key, actor)
    qpos = np.concatenate([env.physics.host_qpos(start), env.physics.host_qpos(states)[:, 0]])
    obj = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], start.obj)
    return qpos, obj, bool(np.asarray(held)[0])


def render_episodes(
    groups: list[ModelGroup],
    cases: case_lib.GraspCase,
    table: dict[str, np.ndarray],
    per_framework: int,
    out_dir: str,
    policy: Policy,
    physics: str,
    key: jax.Array,
) -> list[str]:
    """GIFs of `per_framework` chosen episodes per framework in out_dir/videos; their paths."""
    from mjxgrasp.render import render_frames, save_gif

    by_name = {g.framework: g for g in groups}
    folder = os.path.join(out_dir, "videos")
    os.makedirs(folder, exist_ok=True)
    paths = []
    for episode in choose_episodes(table, per_framework):
        group = by_name[episode["framework"]]
        i = episode["case_index"]
        qpos, obj, held = episode_qpos(group, cases, i, episode["seed"], policy, physics, key)
        if held != episode["held"]:
            # a one-env batch rounds the actor's matmuls differently from the evaluation's batch;
            # a marginal grasp can then end the other way: say so in the name, never hide it
            warnings.warn(
                f"re-running {episode['framework']} seed {episode['seed']} on case {i} alone gave "
                f"held={held}, the evaluation held={episode['held']} (float rounding of another "
                "batch shape); the GIF shows the re-run",
                stacklevel=2,
            )
        frames = render_frames(obj, qpos)
        outcome = ("held" if held else "dropped") + (
            "" if held == episode["held"] else "-rerun-differs"
        )
        name = (
            f"{episode['framework']}_seed{episode['seed']:03d}_case{i:03d}_"
            f"{episode['label']}_{outcome}.gif"
        )
        path = os.path.join(folder, name)
        save_gif(frames, path, fps=3)
        paths.append(path)
    return paths
