"""The study driver behind train.py: every framework x every seed in one process, resumable.

Each framework is one vmapped group (its own observation size and reward): the models of a group
are seeds of one pure `train(key)` (mjxgrasp.train.loop.make_train) vmapped over keys, and one
jitted function advances every group by `chunk_iters` iterations. Between chunks the driver writes
per-model episode logs (CSV), per-framework TensorBoard scalars and, every `checkpoint_every`
chunks (and on Ctrl-C), an atomic checkpoint of the whole training state, so `--resume` continues
to the same result as an uninterrupted run.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import math
import os
import signal
import threading
import time
import tomllib
import types
import typing
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.agent.sac import SACConfig
from mjxgrasp.env.cases import SamplingRanges
from mjxgrasp.env.frameworks import ObservationBounds, RewardConfig
from mjxgrasp.env.grasp_env import METRIC_NAMES, METRICS_ADDED_LATER, EnvConfig, GraspRefineEnv
from mjxgrasp.physics.mujoco_log import mujoco_log_to
from mjxgrasp.scene.mjcf import SceneConfig
from mjxgrasp.train.checkpoint import CheckpointError, load_checkpoint, load_meta, save_checkpoint
from mjxgrasp.train.frameworks import FRAMEWORKS, parse_frameworks
from mjxgrasp.train.loop import TrainConfig, episode_table, make_train

CHECKPOINT = "checkpoint.npz"
TRAIN_KEYS = ("learning_starts", "train_freq", "reset_pool", "buffer_size")
# env metrics copied into the per-episode logs (their values at the episode's last step)
LOGGED_METRICS = tuple(name for name in METRIC_NAMES if not name.startswith("reward_"))


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """Everything a training run depends on; frozen (no shared mutable defaults)."""

    frameworks: tuple[str, ...] = tuple(FRAMEWORKS)
    seeds: int = 40
    first_seed: int = 0
    steps: int = 25_000
    # a model's envs hold the object types in equal thirds (env slot types are static in both
    # physics back-ends), so every model trains on cuboids, cylinders and spheres alike, as the
    # thesis's uniform draw of the type per episode; hence 3 envs and 33 steps per iteration
    envs_per_model: int = 3
    physics: str = "auto"
    chunk_iters: int = 10
    checkpoint_every: int = 5
    env: EnvConfig = EnvConfig()
    # update-to-data ratio 1 as the thesis (32 updates per 32 steps), on 33 = 3 envs x 11 steps
    sac: SACConfig = SACConfig(gradient_steps=33)
    learning_starts: int = 100
    train_freq: int = 33
    reset_pool: int | None = 1
    buffer_size: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "frameworks", parse_frameworks(self.frameworks))
        # (name, smallest value, may be left out)
        for name, low, optional in (
            ("seeds", 1, False),
            ("steps", 1, False),
            ("envs_per_model", 1, False),
            ("chunk_iters", 1, False),
            ("checkpoint_every", 1, False),
            ("train_freq", 1, False),
            ("learning_starts", 0, False),
            ("first_seed", 0, False),
            ("buffer_size", 1, True),
            ("reset_pool", 1, True),
        ):
            value = getattr(self, name)
            if optional and value is None:
                continue
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                left_out = " or left out" if optional else ""
                raise ValueError(f"{name} must be an integer >= {low}{left_out}, got {value!r}")
        if self.envs_per_model % 3:
            raise ValueError(
                f"envs_per_model must be a multiple of 3, got {self.envs_per_model}: a model's "
                "envs hold cuboids, cylinders and spheres in equal thirds (slot types are static), "
                "so fewer would train a model on one or two object types only"
            )
        if self.train_freq % self.envs_per_model:
            raise ValueError(
                f"train_freq ({self.train_freq}) must be a multiple of envs_per_model "
                f"({self.envs_per_model})"
            )

    def train_config(self) -> TrainConfig:
        return TrainConfig(
            total_steps=self.steps,
            num_envs=self.envs_per_model,
            train_freq=self.train_freq,
            learning_starts=self.learning_starts,
            buffer_size=self.buffer_size,
            reset_pool=self.reset_pool,
            sac=self.sac,
        )

    def env_config(self, framework: str) -> EnvConfig:
        reward, contact = FRAMEWORKS[framework]
        return dataclasses.replace(
            self.env,
            num_envs=self.envs_per_model,
            physics=self.physics,
            reward_framework=reward,
            contact_framework=contact,
        )

    def to_dict(self) -> dict[str, Any]:
        return _to_plain(dataclasses.asdict(self))

    def fingerprinted(self) -> dict[str, Any]:
        """The settings that change results (not the chunking of the run), as hashed by
        `fingerprint`. A setting added after runs were made (FIELDS_ADDED_LATER) is left out
        while it has the behaviour from before it existed, so those runs keep their
        fingerprint."""
        plain = self.to_dict()
        for name in ("chunk_iters", "checkpoint_every"):
            plain.pop(name)
        for path, before in FIELDS_ADDED_LATER.items():
            holder = _parent(plain, path)
            if holder[path[-1]] == _to_plain(before):
                holder.pop(path[-1])
        return plain

    def fingerprint(self) -> str:
        """Hash of `fingerprinted()`."""
        plain = self.fingerprinted()
        return hashlib.sha256(json.dumps(plain, sort_keys=True).encode()).hexdigest()[:16]


# settings added after runs had been made -> their value before they existed
FIELDS_ADDED_LATER: dict[tuple[str, ...], Any] = {
    ("env", "scene", "contact_solimp"): (0.9, 0.95, 0.001),
    ("env", "scene", "noslip_iterations"): 0,
    ("env", "rewards", "holding_weight"): 0.0,
}


def _metric_added_later(leaf_name: str) -> bool:
    """A checkpoint leaf of an env metric the code logs since after runs were made: the last
    step's value of a logged quantity, recomputed at every step, so a resumed run starts it at
    zero (the fresh state's)."""
    return any(
        leaf_name.endswith((f".metrics[{name!r}]", f"['metrics'][{name!r}]"))
        for name in METRICS_ADDED_LATER
    )


def _parent(plain: dict[str, Any], path: tuple[str, ...]) -> dict[str, Any]:
    """The dict holding `path`'s last key in a nested plain config (made where missing)."""
    for name in path[:-1]:
        plain = plain.setdefault(name, {})
    return plain


def without_added_fields(plain: dict[str, Any]) -> dict[str, Any]:
    """A copy of a plain config as written before FIELDS_ADDED_LATER existed."""
    plain = json.loads(json.dumps(plain))
    for path in FIELDS_ADDED_LATER:
        _parent(plain, path).pop(path[-1], None)
    return plain


def _to_plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_to_plain(v) for v in value]
    return value


PRESETS: dict[str, dict[str, Any]] = {
    # a few minutes on a 2-core CPU: 2 frameworks x 2 seeds, a few episodes each
    "smoke": {
        "frameworks": "epsdelta-full,epsdelta-none",
        "seeds": 2,
        "steps": 320,
        "learning_starts": 64,
        "chunk_iters": 5,
        "checkpoint_every": 1,
    },
    # the CPU reproduction of issue 7: 7 frameworks x 4 seeds x 25,000 steps
    "cpu-study": {"frameworks": "all", "seeds": 4, "steps": 25_000},
    # the thesis's design: 7 frameworks x 40 seeds x 25,000 steps
    "study": {"frameworks": "all", "seeds": 40, "steps": 25_000},
}

# EnvConfig's nested settings, each a [env.NAME] table of a config file
_ENV_SECTIONS = {
    "scene": SceneConfig,
    "rewards": RewardConfig,
    "bounds": ObservationBounds,
    "ranges": SamplingRanges,
}


def _check_keys(section: str, given: dict, cls) -> None:
    valid = [f.name for f in dataclasses.fields(cls)]
    for key in given:
        if key not in valid:
            raise ValueError(f"unknown key {key!r} in [{section}]; valid: {', '.join(valid)}")
    _check_types(section, given, cls)


_TYPE_WORDS = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


def _allowed(hint: Any) -> tuple[type, ...]:
    """The plain types a TOML value may have for a field of type `hint`."""
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        return tuple(t for arg in typing.get_args(hint) for t in _allowed(arg))
    if hint is type(None):
        return (type(None),)
    if origin is tuple or hint is tuple:
        return (list, tuple)
    if hint is float:
        return (float, int)
    return (origin or hint,)


def _check_types(section: str, given: dict, cls) -> None:
    """Each value has its field's type (a string where a number belongs is named as such, not
    found later as "'>' not supported between 'str' and 'int'")."""
    hints = typing.get_type_hints(cls)
    for key, value in given.items():
        if dataclasses.is_dataclass(hints.get(key)):
            continue
        # frameworks may also be one comma-separated string (configs/smoke.toml)
        allowed = (str, list, tuple) if key == "frameworks" else _allowed(hints[key])
        ok = isinstance(value, allowed) and not (isinstance(value, bool) and bool not in allowed)
        if not ok:
            words = [_TYPE_WORDS.get(t, t.__name__) for t in allowed if t is not type(None)]
            words = list(dict.fromkeys("a list" if w in ("list", "tuple") else w for w in words))
            if type(None) in allowed:
                words.append("left out (None)")
            where = f"[{section}] " if section else ""
            raise ValueError(f"{where}{key} = {value!r}: must be {' or '.join(words)}")


def _tuples(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def config_from_dict(values: dict[str, Any], base: StudyConfig | None = None) -> StudyConfig:
    """Apply a nested dict (the TOML layout: top-level study keys, [env], [env.scene],
    [env.rewards], [env.bounds], [env.ranges], [sac]) on top of `base`; unknown keys raise
    ValueError listing the valid ones."""
    base = base or StudyConfig()
    values = dict(values)
    env_values = dict(values.pop("env", {}))
    sac_values = dict(values.pop("sac", {}))
    nested = {name: dict(env_values.pop(name, {})) for name in _ENV_SECTIONS}
    study_keys = [f.name for f in dataclasses.fields(StudyConfig) if f.name not in ("env", "sac")]
    for key in values:
        if key not in study_keys:
            raise ValueError(
                f"unknown key {key!r}; valid top-level keys: {', '.join(study_keys)} and the "
                "sections [env], [env.scene], [env.rewards], [env.bounds], [env.ranges], [sac]"
            )
    _check_types("", values, StudyConfig)
    _check_keys("env", env_values, EnvConfig)
    for name, section in nested.items():
        _check_keys(f"env.{name}", section, _ENV_SECTIONS[name])
    _check_keys("sac", sac_values, SACConfig)
    env = base.env
    for name, section in nested.items():
        if section:
            part = dataclasses.replace(
                getattr(env, name), **{k: _tuples(v) for k, v in section.items()}
            )
            env = dataclasses.replace(env, **{name: part})
    env = dataclasses.replace(env, **{k: _tuples(v) for k, v in env_values.items()})
    sac = dataclasses.replace(base.sac, **{k: _tuples(v) for k, v in sac_values.items()})
    return dataclasses.replace(base, env=env, sac=sac, **values)


def _rebuild(cls: type, values: dict[str, Any], where: str) -> Any:
    """A (nested) frozen config dataclass from its plain dict form (lists back to tuples)."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = [k for k in values if k not in fields]
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {where}; valid: {', '.join(fields)}")
    default = cls()
    kwargs = {}
    for name, value in values.items():
        current = getattr(default, name)
        if dataclasses.is_dataclass(current) and isinstance(value, dict):
            kwargs[name] = _rebuild(type(current), value, f"{where}.{name}")
        elif isinstance(value, list):
            kwargs[name] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def config_from_saved(plain: dict[str, Any]) -> StudyConfig:
    """The StudyConfig of a run from its config.json's "config" entry (`StudyConfig.to_dict`).

    A setting the file predates (FIELDS_ADDED_LATER) takes its value from before it existed,
    not today's default, so an old run is rebuilt as it ran."""
    plain = json.loads(json.dumps(plain))
    for path, before in FIELDS_ADDED_LATER.items():
        _parent(plain, path).setdefault(path[-1], _to_plain(before))
    return _rebuild(StudyConfig, plain, "config")


def load_run_config(run_dir: str) -> StudyConfig:
    """The StudyConfig of a run folder from its config.json (FileNotFoundError without one; a
    ValueError naming the file if it is not one that train.py wrote, e.g. truncated)."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{run_dir} is not a training run: it has no config.json")
    try:
        with open(path) as handle:
            return config_from_saved(json.load(handle)["config"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path} is not a config written by train.py: {error}") from error


def load_config_file(path: str, base: StudyConfig | None = None) -> StudyConfig:
    """Read a TOML config (see configs/*.toml) on top of `base`."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"config file not found: {path}")
    try:
        with open(path, "rb") as handle:
            values = tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"config file {path} is not valid TOML: {error}") from error
    try:
        return config_from_dict(values, base)
    except (TypeError, ValueError) as error:
        raise ValueError(f"config file {path}: {error}") from error


def preset(name: str) -> StudyConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; valid: {', '.join(PRESETS)}")
    return config_from_dict(PRESETS[name])


# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class Group:
    """One framework's vmapped models."""

    framework: str
    env: GraspRefineEnv
    trainer: Any
    seeds: np.ndarray


_ENGINES: dict[str, tuple[list, dict]] = {}


class Study:
    """Builds the groups, runs chunks, writes logs and checkpoints (see module docstring)."""

    def __init__(self, config: StudyConfig, out: str, devices: Sequence[Any] | None = None):
        """`devices`: where the models train, default every device JAX sees (on a CPU, one
        per core when train.py sets them up: mjxgrasp.devices)."""
        self.config = config
        self.out = out
        self.devices = list(devices) if devices is not None else jax.devices()
        train_config = config.train_config()
        self.num_iters = train_config.num_iters
        self.steps_per_iter = train_config.steps_per_iter
        # drivers of the same configuration share envs and compiled chunks (a resume in the same
        # process, the tests) instead of compiling again
        engine = _ENGINES.get(config.fingerprint())
        if engine is None:
            seeds = np.arange(config.first_seed, config.first_seed + config.seeds)
            groups = []
            for framework in config.frameworks:
                env = GraspRefineEnv(config.env_config(framework))
                groups.append(Group(framework, env, make_train(env, train_config), seeds))
            engine = _ENGINES[config.fingerprint()] = (groups, {})
        self.groups, self._compiled = engine

    # state ------------------------------------------------------------------------------------
    def init_states(self) -> tuple:
        """Fresh training states: the same seed keys in every framework (paired comparisons)."""
        if "init" not in self._compiled:
            self._compiled["init"] = jax.jit(
                lambda keys: tuple(jax.vmap(g.trainer.init)(keys) for g in self.groups)
            )
        keys = jax.vmap(jax.random.key)(jnp.asarray(self.groups[0].seeds, jnp.uint32))
        return self.place(self._compiled["init"](keys))

    def mesh(self) -> jax.sharding.Mesh | None:
        """The model axis split over the devices; None on one device, or when the device count
        does not divide the seeds (every framework's group then runs on the first device)."""
        if len(self.devices) < 2 or self.config.seeds % len(self.devices):
            return None
        return jax.sharding.Mesh(np.array(self.devices), ("models",))

    def place(self, states: tuple) -> tuple:
        """Shard the model axis (every leaf's leading axis) over the mesh, or put it all on the
        first device.

        Multi-host: call `jax.distributed.initialize()` first; `jax.devices()` then spans every
        host and the same mesh shards the models across them.
        """
        mesh = self.mesh()
        if mesh is None:
            where = self.devices[0]
        else:
            where = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("models"))
        return jax.tree_util.tree_map(lambda x: jax.device_put(x, where), states)

    def chunk_fn(self, n_iters: int):
        """`n_iters` training iterations of every model: states -> (states, logs), jitted.

        On a mesh the chunk runs as a `shard_map`: each device trains its own slice of the
        models, env steps (and the MuJoCo C calls, one per device) included. Models never
        interact, so the result equals one device's to float rounding (tests/test_devices.py).
        """
        mesh = self.mesh()
        key = (n_iters, None if mesh is None else tuple(d.id for d in self.devices))
        if key not in self._compiled:

            def run(states):
                outs = [
                    jax.vmap(lambda s, g=g: g.trainer.run_chunk(s, n_iters))(state)
                    for g, state in zip(self.groups, states, strict=True)
                ]
                return tuple(o[0] for o in outs), tuple(o[1] for o in outs)

            if mesh is not None:
                models = jax.sharding.PartitionSpec("models")
                run = jax.shard_map(
                    run, mesh=mesh, in_specs=models, out_specs=models, check_vma=False
                )
            # not donated: on Ctrl-C the last completed state must still be there to save
            self._compiled[key] = jax.jit(run)
        return self._compiled[key]

    # files ------------------------------------------------------------------------------------
    def log_path(self, framework: str, seed: int) -> str:
        return os.path.join(self.out, "logs", framework, f"seed_{seed:03d}.csv")

    def checkpoint_path(self) -> str:
        return os.path.join(self.out, CHECKPOINT)

    def write_config(self) -> None:
        os.makedirs(self.out, exist_ok=True)
        with open(os.path.join(self.out, "config.json"), "w") as handle:
            json.dump(
                {"config": self.config.to_dict(), "fingerprint": self.config.fingerprint()},
                handle,
                indent=2,
            )

    def save(self, states: tuple, iterations_done: int) -> None:
        meta = {
            "iterations_done": iterations_done,
            "fingerprint": self.config.fingerprint(),
            "frameworks": list(self.config.frameworks),
            "seeds": self.config.seeds,
        }
        save_checkpoint(
            self.checkpoint_path(),
            {g.framework: s for g, s in zip(self.groups, states, strict=True)},
            meta,
        )

    def restore(self) -> tuple[tuple, int]:
        path = self.checkpoint_path()
        meta = load_meta(path)
        if meta.get("fingerprint") != self.config.fingerprint():
            raise CheckpointError(
                f"checkpoint {path} was written by another configuration "
                f"(fingerprint {meta.get('fingerprint')} vs {self.config.fingerprint()}); "
                "resume with the run's own settings (see its config.json)"
            )
        template = {g.framework: s for g, s in zip(self.groups, self.init_states(), strict=True)}
        tree, meta = load_checkpoint(path, template, _metric_added_later)
        done = int(meta["iterations_done"])
        self._truncate_logs(done * self.steps_per_iter * self.config.envs_per_model)
        return self.place(tuple(tree[g.framework] for g in self.groups)), done

    def _truncate_logs(self, env_steps: int) -> None:
        """Drop log rows written after the checkpoint (they will be produced again), and a row
        torn by a kill mid-write."""
        for g in self.groups:
            for seed in g.seeds:
                path = self.log_path(g.framework, int(seed))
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

    def write_logs(self, logs: tuple, first_iter: int, n_iters: int) -> dict[str, float]:
        """Append each model's finished episodes to its CSV; returns summary figures."""
        summary = {"episodes": 0, "successes": 0, "framework_success": {}, "framework_scalars": {}}
        envs = self.config.envs_per_model
        for g, group_logs in zip(self.groups, logs, strict=True):
            step_logs = jax.tree_util.tree_map(np.asarray, group_logs["step"])
            update_logs = jax.tree_util.tree_map(np.asarray, group_logs["update"])
            successes = episodes = 0
            returns, contacts, forces = [], [], []
            for m, seed in enumerate(g.seeds):
                one = jax.tree_util.tree_map(lambda x, m=m: x[m], step_logs)
                table = episode_table(one)
                path = self.log_path(g.framework, int(seed))
                os.makedirs(os.path.dirname(path), exist_ok=True)
                fresh = not os.path.isfile(path)
                critic = update_logs["critic_loss"][m]
                actor = update_logs["actor_loss"][m]
                with open(path, "a", newline="") as handle:
                    writer = csv.writer(handle)
                    if fresh:
                        writer.writerow(
                            [
                                "framework",
                                "seed",
                                "env_steps",
                                "env",
                                "episode_return",
                                "episode_length",
                                *LOGGED_METRICS,
                                "critic_loss",
                                "actor_loss",
                            ]
                        )
                    for i in range(len(table["step"])):
                        row_step = int(table["step"][i])
                        env_steps = (first_iter * self.steps_per_iter + row_step + 1) * envs
                        local = row_step // self.steps_per_iter  # iteration within the chunk
                        writer.writerow(
                            [
                                g.framework,
                                int(seed),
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
                contacts.extend(table["num_contacts"].tolist())
                forces.extend(table["contact_force_sum"].tolist())
            summary["episodes"] += episodes
            summary["successes"] += successes
            summary["framework_success"][g.framework] = (
                successes / episodes if episodes else math.nan
            )
            summary["framework_scalars"][g.framework] = framework_scalars(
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


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Inside the block SIGTERM (a closing shell, `kill`, a scheduler's stop) acts as Ctrl-C:
    the driver saves the last completed chunk and exits, so a run can be carried across stops
    with --resume. The previous handler comes back after the block (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        # a second SIGTERM must not cut short the checkpoint that the first one asks for
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _env_steps_of(row: dict) -> float:
    try:
        return int(row["env_steps"])
    except (KeyError, TypeError, ValueError):
        return math.inf  # a row torn by a kill mid-write


def run_study(config: StudyConfig, out: str, resume: bool = False, progress: bool = True) -> dict:
    """Train every model of `config`, writing into `out`. Returns a small summary dict.

    The logs always agree with the checkpoint: a resume drops the rows written after it, and a
    run that died before its first checkpoint (its config.json and logs but no checkpoint)
    starts again from the beginning, with or without --resume, without its old rows."""
    study = Study(config, out)
    has_checkpoint = os.path.isfile(study.checkpoint_path())
    if resume and not has_checkpoint and os.path.isfile(os.path.join(out, "config.json")):
        print(f"{out} has no checkpoint yet (the run stopped before its first): starting over")
        resume = False
    if resume:
        states, done = study.restore()
    else:
        if has_checkpoint:
            raise FileExistsError(
                f"{out} already holds a run ({CHECKPOINT}); pass --resume to continue it or choose "
                "another --out"
            )
        states, done = study.init_states(), 0
        study._truncate_logs(0)  # rows of a run that died before its first checkpoint
    study.write_config()
    total = study.num_iters
    bar = None
    if progress:
        from tqdm import tqdm

        # the first chunk compiles the whole training step first (a minute or two on a CPU)
        print("compiling the training step ...", flush=True)
        bar = tqdm(total=total, initial=done, unit="iter", desc="training", dynamic_ncols=True)
    from tensorboardX import SummaryWriter

    writers = {f: SummaryWriter(os.path.join(out, "tensorboard", f)) for f in config.frameworks}
    episodes = successes = 0
    chunks = 0
    started = time.time()
    with sigterm_as_interrupt(), mujoco_log_to(os.path.join(out, "mujoco.log")) as mj_log:
        try:
            while done < total:
                n = min(config.chunk_iters, total - done)
                new_states, logs = study.chunk_fn(n)(states)
                jax.block_until_ready(new_states)
                states = new_states
                summary = study.write_logs(logs, done, n)
                done += n
                chunks += 1
                env_steps = done * study.steps_per_iter * config.envs_per_model
                for framework, scalars in summary["framework_scalars"].items():
                    for name, value in scalars.items():
                        if math.isfinite(value):
                            writers[framework].add_scalar(name, value, env_steps)
                    writers[framework].flush()
                episodes += summary["episodes"]
                successes += summary["successes"]
                if chunks % config.checkpoint_every == 0 or done == total:
                    study.save(states, done)
                if bar is not None:
                    if chunks == 1:
                        # the first chunk includes the compile: restart the clock after it, so
                        # the rate and ETA are those of training alone
                        bar.reset(total=total)
                        bar.initial = bar.n = bar.last_print_n = done
                        bar.refresh()
                    else:
                        bar.update(n)
                    rate = summary["successes"] / max(summary["episodes"], 1)
                    bar.set_postfix(episodes=episodes, last_chunk_success=f"{rate:.2f}")
        except KeyboardInterrupt:
            study.save(states, done)
            if bar is not None:
                bar.close()
            print(
                f"\ninterrupted: checkpoint of iteration {done}/{total} in {study.checkpoint_path()}; "
                "continue with --resume"
            )
            raise
    if bar is not None:
        bar.close()
    for writer in writers.values():
        writer.close()
    return {
        "iterations": done,
        "episodes": episodes,
        "success_rate": successes / max(episodes, 1),
        "seconds": time.time() - started,
        "out": out,
        "mujoco_warnings": mj_log.count,
    }
