"""Export trained SAC actors from a training run to plain per-model .npz files, and read them back.

``load_run_actors(RUN)`` takes every framework's actors (all seeds, stacked on a leading model
axis, as training holds them) out of ``RUN/checkpoint.npz``; ``export_actors`` writes one
``<framework>/seed_NNN.npz`` per model in the format of ``mjxgrasp.evaluate.numpy_actor``, which
runs it with numpy alone on a robot; ``load_exported_actors`` stacks an export back into the
same structure (what ``eval.py --actors DIR`` evaluates). Command line::

    python -m mjxgrasp.evaluate.export runs/cpu-study exported/cpu-study
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tempfile
import warnings
from collections.abc import Iterable

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.agent.networks import NetworkConfig, Params, init_actor
from mjxgrasp.env.frameworks import observation_size
from mjxgrasp.env.grasp_env import ACTION_SIZE
from mjxgrasp.evaluate import numpy_actor, pack
from mjxgrasp.train.checkpoint import load_meta
from mjxgrasp.train.config import ConfigVersionError, StudyConfig, config_from_saved
from mjxgrasp.train.frameworks import FRAMEWORKS
from mjxgrasp.train.study import CHECKPOINT

CONFIG = "config.json"
ACTION_RULE = "action = tanh(mean)"
ACTION_LAYOUT = (
    "a[0:3] * max_translation_action = wrist translation step (m, wrist frame); "
    "a[3:6] * max_rotation_action = wrist rotation step (roll, pitch, yaw; rad, wrist frame); "
    "a[6:9] * max_finger_action = step of the proximal joint commands of fingers 1-3 (rad, "
    "command kept in [0, finger_limit]); one step per 1 / control_hz s"
)
OBSERVATION_LAYOUT = (
    "joints (7): proximal 1-3, distal 1-3 (flexure angle), preshape; then, unless the contact "
    "framework is 'none', per link (palm, proximal 1-3, distal 1-3): contact normal (3) and "
    "position (3) in the hand frame, then force in the contact frame (normal, t1, t2): 3 values "
    "('full'), the normal force ('normal') or the contact flag ('binary'); every input scaled to "
    "[0, 1] by the bounds; a link without contact reads 0 (mjxgrasp.env.frameworks.make_observation)"
)
RESERVED_META = (
    "format",
    "format_version",
    "framework",
    "reward_framework",
    "contact_framework",
    "obs_size",
    "act_size",
    "hidden",
    "seed",
    "action",
    "action_layout",
    "observation",
)
_SEED_FILE = re.compile(r"seed_(\d+)\.npz")


# ---------------------------------------------------------------------------------------------
# training runs


def _read_config(run_dir: str) -> dict:
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(f"run folder not found: {run_dir}")
    path = os.path.join(run_dir, CONFIG)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"run folder {run_dir} has no {CONFIG} (not a training run?)")
    try:
        with open(path) as handle:
            document = json.load(handle)
        config = document["config"]
        frameworks = [str(f) for f in config["frameworks"]]
        seeds, first_seed = int(config["seeds"]), int(config["first_seed"])
        hidden = tuple(int(h) for h in config["sac"]["hidden"])
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"{path} is not a training config: needs config.frameworks, config.seeds, "
            f"config.first_seed and config.sac.hidden ({type(error).__name__}: {error})"
        ) from error
    unknown = [f for f in frameworks if f not in FRAMEWORKS]
    if unknown:
        raise ValueError(f"{path} names unknown frameworks {unknown}; valid: {list(FRAMEWORKS)}")
    if seeds < 1 or first_seed < 0 or not frameworks:
        raise ValueError(f"{path} holds no models (frameworks {frameworks}, seeds {seeds})")
    return {
        "frameworks": frameworks,
        "seeds": np.arange(first_seed, first_seed + seeds),
        "hidden": hidden,
        "fingerprint": document.get("fingerprint"),
        "env": config.get("env", {}),
        "study_config": config,
    }


def _actor_template(framework: str, hidden: tuple[int, ...]):
    """Shapes of one `init_actor` model of `framework` (traced only, nothing computed)."""
    contact = FRAMEWORKS[framework][1]
    net = NetworkConfig(obs_size=observation_size(contact), act_size=ACTION_SIZE, hidden=hidden)
    return jax.eval_shape(lambda key: init_actor(key, net), jax.random.key(0))


def _actor_entries(framework: str, template) -> list[tuple[str, tuple[int, ...]]]:
    """(checkpoint entry name, per-model shape) of every actor leaf, in `init_actor`'s order.

    The names come from jax's own `keystr`, as `mjxgrasp.train.checkpoint.save_checkpoint` writes
    them for the study's state {framework: TrainState(learner=LearnerState(actor=...))}.
    """
    prefix = (
        jax.tree_util.DictKey(framework),
        jax.tree_util.GetAttrKey("learner"),
        jax.tree_util.GetAttrKey("actor"),
    )
    return [
        (jax.tree_util.keystr(prefix + tuple(path)), tuple(leaf.shape))
        for path, leaf in jax.tree_util.tree_flatten_with_path(template)[0]
    ]


def load_run_actors(run_dir: str | os.PathLike) -> dict[str, tuple[np.ndarray, Params]]:
    """Every framework's actors in a training run: framework -> (seeds, stacked actor params).

    The params have `init_actor`'s structure with a leading model axis (one entry per seed, in
    seed order) as jnp float32 arrays. Only plain arrays are read (`allow_pickle=False`). Raises
    FileNotFoundError for a missing run folder, config.json or checkpoint.npz, and ValueError
    naming the file when the checkpoint belongs to another config or an actor entry is absent or
    has the wrong shape.
    """
    run_dir = os.fspath(run_dir)
    config = _read_config(run_dir)
    path = os.path.join(run_dir, CHECKPOINT)
    if not os.path.isfile(path):
        raise FileNotFoundError(
            f"run folder {run_dir} has no {CHECKPOINT} (training has not saved one yet?)"
        )
    n_models = len(config["seeds"])
    out: dict[str, tuple[np.ndarray, Params]] = {}
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as error:  # bad zip, pickled content: not a checkpoint
        raise ValueError(f"checkpoint {path} is unreadable: {error}") from error
    with data:
        if "__meta__" in data.files:
            meta = json.loads(bytes(data["__meta__"]).decode())
            if config["fingerprint"] and meta.get("fingerprint") not in (
                None,
                config["fingerprint"],
            ):
                raise ValueError(
                    f"checkpoint {path} has fingerprint {meta.get('fingerprint')} but {CONFIG} "
                    f"has {config['fingerprint']}: they belong to different configurations"
                )
        for framework in config["frameworks"]:
            template = _actor_template(framework, config["hidden"])
            entries = _actor_entries(framework, template)
            missing = [name for name, _ in entries if name not in data.files]
            if missing:
                raise ValueError(
                    f"checkpoint {path} lacks the actor entries of framework {framework!r} "
                    f"named in {CONFIG}: {missing}"
                )
            leaves = []
            for name, shape in entries:
                value = data[name]
                if value.shape != (n_models, *shape) or value.dtype != np.float32:
                    raise ValueError(
                        f"checkpoint {path}: {name} has shape {value.shape} {value.dtype}, "
                        f"expected {(n_models, *shape)} float32 ({n_models} seeds, hidden "
                        f"{list(config['hidden'])}, obs size of {framework!r})"
                    )
                leaves.append(jnp.asarray(value))
            treedef = jax.tree_util.tree_structure(template)
            out[framework] = (config["seeds"].copy(), jax.tree_util.tree_unflatten(treedef, leaves))
    return out


def run_metadata(run_dir: str | os.PathLike) -> dict:
    """What a controller needs to know about the run an export came from (for `export_actors`).

    The run's path, config fingerprint and training progress, the env's control rate,
    observation bounds and action scales, and the run's whole config (`study_config`, what
    `exported_study_config` rebuilds the evaluation's physics and episode from).
    """
    run_dir = os.fspath(run_dir)
    config = _read_config(run_dir)
    env = config["env"]
    meta: dict = {
        "source_run": os.path.abspath(run_dir),
        "fingerprint": config["fingerprint"],
        "study_config": config["study_config"],
    }
    path = os.path.join(run_dir, CHECKPOINT)
    if os.path.isfile(path):
        meta["iterations_done"] = load_meta(path).get("iterations_done")
    keys = (
        "control_hz",
        "max_translation_action",
        "max_rotation_action",
        "max_finger_action",
        "finger_limit",
        "refine_steps",
        "lift_steps",
        "hold_steps",
        "bounds",
    )
    meta["env"] = {k: env[k] for k in keys if k in env}
    return meta


# ---------------------------------------------------------------------------------------------
# exported actors


def _check_actor_params(framework: str, seeds: np.ndarray, params: Params) -> list[tuple]:
    """[(w, b), ...] of the trunk and the head as float32 numpy arrays with the model axis."""
    try:
        trunk = [(np.asarray(layer["w"]), np.asarray(layer["b"])) for layer in params["trunk"]]
        head = (np.asarray(params["head"]["w"]), np.asarray(params["head"]["b"]))
    except (KeyError, TypeError, IndexError) as error:
        raise ValueError(
            f"actors[{framework!r}] params must have init_actor's structure "
            "{'trunk': [{'w', 'b'}, ...], 'head': {'w', 'b'}}"
        ) from error
    if not trunk:
        raise ValueError(f"actors[{framework!r}] params have no trunk layer")
    layers = [*trunk, head]
    contact = FRAMEWORKS[framework][1]
    sizes = [observation_size(contact)] + [int(w.shape[-1]) for w, _ in trunk]
    for index, (w, b) in enumerate(layers):
        name = "head" if index == len(trunk) else f"trunk[{index}]"
        out = 2 * ACTION_SIZE if index == len(trunk) else int(w.shape[-1])
        expected = ((len(seeds), sizes[index], out), (len(seeds), out))
        if (w.shape, b.shape) != expected:
            raise ValueError(
                f"actors[{framework!r}] {name} has w {w.shape} and b {b.shape}, expected "
                f"{expected[0]} and {expected[1]} ({len(seeds)} seeds, obs size "
                f"{sizes[0]} for contact {contact!r}, {ACTION_SIZE} actions)"
            )
    return [(w.astype(np.float32), b.astype(np.float32)) for w, b in layers]


def atomic_write(path: str, write) -> None:
    """`write(stream)` into a temporary file beside `path`, fsync, then rename over `path`."""
    directory = os.path.dirname(path)
    handle, temporary = tempfile.mkstemp(prefix=".export-", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, 0o644)  # mkstemp makes 0600; a controller may run as another user
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def actor_models(
    actors: dict[str, tuple[np.ndarray, Params]], metadata: dict | None = None
) -> dict[str, list[tuple[list[tuple[np.ndarray, np.ndarray]], dict]]]:
    """Each model of `actors` checked and described: framework -> [(layers, meta), ...].

    layers: the model's float32 [(w, b), ...] of the trunk, then the head; meta: what every
    exported file carries (framework, its reward and contact frameworks, obs/act/hidden sizes,
    seed, the action rule, the observation and action layouts) and the keys of `metadata`.
    Raises ValueError for reserved or unserialisable metadata, unknown frameworks, bad seeds and
    params without init_actor's structure and sizes.
    """
    metadata = dict(metadata or {})
    clash = sorted(set(metadata) & set(RESERVED_META))
    if clash:
        raise ValueError(f"metadata keys {clash} are reserved; reserved: {list(RESERVED_META)}")
    try:
        json.dumps(metadata)
    except TypeError as error:
        raise ValueError(f"metadata must be JSON-serialisable: {error}") from error
    if not actors:
        raise ValueError("actors is empty: nothing to export")
    out = {}
    for framework, (seeds, params) in actors.items():
        if framework not in FRAMEWORKS:
            raise ValueError(
                f"unknown framework {framework!r} in actors; valid: {list(FRAMEWORKS)}"
            )
        seeds = np.asarray(seeds)
        if (
            seeds.ndim != 1
            or not np.issubdtype(seeds.dtype, np.integer)
            or len(seeds) == 0
            or np.any(seeds < 0)
            or len(np.unique(seeds)) != len(seeds)
        ):
            raise ValueError(
                f"actors[{framework!r}] seeds must be a non-empty 1-d array of distinct "
                f"non-negative ints, got {seeds!r}"
            )
        layers = _check_actor_params(framework, seeds, params)
        reward, contact = FRAMEWORKS[framework]
        models = []
        for m, seed in enumerate(seeds):
            meta = {
                "format": "mjxgrasp-numpy-actor",
                "format_version": numpy_actor.FORMAT_VERSION,
                "framework": framework,
                "reward_framework": reward,
                "contact_framework": contact,
                "obs_size": int(layers[0][0].shape[1]),
                "act_size": ACTION_SIZE,
                "hidden": [int(w.shape[-1]) for w, _ in layers[:-1]],
                "seed": int(seed),
                "action": ACTION_RULE,
                "action_layout": ACTION_LAYOUT,
                "observation": OBSERVATION_LAYOUT,
                **metadata,
            }
            models.append(([(w[m], b[m]) for w, b in layers], meta))
        out[framework] = models
    return out


def export_actors(
    actors: dict[str, tuple[np.ndarray, Params]],
    out_dir: str | os.PathLike,
    metadata: dict | None = None,
    keep_seeds: dict[str, Iterable[int]] | None = None,
) -> list[str]:
    """Write one `out_dir/<framework>/seed_NNN.npz` per model; returns the written paths.

    Each file holds the model's float32 layers (`trunk_<i>_w`, `trunk_<i>_b`, `head_w`, `head_b`)
    and a `meta` JSON entry (`actor_models`: the model's description and the keys of
    `metadata`, e.g. `run_metadata(run)`). A copy of numpy_actor.py goes to `out_dir` too (the
    last path returned), so the folder is all a numpy-only controller needs. Every file is
    written atomically. Refuses (ValueError) to mix with other seed files already in a framework
    folder, except those of `keep_seeds[framework]` (a study collected in seed ranges, each
    trained apart: mjxgrasp.train.parts).
    """
    out_dir = os.fspath(out_dir)
    models = actor_models(actors, metadata)
    paths = []
    for framework, entries in models.items():
        folder = os.path.join(out_dir, framework)
        os.makedirs(folder, exist_ok=True)
        kept = (keep_seeds or {}).get(framework, ())
        names = {f"seed_{int(s):03d}.npz" for s in [*(m["seed"] for _, m in entries), *kept]}
        stale = sorted(n for n in os.listdir(folder) if _SEED_FILE.fullmatch(n) and n not in names)
        if stale:
            raise ValueError(
                f"{folder} already holds other models {stale}; export to an empty folder so "
                "load_exported_actors does not mix runs"
            )
        for layers, meta in entries:
            arrays = {}
            for i, (w, b) in enumerate(layers[:-1]):
                w_key, b_key = numpy_actor.trunk_keys(i)
                arrays[w_key], arrays[b_key] = w, b
            arrays["head_w"], arrays["head_b"] = layers[-1]
            arrays[numpy_actor.META_KEY] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
            path = os.path.join(folder, f"seed_{meta['seed']:03d}.npz")
            atomic_write(path, lambda stream, arrays=arrays: np.savez(stream, **arrays))
            paths.append(path)
    source = numpy_actor.__file__
    copy = os.path.join(out_dir, os.path.basename(source))
    with open(source, "rb") as handle:
        code = handle.read()
    atomic_write(copy, lambda stream: stream.write(code))
    paths.append(copy)
    return paths


def exported_study_config(actors_dir: str | os.PathLike) -> StudyConfig:
    """The training config of an export (from its first model file's `study_config` meta).

    Every model file must have been trained under the same env and physics (what the evaluation
    rebuilds from this config): an export merged from runs with different env settings raises a
    ValueError naming two files and a setting they differ in, instead of evaluating some models
    under another's physics or action scales. An export without `study_config` predates that
    entry: it is read as an empty config of version 0 (mjxgrasp.train.config.migrate), i.e. the
    defaults with the settings added since as they were then, with a warning."""
    actors_dir = os.fspath(actors_dir)
    first: tuple[str, StudyConfig] | None = None
    undated = False
    for path, meta in _model_metas(actors_dir):
        undated = undated or "study_config" not in meta
        try:
            config = config_from_saved(meta.get("study_config", {}))
        except ConfigVersionError as error:
            raise ValueError(f"{path}: {error}") from error
        if first is None:
            first = (path, config)
            continue
        differences = _differences(_evaluated_settings(first[1]), _evaluated_settings(config), "")
        if differences:
            raise ValueError(
                f"the actors in {actors_dir} were not trained under the same env: "
                f"{first[0]} and {path} differ in {'; '.join(differences[:3])}; evaluate "
                "them from separate folders"
            )
    if first is None:
        raise ValueError(f"no exported actors in {actors_dir}")
    if undated:
        warnings.warn(
            f"{actors_dir} has model files with no study_config (an export made before it was "
            "recorded): evaluating them with the default config and the settings added since as "
            "they were then",
            stacklevel=2,
        )
    return first[1]


def _evaluated_settings(config: StudyConfig) -> dict:
    """The parts of a study config that an evaluation rebuilds its env from."""
    plain = config.to_dict()
    return {"env": plain["env"], "physics": plain["physics"]}


def _differences(a: object, b: object, where: str) -> list[str]:
    """Paths (dotted) at which two plain configs differ, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        found = []
        for key in sorted(set(a) | set(b)):
            path = f"{where}.{key}" if where else key
            found += _differences(a.get(key), b.get(key), path)
        return found
    return [] if a == b else [f"{where} ({a!r} vs {b!r})"]


def _model_metas(actors_dir: str):
    """(where, meta) of every model of an export or a packed folder, in FRAMEWORKS order."""
    packed = pack.packed_frameworks(actors_dir)
    if packed:
        for framework in packed:
            path = os.path.join(actors_dir, f"{framework}.npz")
            for meta in pack.read_packed(path)[0]:
                yield f"{path} (seed {meta.get('seed')})", meta
        return
    for framework in FRAMEWORKS:
        folder = os.path.join(actors_dir, framework)
        names = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
        for name in (n for n in names if _SEED_FILE.fullmatch(n)):
            path = os.path.join(folder, name)
            yield path, numpy_actor.read_model_file(path)[2]


def exported_models(actors_dir: str | os.PathLike) -> dict[str, list[tuple[list, dict]]]:
    """A per-model export read and checked: framework -> [([(w, b), ...], meta), ...] by seed.

    Raises FileNotFoundError for a missing folder and ValueError naming the file for an empty
    folder, a malformed model file, a file whose meta disagrees with its place (framework folder,
    seed number), or seeds of one framework with different layer sizes.
    """
    actors_dir = os.fspath(actors_dir)
    if not os.path.isdir(actors_dir):
        raise FileNotFoundError(f"exported actors folder not found: {actors_dir}")
    found = {}
    for framework in sorted(os.listdir(actors_dir)):
        folder = os.path.join(actors_dir, framework)
        if not os.path.isdir(folder):
            continue
        files = sorted(
            (int(match.group(1)), name)
            for name in os.listdir(folder)
            if (match := _SEED_FILE.fullmatch(name))
        )
        if not files:
            continue
        if framework not in FRAMEWORKS:
            raise ValueError(
                f"{folder} holds models but is not a framework name; valid: {list(FRAMEWORKS)}"
            )
        found[framework] = [(seed, os.path.join(folder, name)) for seed, name in files]
    if not found:
        raise ValueError(
            f"no exported actors in {actors_dir} (expected {actors_dir}/<framework>/seed_NNN.npz, "
            "or <framework>.npz files of mjxgrasp.evaluate.pack)"
        )
    out: dict[str, list[tuple[list, dict]]] = {}
    for framework in (f for f in FRAMEWORKS if f in found):
        models = []
        for seed, path in found[framework]:
            trunk, head, meta = numpy_actor.read_model_file(path)
            if meta.get("framework") != framework or meta.get("seed") != seed:
                raise ValueError(
                    f"{path}: meta says framework {meta.get('framework')!r} seed "
                    f"{meta.get('seed')!r}, but the file sits at framework {framework!r} seed {seed}"
                )
            shapes = [(w.shape, b.shape) for w, b in [*trunk, head]]
            if models and shapes != [(w.shape, b.shape) for w, b in models[0][0]]:
                raise ValueError(
                    f"{path} has layer shapes {shapes}, unlike {found[framework][0][1]}: "
                    "one framework's seeds must share a network"
                )
            models.append(([*trunk, head], meta))
        out[framework] = models
    return out


def load_exported_actors(actors_dir: str | os.PathLike) -> dict[str, tuple[np.ndarray, Params]]:
    """An export read back: framework -> (seeds, actor params stacked in seed order, jnp arrays).

    `actors_dir` is a per-model export (`export_actors`) or a packed folder of
    ``<framework>.npz`` files (mjxgrasp.evaluate.pack). Raises FileNotFoundError for a missing
    folder and ValueError naming the file for anything malformed (`exported_models`,
    `pack.read_packed`) or a folder that mixes the two layouts.
    """
    actors_dir = os.fspath(actors_dir)
    if pack.packed_frameworks(actors_dir):
        mixed = [f for f in FRAMEWORKS if os.path.isdir(os.path.join(actors_dir, f))]
        if mixed:
            raise ValueError(
                f"{actors_dir} holds packed <framework>.npz files and per-model folders "
                f"{mixed}; keep the two layouts in separate folders"
            )
        found = pack.packed_models(actors_dir)
    else:
        found = exported_models(actors_dir)
    loaded = {}
    for framework, models in found.items():
        stacked = [
            {
                "w": jnp.asarray(np.stack([layers[i][0] for layers, _ in models])),
                "b": jnp.asarray(np.stack([layers[i][1] for layers, _ in models])),
            }
            for i in range(len(models[0][0]))
        ]
        seeds = np.array([meta["seed"] for _, meta in models])
        params = {"trunk": stacked[:-1], "head": stacked[-1]}
        _check_actor_params(framework, seeds, params)
        loaded[framework] = (seeds, params)
    return loaded


def main(argv: list[str] | None = None) -> list[str]:
    """Command line: export every actor of a run (with `run_metadata`) to a folder."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run_dir", help="training run folder (config.json + checkpoint.npz)")
    parser.add_argument("out_dir", help="folder to write <framework>/seed_NNN.npz into")
    args = parser.parse_args(argv)
    paths = export_actors(load_run_actors(args.run_dir), args.out_dir, run_metadata(args.run_dir))
    print(f"wrote {len(paths) - 1} actors and numpy_actor.py to {args.out_dir}")
    return paths


if __name__ == "__main__":
    main()
