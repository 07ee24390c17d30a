"""Atomic, pickle-free checkpoints of JAX pytrees as .npz files.

Leaves are stored under their tree paths; PRNG keys as their raw key data. Loading needs a
template pytree of the same structure (the freshly initialised training state), so nothing but
plain arrays is ever read from disk (`np.load(..., allow_pickle=False)`).
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

_KEY_PREFIX = "__key__/"
_META = "__meta__"
_TEMPORARY_PREFIX, _TEMPORARY_SUFFIX = ".ckpt-", ".npz"


class CheckpointError(RuntimeError):
    """A missing, unreadable or mismatching checkpoint; the message names the file and the problem."""


def _path_name(path) -> str:
    return jax.tree_util.keystr(path)


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def save_checkpoint(path: str | os.PathLike, tree: Any, meta: dict | None = None) -> None:
    """Write `tree` (and a JSON-serialisable `meta` dict) to `path` atomically.

    The file is written to a temporary file in the same folder, flushed and fsynced, then renamed
    over `path`, so a crash leaves either the old or the new checkpoint, never a torn one. The
    temporary files of writers killed mid-write (kill -9; gigabytes at the study's size) are
    removed once the new checkpoint is in place. The file gets the usual mode (0644 under umask
    022), not mkstemp's 0600.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for leaf_path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
        name = _path_name(leaf_path)
        if _is_key(leaf):
            arrays[_KEY_PREFIX + name] = np.asarray(jax.random.key_data(leaf))
        else:
            arrays[name] = np.asarray(leaf)
    arrays[_META] = np.frombuffer(json.dumps(meta or {}).encode(), dtype=np.uint8)
    handle, temporary = tempfile.mkstemp(
        prefix=_TEMPORARY_PREFIX, suffix=_TEMPORARY_SUFFIX, dir=directory
    )
    try:
        with os.fdopen(handle, "wb") as stream:
            np.savez(stream, **arrays)
            stream.flush()
            os.fsync(stream.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    remove_stale_temporaries(directory)


def remove_stale_temporaries(directory: str | os.PathLike) -> list[str]:
    """Delete the temporary files that killed checkpoint writers left in `directory`; returns
    their names. (A run folder has one writer, so none of them is still being written.)"""
    removed = []
    for name in os.listdir(directory):
        if name.startswith(_TEMPORARY_PREFIX) and name.endswith(_TEMPORARY_SUFFIX):
            try:
                os.unlink(os.path.join(directory, name))
                removed.append(name)
            except FileNotFoundError:
                pass
    return removed


def load_meta(path: str | os.PathLike) -> dict:
    """The meta dict of a checkpoint."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(bytes(data[_META]).decode())
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as error:
        raise CheckpointError(f"checkpoint {path} is unreadable: {error}") from error


def load_checkpoint(
    path: str | os.PathLike, template: Any, may_be_missing: Callable[[str], bool] | None = None
) -> tuple[Any, dict]:
    """Read a checkpoint into the structure of `template`; returns (tree, meta).

    Every leaf must be present with the template's shape and dtype; otherwise CheckpointError
    names the leaf, so a checkpoint of another configuration is never half-loaded. The one
    exception: a leaf whose name `may_be_missing` accepts (state added to the code after the
    checkpoint was written, whose value does not carry over) takes the template's value.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise CheckpointError(f"checkpoint not found: {path}")
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as error:
        raise CheckpointError(f"checkpoint {path} is unreadable: {error}") from error
    with data:
        meta = json.loads(bytes(data[_META]).decode()) if _META in data.files else {}
        out = []
        for leaf_path, leaf in leaves:
            name = _path_name(leaf_path)
            key_leaf = _is_key(leaf)
            stored = (_KEY_PREFIX + name) if key_leaf else name
            if stored not in data.files:
                if may_be_missing is not None and may_be_missing(name):
                    out.append(leaf)
                    continue
                raise CheckpointError(f"checkpoint {path} has no entry {name!r} (another config?)")
            value = data[stored]
            expected = jax.random.key_data(leaf) if key_leaf else leaf
            if (
                value.shape != tuple(np.shape(expected))
                or value.dtype != np.asarray(expected).dtype
            ):
                raise CheckpointError(
                    f"checkpoint {path}: {name!r} has shape {value.shape} {value.dtype}, "
                    f"expected {np.shape(expected)} {np.asarray(expected).dtype} (another config?)"
                )
            if key_leaf:
                impl = jax.random.key_impl(leaf)
                out.append(jax.random.wrap_key_data(jnp.asarray(value), impl=impl))
            else:
                out.append(jnp.asarray(value))
    return jax.tree_util.tree_unflatten(treedef, out), meta
