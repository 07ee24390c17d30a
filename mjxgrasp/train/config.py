"""The settings of a training run: the StudyConfig schema, TOML and dict parsing with checks,
the named presets, and the versioned form train.py saves.

A run's config.json holds `StudyConfig.to_dict()` (with its `config_version`), an export of its
actors carries the same dict as `study_config`, and the checkpoint's meta records the version
too. `config_from_saved` reads any of them back through `migrate`: a file of an older version
gets the settings added since with the values its run had, so an old run is rebuilt as it ran
and keeps its fingerprint. See `_ADDED_IN` for the versions and what each added.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tomllib
import types
import typing
from typing import Any

from mjxgrasp.agent.sac import SACConfig
from mjxgrasp.env.cases import SamplingRanges
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.frameworks import ObservationBounds, RewardConfig
from mjxgrasp.scene.mjcf import SceneConfig
from mjxgrasp.train.frameworks import FRAMEWORKS, parse_frameworks
from mjxgrasp.train.loop import TrainConfig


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
        """The plain (JSON) form train.py saves, led by the `config_version` it is written in
        (what `config_from_saved` reads back)."""
        return {"config_version": CONFIG_VERSION, **_to_plain(dataclasses.asdict(self))}

    def fingerprinted(self) -> dict[str, Any]:
        """The settings that change results (not the chunking of the run, nor the version it is
        saved in), as hashed by `fingerprint`. A setting added in a later version (`_ADDED_IN`)
        is left out while it has the value runs had before it existed, so those runs keep their
        fingerprint."""
        plain = self.to_dict()
        for name in ("config_version", "chunk_iters", "checkpoint_every"):
            plain.pop(name)
        for added in _ADDED_IN.values():
            for path, before in added.settings.items():
                holder = _parent(plain, path)
                if holder[path[-1]] == _to_plain(before):
                    holder.pop(path[-1])
        return plain

    def fingerprint(self) -> str:
        """Hash of `fingerprinted()`."""
        plain = self.fingerprinted()
        return hashlib.sha256(json.dumps(plain, sort_keys=True).encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------------------
# versions of the saved form


@dataclasses.dataclass(frozen=True)
class _Added:
    """What a version of the saved form added over the one before it.

    `settings`: config paths -> the value runs had before the setting existed (what a file of an
    older version, which lacks it, ran with). `defaults_before`: settings that existed already
    but whose default this version changed -> the default before (a file of an older version
    that lacks one ran with that; unlike an added setting it stays in the fingerprint, as it
    always was). `metrics`: env metrics of the training state that older checkpoints lack;
    each is the last step's value of a logged quantity, recomputed at every step, so a resumed
    run starts it at zero (the fresh state's)."""

    settings: dict[tuple[str, ...], Any]
    metrics: tuple[str, ...] = ()
    defaults_before: dict[tuple[str, ...], Any] = dataclasses.field(default_factory=dict)


# version -> what it added. Version 0: everything written before versions were recorded (a
# config without "config_version", an export without "study_config", a checkpoint whose meta has
# no "config_version"); such a file may lack any of version 1's additions, each added after runs
# had been made. A new setting (or checkpointed state) takes the next version here, with its
# value before, and CONFIG_VERSION follows.
_ADDED_IN: dict[int, _Added] = {
    1: _Added(
        settings={
            ("env", "scene", "contact_solimp"): (0.9, 0.95, 0.001),
            ("env", "scene", "noslip_iterations"): 0,
            ("env", "rewards", "holding_weight"): 0.0,
        },
        metrics=("reward_holding",),
    ),
    # issue 19: a knocked-over test case was retried along the same straight, full-time
    # approach; the close-until-contact squeezed 0.2 rad past the contact
    2: _Added(
        settings={
            ("env", "case_reset_tries"): 3,
            ("env", "retry_max_bow"): 0.0,
            ("env", "retry_min_pace"): 1.0,
        },
        defaults_before={("env", "contact_squeeze"): 0.2},
    ),
    # the public code's reset became the default (docs/env.md, "The reset"): runs before it
    # closed by the squeeze rule at 20 ms chunks with a 1.6 s time-out, squeezed 0.4 rad, tested
    # knocks by the tilt (spheres exempt) and retried a test case along varied approaches
    3: _Added(
        settings={
            ("env", "close_rule"): "squeeze",
            ("env", "case_retry"): "approach",
            ("env", "knock_test"): "tilt",
        },
        defaults_before={
            ("env", "close_chunk_time"): 0.02,
            ("env", "close_max_time"): 1.6,
            ("env", "contact_squeeze"): 0.4,
            ("env", "case_reset_tries"): 8,
        },
    ),
}
CONFIG_VERSION = max(_ADDED_IN)


class ConfigVersionError(ValueError):
    """A saved config or checkpoint of a version this code does not know (written by a newer
    mjxgrasp)."""


def saved_version(saved: dict[str, Any]) -> int:
    """The `config_version` of a saved config dict or checkpoint meta (0 without one); a
    version newer than CONFIG_VERSION raises ConfigVersionError."""
    version = saved.get("config_version", 0)
    if not isinstance(version, int) or isinstance(version, bool) or version < 0:
        raise ValueError(f"config_version must be an integer >= 0, got {version!r}")
    if version > CONFIG_VERSION:
        raise ConfigVersionError(
            f"config_version {version} is newer than this code knows (up to {CONFIG_VERSION}): "
            "it was written by a later mjxgrasp; read it with that version"
        )
    return version


def migrate(plain: dict[str, Any]) -> dict[str, Any]:
    """A saved plain config (`StudyConfig.to_dict`, of any known version) as of CONFIG_VERSION:
    a copy, without its `config_version`, in which every setting added after its version that
    it lacks has the value its run had (`_ADDED_IN`)."""
    version = saved_version(plain)
    plain = json.loads(json.dumps(plain))
    plain.pop("config_version", None)
    for later in range(version + 1, CONFIG_VERSION + 1):
        added = _ADDED_IN[later]
        for path, before in {**added.settings, **added.defaults_before}.items():
            _parent(plain, path).setdefault(path[-1], _to_plain(before))
    return plain


def metrics_added_since(version: int) -> tuple[str, ...]:
    """The env metrics of the training state that a checkpoint of `version` lacks."""
    return tuple(
        name
        for later in range(version + 1, CONFIG_VERSION + 1)
        for name in _ADDED_IN[later].metrics
    )


def _parent(plain: dict[str, Any], path: tuple[str, ...]) -> dict[str, Any]:
    """The dict holding `path`'s last key in a nested plain config (made where missing)."""
    for name in path[:-1]:
        plain = plain.setdefault(name, {})
    return plain


def _to_plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_to_plain(v) for v in value]
    return value


# the one definition of each named preset (train.py --preset NAME; a config file of the same keys
# gives the same config)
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
    # 7 frameworks x 4 seeds x 25,000 steps: a pilot, about 95 min on a 2-core CPU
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
        # frameworks may also be one comma-separated string ("epsdelta-full,epsdelta-none")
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
    """The StudyConfig of a run from its saved plain form (config.json's "config" entry, an
    export's "study_config"), of any known version: `migrate`d first, so a setting the file
    predates takes its value from before it existed, not today's default, and an old run is
    rebuilt as it ran. An empty dict is a version-0 config of today's defaults."""
    return _rebuild(StudyConfig, migrate(plain), "config")


def first_difference(a: dict, b: dict, prefix: str = "") -> tuple[str, Any, Any] | None:
    """The first (sorted, depth first) dotted path at which two plain configs (e.g. two
    `fingerprinted()` dicts) differ, with both values; None where they are equal."""
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            found = first_difference(x, y, f"{prefix}{key}.")
            if found:
                return found
        elif x != y:
            return f"{prefix}{key}", x, y
    return None


def load_run_config(run_dir: str) -> StudyConfig:
    """The StudyConfig of a run folder from its config.json (FileNotFoundError without one; a
    ValueError naming the file if it is not one that train.py wrote, e.g. truncated, or one of a
    newer version)."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{run_dir} is not a training run: it has no config.json")
    try:
        with open(path) as handle:
            return config_from_saved(json.load(handle)["config"])
    except ConfigVersionError as error:
        raise ValueError(f"{path}: {error}") from error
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
