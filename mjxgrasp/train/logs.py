"""A training run's per-model episode logs (CSV) and each chunk's per-framework figures.

Every model has RUN/logs/FRAMEWORK/seed_NNN.csv, one row per finished episode (`COLUMNS`): its
env steps so far, return, length, the env metrics at its last step and the SAC losses of the
iteration it ended in. `EpisodeLogs.write` appends a chunk's episodes and returns the figures
that the driver (mjxgrasp.train.study) writes to TensorBoard; `EpisodeLogs.truncate` drops the
rows after a checkpoint, so a resumed run's logs equal an uninterrupted run's.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from typing import Any

import jax
import numpy as np

from mjxgrasp.env.grasp_env import METRIC_NAMES
from mjxgrasp.train.loop import episode_table

# env metrics copied into the per-episode logs (their values at the episode's last step)
LOGGED_METRICS = tuple(name for name in METRIC_NAMES if not name.startswith("reward_"))
COLUMNS = (
    "framework",
    "seed",
    "env_steps",
    "env",
    "episode_return",
    "episode_length",
    *LOGGED_METRICS,
    "critic_loss",
    "actor_loss",
)


class EpisodeLogs:
    """The CSV logs of a run's models: `models` is (framework, seeds) per vmapped group, in the
    order of the chunk logs that `write` is given."""

    def __init__(
        self,
        out: str,
        models: Sequence[tuple[str, Sequence[int]]],
        steps_per_iter: int,
        envs_per_model: int,
    ):
        self.out = out
        self.models = [(framework, [int(s) for s in seeds]) for framework, seeds in models]
        self.steps_per_iter = steps_per_iter
        self.envs_per_model = envs_per_model

    def path(self, framework: str, seed: int) -> str:
        return os.path.join(self.out, "logs", framework, f"seed_{seed:03d}.csv")

    def truncate(self, env_steps: int) -> None:
        """Drop log rows written after `env_steps` (after the checkpoint: they will be produced
        again), and a row torn by a kill mid-write."""
        for framework, seeds in self.models:
            for seed in seeds:
                path = self.path(framework, seed)
                if not os.path.isfile(path):
                    continue
                with open(path, newline="") as handle:
                    rows = list(csv.DictReader(handle))
                    fields = rows[0].keys() if rows else None
                if fields is None:
                    continue
                keep = [r for r in rows if _env_steps_of(r) <= env_steps]
                with open(path, "w", newline="") as handle:
                    writer = csv.DictWriter(handle, fieldnames=list(fields))
                    writer.writeheader()
                    writer.writerows(keep)

    def write(self, logs: tuple, first_iter: int) -> dict[str, Any]:
        """Append each model's finished episodes of a chunk that starts at iteration
        `first_iter` to its CSV; returns the chunk's episode and success counts and each
        framework's TensorBoard figures (`framework_scalars`)."""
        summary = {"episodes": 0, "successes": 0, "framework_scalars": {}}
        envs = self.envs_per_model
        for (framework, seeds), group_logs in zip(self.models, logs, strict=True):
            step_logs = jax.tree_util.tree_map(np.asarray, group_logs["step"])
            update_logs = jax.tree_util.tree_map(np.asarray, group_logs["update"])
            successes = episodes = 0
            returns = []
            for m, seed in enumerate(seeds):
                one = jax.tree_util.tree_map(lambda x, m=m: x[m], step_logs)
                table = episode_table(one)
                path = self.path(framework, seed)
                os.makedirs(os.path.dirname(path), exist_ok=True)
                fresh = not os.path.isfile(path)
                critic = update_logs["critic_loss"][m]
                actor = update_logs["actor_loss"][m]
                with open(path, "a", newline="") as handle:
                    writer = csv.writer(handle)
                    if fresh:
                        writer.writerow(COLUMNS)
                    for i in range(len(table["step"])):
                        row_step = int(table["step"][i])
                        env_steps = (first_iter * self.steps_per_iter + row_step + 1) * envs
                        local = row_step // self.steps_per_iter  # iteration within the chunk
                        writer.writerow(
                            [
                                framework,
                                seed,
                                env_steps,
                                int(table["env"][i]),
                                f"{float(table['episode_return'][i]):.6g}",
                                int(table["episode_length"][i]),
                                *[f"{float(table[k][i]):.6g}" for k in LOGGED_METRICS],
                                f"{float(critic[local]):.6g}",
                                f"{float(actor[local]):.6g}",
                            ]
                        )
                held = table["sustained_holding"] > 0
                successes += int(held.sum())
                episodes += len(held)
                returns.extend(table["episode_return"].tolist())
            summary["episodes"] += episodes
            summary["successes"] += successes
            summary["framework_scalars"][framework] = framework_scalars(
                step_logs, update_logs, successes, episodes, returns
            )
        return summary


def framework_scalars(
    step_logs: dict, update_logs: dict, successes: int, episodes: int, returns: list[float]
) -> dict[str, float]:
    """One chunk's TensorBoard figures of a framework, means over its seeds: success and return
    of the episodes that ended, every reward term per env step, and the SAC losses and entropy
    coefficient of the iterations that updated."""
    scalars = {}
    if episodes:
        scalars["episodes/success"] = successes / episodes
        scalars["episodes/return"] = float(np.mean(returns))
    for name, values in step_logs["metrics"].items():
        if name.startswith("reward_"):
            scalars[f"reward/{name.removeprefix('reward_')}"] = float(np.mean(values))
    updated = np.asarray(update_logs["updated"], bool)
    if updated.any():
        for name, label in (
            ("critic_loss", "sac/critic_loss"),
            ("actor_loss", "sac/actor_loss"),
            ("ent_coef", "sac/entropy_coefficient"),
        ):
            scalars[label] = float(np.mean(np.asarray(update_logs[name])[updated]))
    return scalars


def _env_steps_of(row: dict) -> float:
    try:
        return int(row["env_steps"])
    except (KeyError, TypeError, ValueError):
        return math.inf  # a row torn by a kill mid-write
