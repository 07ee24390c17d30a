"""A training run's per-model episode logs (CSV) and each chunk's per-framework figures.

Every model has RUN/logs/FRAMEWORK/seed_NNN.csv, one row per finished episode (`COLUMNS`): its
env steps so far, return, length, the env metrics at its last step and the SAC losses of the
iteration it ended in. `EpisodeLogs.write` appends a chunk's episodes and returns the figures
that the driver (mjxgrasp.train.study) writes to TensorBoard; `EpisodeLogs.truncate` drops the
rows after a checkpoint, so a resumed run's logs equal an uninterrupted run's. `ScalarBoard`
keeps the TensorBoard figures the same way: a CSV per framework, and an event file written from it.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import socket
import struct
import time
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


# ---------------------------------------------------------------- TensorBoard

SCALAR_COLUMNS = ("env_steps", "tag", "value", "wall_time")
SCALARS_FILE = "scalars.csv"
_EVENTS_PREFIX = "events.out.tfevents."


class ScalarBoard:
    """Per framework, RUN/tensorboard/FRAMEWORK/scalars.csv (the durable record, one row per
    figure and chunk) and one TensorBoard event file written from it.

    tensorboardX's writer queues events in a thread, so a kill -9 lost the figures it had not
    drained, and a resume never wrote them again. Here each chunk's figures are appended to the
    CSV and the event file synchronously; `open` (every start) first cuts the CSV back to the
    checkpoint and then replaces the folder's event files by one rewritten from the CSV, so after
    any kill and resume the event file holds exactly what the CSV holds.
    """

    def __init__(self, out: str, frameworks: Sequence[str]):
        self.out = out
        self.frameworks = list(frameworks)
        self._events: dict[str, Any] = {}

    def folder(self, framework: str) -> str:
        return os.path.join(self.out, "tensorboard", framework)

    def csv_path(self, framework: str) -> str:
        return os.path.join(self.folder(framework), SCALARS_FILE)

    def rows(self, framework: str) -> list[tuple[int, str, float, float]]:
        """The CSV's complete rows as (env_steps, tag, value, wall_time); a torn row is left out."""
        path = self.csv_path(framework)
        if not os.path.isfile(path):
            return []
        out = []
        with open(path, newline="") as handle:
            for row in csv.DictReader(handle):
                try:
                    out.append(
                        (
                            int(row["env_steps"]),
                            row["tag"],
                            float(row["value"]),
                            float(row["wall_time"]),
                        )
                    )
                except (KeyError, TypeError, ValueError):
                    continue  # a row torn by a kill mid-write
        return out

    def open(self, env_steps: int) -> None:
        """Keep the rows up to `env_steps` (the checkpoint's; 0 for a fresh start) and write
        each framework's event file anew from them; later `add`s append to it."""
        self.close()
        for framework in self.frameworks:
            folder = self.folder(framework)
            os.makedirs(folder, exist_ok=True)
            keep = [r for r in self.rows(framework) if r[0] <= env_steps]
            tmp = os.path.join(folder, SCALARS_FILE + ".tmp")
            with open(tmp, "w", newline="") as handle:
                writer = csv.writer(handle)
                writer.writerow(SCALAR_COLUMNS)
                writer.writerows([_scalar_row(*r) for r in keep])
            os.replace(tmp, self.csv_path(framework))
            name = f"{_EVENTS_PREFIX}{int(time.time())}.{socket.gethostname()}"
            tmp = os.path.join(folder, "events.tmp")
            with open(tmp, "wb") as handle:
                handle.write(_record(_header_event()))
                for step, group in itertools.groupby(keep, key=lambda r: r[0]):
                    group = list(group)
                    handle.write(_record(_scalar_event(step, group[0][3], [r[1:3] for r in group])))
            os.replace(tmp, os.path.join(folder, name))
            for other in os.listdir(folder):
                if other.startswith(_EVENTS_PREFIX) and other != name:
                    os.remove(os.path.join(folder, other))
            self._events[framework] = open(os.path.join(folder, name), "ab")

    def add(self, framework: str, env_steps: int, scalars: dict[str, float]) -> None:
        """Append one chunk's finite figures to the framework's CSV, then to its event file."""
        items = [(k, float(v)) for k, v in scalars.items() if math.isfinite(v)]
        if not items:
            return
        wall = time.time()
        with open(self.csv_path(framework), "a", newline="") as handle:
            csv.writer(handle).writerows(_scalar_row(env_steps, k, v, wall) for k, v in items)
        events = self._events[framework]
        events.write(_record(_scalar_event(env_steps, wall, items)))
        events.flush()

    def close(self) -> None:
        for handle in self._events.values():
            handle.close()
        self._events.clear()


def read_event_scalars(path: str) -> list[tuple[int, str, float]]:
    """The (step, tag, value) of every scalar in one event file, in file order."""
    from tensorboardX.proto.event_pb2 import Event

    out = []
    with open(path, "rb") as handle:
        data = handle.read()
    offset = 0
    while offset + 12 <= len(data):
        (length,) = struct.unpack("<Q", data[offset : offset + 8])
        record = data[offset + 12 : offset + 12 + length]
        offset += 12 + length + 4
        event = Event.FromString(record)
        out.extend((int(event.step), v.tag, float(v.simple_value)) for v in event.summary.value)
    return out


def _scalar_row(env_steps, tag, value, wall_time):
    return [int(env_steps), tag, repr(float(value)), f"{float(wall_time):.3f}"]


def _header_event():
    from tensorboardX.proto.event_pb2 import Event

    return Event(wall_time=time.time(), file_version="brain.Event:2")


def _scalar_event(step, wall_time, items):
    from tensorboardX.proto.event_pb2 import Event
    from tensorboardX.proto.summary_pb2 import Summary

    values = [Summary.Value(tag=tag, simple_value=value) for tag, value in items]
    return Event(wall_time=wall_time, step=int(step), summary=Summary(value=values))


def _record(event) -> bytes:
    """One TFRecord: length, its masked CRC-32C, the serialised event, its masked CRC-32C."""
    from tensorboardX.record_writer import masked_crc32c

    data = event.SerializeToString()
    header = struct.pack("<Q", len(data))
    return (
        header
        + struct.pack("<I", masked_crc32c(header))
        + data
        + struct.pack("<I", masked_crc32c(data))
    )
