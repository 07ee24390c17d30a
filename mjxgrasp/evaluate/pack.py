"""A study's exported actors in one compact file per framework, and back.

`export.export_actors` writes one small file per model, what a numpy-only controller loads. A
study's record holds hundreds of models; `pack_actors(EXPORT, OUT, dtype)` stacks each framework's
into ``OUT/<framework>.npz`` (float16 halves the size), and `eval.py --actors OUT` evaluates the
packed folder as it does the export (`export.load_exported_actors` reads both). `unpack_actors`
writes the per-model files again, for a controller. Command line::

    python -m mjxgrasp.evaluate.pack EXPORT OUT [--dtype float16]
    python -m mjxgrasp.evaluate.pack --unpack OUT EXPORT

File format (plain arrays, ``np.load(path, allow_pickle=False)``): ``seeds`` (models,) int64;
``trunk_<i>_w`` (models, in, out), ``trunk_<i>_b`` (models, out), ``head_w``, ``head_b`` in the
stored dtype; ``meta``: the UTF-8 JSON of {"format", "format_version", "framework", "dtype",
"models": [each model's numpy_actor meta, in seed order]}.

float16 rounds each weight to 11 significant bits. `pack_actors` checks what that does to each
policy: on `CHECK_OBSERVATIONS` uniform draws from [0, 1]^obs (every input is scaled to [0, 1]),
the action tanh(mean) of the rounded model must stay within `FLOAT16_ACTION_TOLERANCE` of the
float32 one, or the pack is refused. The largest change it measured is kept in the header
(``max_action_change``). The squeezed study's 280 actors moved by at most 1.1e-3;
studies/squeezed-40/README.md measures what float16 does to their evaluation.
"""

from __future__ import annotations

import argparse
import json
import os
import re

import numpy as np

from mjxgrasp.evaluate import numpy_actor
from mjxgrasp.train.frameworks import FRAMEWORKS

FORMAT = "mjxgrasp-packed-actors"
FORMAT_VERSION = 1
DTYPES = ("float16", "float32")
FLOAT16_ACTION_TOLERANCE = 2e-3
CHECK_OBSERVATIONS = 512
_PACKED_FILE = re.compile(r"(.+)\.npz")


def packed_frameworks(folder: str | os.PathLike) -> list[str]:
    """The frameworks packed in `folder` (``<framework>.npz`` files), in FRAMEWORKS order."""
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        return []
    names = [m.group(1) for n in os.listdir(folder) if (m := _PACKED_FILE.fullmatch(n))]
    unknown = sorted(n for n in names if n not in FRAMEWORKS)
    if unknown:
        raise ValueError(
            f"{folder} holds {[n + '.npz' for n in unknown]}, which are not framework names; "
            f"a packed folder holds <framework>.npz for framework in {list(FRAMEWORKS)}"
        )
    return [f for f in FRAMEWORKS if f in names]


def action_change(layers: list[tuple], stored: list[tuple], meta: dict, seed: int = 0) -> float:
    """Largest |tanh(mean)| change between a model and its stored copy (numpy_actor.NumpyActor's
    action), on CHECK_OBSERVATIONS uniform observations in [0, 1]^obs (numpy generator `seed`)."""
    obs = np.random.default_rng(seed).random((CHECK_OBSERVATIONS, layers[0][0].shape[0]))
    obs = obs.astype(np.float32)
    actions = [
        numpy_actor.NumpyActor(
            [(w.astype(np.float32), b.astype(np.float32)) for w, b in model[:-1]],
            tuple(x.astype(np.float32) for x in model[-1]),
            meta,
        ).act(obs)
        for model in (layers, stored)
    ]
    return float(np.abs(actions[0] - actions[1]).max())


def pack_actors(
    export_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    dtype: str = "float16",
    tolerance: float = FLOAT16_ACTION_TOLERANCE,
) -> list[str]:
    """Pack the per-model export in `export_dir` into `out_dir/<framework>.npz`; returns the paths.

    Every model's meta is kept whole. Raises ValueError for an existing packed file (nothing is
    overwritten) and as `add_models` does.
    """
    from mjxgrasp.evaluate import export

    _check_dtype(dtype)
    models = export.exported_models(export_dir)
    for framework in models:
        path = os.path.join(os.fspath(out_dir), f"{framework}.npz")
        if os.path.exists(path):
            raise ValueError(f"{path} exists; pack into an empty folder")
    return [
        add_models(out_dir, framework, entries, dtype=dtype, tolerance=tolerance)
        for framework, entries in models.items()
    ]


def _check_dtype(dtype: str) -> None:
    if dtype not in DTYPES:
        raise ValueError(f"dtype must be one of {list(DTYPES)}, got {dtype!r}")


def add_models(
    packed_dir: str | os.PathLike,
    framework: str,
    models: list[tuple[list[tuple[np.ndarray, np.ndarray]], dict]],
    keep_seeds: list[int] | tuple[int, ...] = (),
    dtype: str = "float16",
    tolerance: float = FLOAT16_ACTION_TOLERANCE,
) -> str:
    """Store `models` ([(float32 layers, meta)], as `export.actor_models` gives them) in
    `packed_dir/<framework>.npz` beside the seeds of `keep_seeds` it already holds (a study
    collected in seed ranges: mjxgrasp.train.parts); a seed given again replaces its model.
    Returns the file's path, written atomically.

    Raises ValueError for an unknown dtype, a file holding other seeds than those (so runs do not
    mix), models of another framework or network, a weight `dtype` cannot hold, or a model whose
    action moves by more than `tolerance` once stored (`action_change`).
    """
    from mjxgrasp.evaluate import export

    _check_dtype(dtype)
    if framework not in FRAMEWORKS:
        raise ValueError(f"unknown framework {framework!r}; valid: {list(FRAMEWORKS)}")
    packed_dir = os.fspath(packed_dir)
    path = os.path.join(packed_dir, f"{framework}.npz")
    held: dict[int, tuple[list, dict, float]] = {}
    if os.path.exists(path):
        header = read_header(path)
        if header["dtype"] != dtype:
            raise ValueError(f"{path} is stored as {header['dtype']}, not {dtype}")
        metas, layers = read_packed(path)
        held = {
            m["seed"]: (lay, m, c)
            for m, lay, c in zip(metas, layers, header["action_changes"], strict=True)
        }
    new_seeds = {meta["seed"] for _, meta in models}
    stale = sorted(set(held) - new_seeds - set(keep_seeds))
    if stale:
        raise ValueError(
            f"{path} already holds seeds {stale} of another run; pack into an empty folder so "
            "the models of different runs do not mix"
        )
    for layers, meta in models:
        if meta.get("framework") != framework:
            raise ValueError(f"a model of {meta.get('framework')!r} given for {path}")
        with np.errstate(over="ignore", invalid="ignore"):  # measured just below
            stored = [(w.astype(dtype), b.astype(dtype)) for w, b in layers]
            change = action_change(layers, stored, meta) if dtype != "float32" else 0.0
        if not change <= tolerance:  # NaN too: a weight dtype cannot hold
            raise ValueError(
                f"{framework} seed {meta['seed']}: stored as {dtype}, its action moves "
                f"by {change:.3g} (tolerance {tolerance:g}); pack with dtype='float32'"
            )
        held[meta["seed"]] = (layers, meta, change)
    seeds = sorted(held)
    shapes = {str([w.shape for w, _ in held[s][0]]) for s in seeds}
    if len(shapes) > 1:
        raise ValueError(f"{path}: one framework's models must share a network, got {shapes}")
    arrays: dict[str, np.ndarray] = {"seeds": np.array(seeds, np.int64)}
    keys = [*(numpy_actor.trunk_keys(i) for i in range(len(held[seeds[0]][0]) - 1))]
    keys.append(numpy_actor.HEAD_KEYS)
    for index, (w_key, b_key) in enumerate(keys):
        arrays[w_key] = np.stack([held[s][0][index][0] for s in seeds]).astype(dtype)
        arrays[b_key] = np.stack([held[s][0][index][1] for s in seeds]).astype(dtype)
    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "framework": framework,
        "dtype": dtype,
        "max_action_change": max(held[s][2] for s in seeds),
        "action_changes": [held[s][2] for s in seeds],
        "models": [held[s][1] for s in seeds],
    }
    arrays[numpy_actor.META_KEY] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    os.makedirs(packed_dir, exist_ok=True)
    export.atomic_write(path, lambda stream: np.savez_compressed(stream, **arrays))
    return path


def read_header(path: str | os.PathLike) -> dict:
    """The header of one packed framework file (format, framework, dtype, the action changes
    float16 made, each model's meta), checked as `read_packed` checks it."""
    return _read(path)[0]


def read_packed(path: str | os.PathLike) -> tuple[list[dict], list[list[tuple]]]:
    """One packed framework file: (each model's meta, each model's [(w, b), ...] in float32).

    Raises FileNotFoundError for a missing file and ValueError naming the file for anything
    malformed (not an npz, missing entries, a meta that disagrees with the arrays)."""
    header, models = _read(path)
    return header["models"], models


def _read(path: str | os.PathLike) -> tuple[dict, list[list[tuple]]]:
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"packed actors not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except Exception as error:  # pickle refusal, bad zip, torn member
        raise ValueError(f"packed actors {path} are not a readable .npz file: {error}") from error
    required = ("seeds", numpy_actor.META_KEY, *numpy_actor.HEAD_KEYS, *numpy_actor.trunk_keys(0))
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ValueError(f"packed actors {path} lack the entries {missing}")
    try:
        meta = json.loads(arrays.pop(numpy_actor.META_KEY).tobytes().decode("utf-8"))
        framework, dtype, metas = meta["framework"], meta["dtype"], list(meta["models"])
    except (ValueError, UnicodeDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"packed actors {path}: 'meta' is not a packed-actors header") from error
    if meta.get("format") != FORMAT or meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"packed actors {path} are format {meta.get('format')!r} version "
            f"{meta.get('format_version')!r}; this reads {FORMAT!r} version {FORMAT_VERSION}"
        )
    expected = f"{framework}.npz"
    if os.path.basename(path) != expected:
        raise ValueError(
            f"packed actors {path} hold framework {framework!r} (expected a file named {expected})"
        )
    changes = meta.get("action_changes")
    if dtype not in DTYPES or not isinstance(changes, list) or len(changes) != len(metas):
        raise ValueError(
            f"packed actors {path}: the header needs a dtype in {list(DTYPES)} and one action "
            "change per model"
        )
    seeds = arrays.pop("seeds")
    if [m.get("seed") for m in metas] != seeds.tolist():
        raise ValueError(f"packed actors {path}: the models' metas do not follow 'seeds'")
    n_layers = 1 + sum(1 for i in range(len(arrays)) if numpy_actor.trunk_keys(i)[0] in arrays)
    keys = [*(numpy_actor.trunk_keys(i) for i in range(n_layers - 1)), numpy_actor.HEAD_KEYS]
    if set(arrays) != {k for pair in keys for k in pair}:
        raise ValueError(f"packed actors {path} have unexpected entries {sorted(arrays)}")
    for key, value in arrays.items():
        if value.dtype != np.dtype(dtype) or value.shape[0] != len(seeds):
            raise ValueError(
                f"packed actors {path}: {key} is {value.dtype} {value.shape}; the header says "
                f"{dtype} with {len(seeds)} models"
            )
    models = []
    for m, model_meta in enumerate(metas):
        layers = [
            (arrays[w][m].astype(np.float32), arrays[b][m].astype(np.float32)) for w, b in keys
        ]
        where = f"{path} (seed {model_meta.get('seed')})"
        numpy_actor.check_layers(where, layers[:-1], layers[-1], model_meta)
        models.append(layers)
    return meta, models


def packed_models(folder: str | os.PathLike) -> dict[str, list[tuple[list[tuple], dict]]]:
    """A packed folder read and checked as `export.exported_models` reads an export:
    framework -> [([(w, b), ...] in float32, meta), ...] in seed order."""
    out = {}
    for framework in packed_frameworks(folder):
        metas, models = read_packed(os.path.join(os.fspath(folder), f"{framework}.npz"))
        out[framework] = list(zip(models, metas, strict=True))
    return out


def unpack_actors(packed_dir: str | os.PathLike, out_dir: str | os.PathLike) -> list[str]:
    """Write the per-model export of a packed folder (float32 files with each model's own meta,
    and numpy_actor.py), for a numpy-only controller; returns the written paths."""
    from mjxgrasp.evaluate import export

    frameworks = packed_frameworks(packed_dir)
    if not frameworks:
        raise ValueError(f"no packed actors (<framework>.npz) in {os.fspath(packed_dir)}")
    paths: list[str] = []
    for framework in frameworks:
        metas, models = read_packed(os.path.join(os.fspath(packed_dir), f"{framework}.npz"))
        seeds = [m["seed"] for m in metas]
        for model_meta, layers in zip(metas, models, strict=True):
            params = {
                "trunk": [{"w": w[None], "b": b[None]} for w, b in layers[:-1]],
                "head": {"w": layers[-1][0][None], "b": layers[-1][1][None]},
            }
            extra = {k: v for k, v in model_meta.items() if k not in export.RESERVED_META}
            written = export.export_actors(
                {framework: (np.array([model_meta["seed"]]), params)},
                out_dir,
                extra,
                keep_seeds={framework: seeds},
            )
            paths += written[:-1]
    return [*paths, written[-1]]


def main(argv: list[str] | None = None) -> list[str]:
    """Command line: pack an export (or, with --unpack, unpack a packed folder)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("source", help="export folder (or, with --unpack, packed folder)")
    parser.add_argument("out", help="folder to write into")
    parser.add_argument("--dtype", choices=DTYPES, default="float16")
    parser.add_argument("--unpack", action="store_true", help="write per-model files again")
    args = parser.parse_args(argv)
    if args.unpack:
        paths = unpack_actors(args.source, args.out)
        print(f"wrote {len(paths) - 1} actors and numpy_actor.py to {args.out}")
    else:
        paths = pack_actors(args.source, args.out, args.dtype)
        print(f"packed {len(paths)} frameworks ({args.dtype}) into {args.out}")
    return paths


if __name__ == "__main__":
    main()
