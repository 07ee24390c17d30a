"""Run one exported SAC grasp-refinement actor with numpy alone (no JAX, no mjxgrasp).

A robot controller needs two files: this module (copy it as is; it imports only numpy, json and
os) and one exported model, ``<framework>/seed_NNN.npz`` written by
``mjxgrasp.evaluate.export.export_actors``::

    from numpy_actor import NumpyActor

    actor = NumpyActor.load("epsdelta-full/seed_000.npz")
    print(actor.meta["obs_size"], actor.meta["observation"])  # what the policy expects
    action = actor.act(obs)  # obs (obs_size,) or (batch, obs_size) -> (9,) or (batch, 9) in [-1, 1]

The action is the deterministic policy ``tanh(mean)`` of the trained Gaussian (no sampling), at
the control rate the model was trained with (``meta["env"]["control_hz"]`` when the export came
from a run). ``meta`` also carries the observation layout and scaling bounds, and the action layout
and per-step scales, so a controller can build the same [0, 1]-scaled input the simulator gave.

File format (plain arrays, readable with ``np.load(path, allow_pickle=False)``): ``trunk_<i>_w``
(in, out) and ``trunk_<i>_b`` (out,) for the ReLU trunk layers i = 0, 1, ..., ``head_w``
(hidden, 2 * act) and ``head_b`` (2 * act,) for the fused [mean, log_std] head, and ``meta``: the
UTF-8 JSON of the metadata dict as a uint8 array.
"""

from __future__ import annotations

import json
import os

import numpy as np

FORMAT_VERSION = 1
META_KEY = "meta"
HEAD_KEYS = ("head_w", "head_b")


def trunk_keys(layer: int) -> tuple[str, str]:
    """The (weight, bias) entry names of trunk layer `layer`."""
    return f"trunk_{layer}_w", f"trunk_{layer}_b"


def read_model_file(
    path: str | os.PathLike,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], tuple[np.ndarray, np.ndarray], dict]:
    """Read and check one exported model: (trunk [(w, b), ...], head (w, b), meta).

    Raises FileNotFoundError for a missing file and ValueError naming the file and the problem for
    anything malformed (not an npz, missing entries, wrong dtypes, layer sizes that do not chain,
    meta disagreeing with the arrays).
    """
    path = os.fspath(path)
    arrays = _read_arrays(path)
    names = set(arrays)
    missing = [k for k in (META_KEY, *HEAD_KEYS, *trunk_keys(0)) if k not in names]
    if missing:
        raise ValueError(f"exported actor {path} lacks the entries {missing} (has {sorted(names)})")
    raw = arrays[META_KEY]
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise ValueError(f"exported actor {path}: 'meta' must be a 1-d uint8 array of JSON bytes")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (ValueError, UnicodeDecodeError) as error:
        raise ValueError(f"exported actor {path}: entry 'meta' is not UTF-8 JSON") from error
    if not isinstance(meta, dict):
        raise ValueError(f"exported actor {path}: 'meta' must hold a JSON object")
    trunk = []
    while trunk_keys(len(trunk))[0] in names:
        w_key, b_key = trunk_keys(len(trunk))
        if b_key not in names:
            raise ValueError(f"exported actor {path} has {w_key!r} but no {b_key!r}")
        trunk.append((arrays[w_key], arrays[b_key]))
    head = (arrays["head_w"], arrays["head_b"])
    known = {META_KEY, *HEAD_KEYS, *(k for i in range(len(trunk)) for k in trunk_keys(i))}
    if names - known:
        raise ValueError(
            f"exported actor {path} has unexpected entries {sorted(names - known)} "
            "(trunk layers must be numbered 0..n-1 without gaps)"
        )
    check_layers(path, trunk, head, meta)
    return trunk, head, meta


def _read_arrays(path: str) -> dict[str, np.ndarray]:
    """Every entry of the .npz at `path`, read eagerly so a torn file fails here, not later."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"exported actor not found: {path}")
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as error:  # pickle refusal, bad zip: not a model file
        raise ValueError(f"exported actor {path} is not a readable .npz file: {error}") from error
    if not hasattr(data, "files"):
        raise ValueError(f"exported actor {path} is a single .npy array, not an .npz archive")
    with data:
        try:
            return {name: data[name] for name in data.files}
        except Exception as error:  # a torn member: zip, zlib or format errors alike
            raise ValueError(f"exported actor {path} is damaged: {error}") from error


def check_layers(path: str, trunk: list, head: tuple, meta: dict) -> None:
    """ValueError naming `path` unless the layers are float32, chain, and agree with `meta`."""
    size = None
    for index, (w, b) in enumerate([*trunk, head]):
        name = "head" if index == len(trunk) else f"trunk_{index}"
        if w.dtype != np.float32 or b.dtype != np.float32:
            raise ValueError(
                f"exported actor {path}: {name} must be float32, got {w.dtype} and {b.dtype}"
            )
        if w.ndim != 2 or b.shape != (w.shape[1],):
            raise ValueError(
                f"exported actor {path}: {name} has weight {w.shape} and bias {b.shape}; "
                "expected (in, out) and (out,)"
            )
        if size is not None and w.shape[0] != size:
            raise ValueError(
                f"exported actor {path}: {name} takes {w.shape[0]} inputs but the layer before "
                f"gives {size}"
            )
        size = w.shape[1]
    if size % 2:
        raise ValueError(f"exported actor {path}: head gives {size} values, not [mean, log_std]")
    expected = {
        "obs_size": int(trunk[0][0].shape[0]),
        "act_size": size // 2,
        "hidden": [int(w.shape[1]) for w, _ in trunk],
    }
    for key, value in expected.items():
        if meta.get(key) != value:
            raise ValueError(
                f"exported actor {path}: meta[{key!r}] is {meta.get(key)!r} but the arrays "
                f"give {value!r}"
            )


class NumpyActor:
    """The deterministic SAC policy ``tanh(mean)`` of one exported actor, in float32 numpy."""

    def __init__(
        self,
        trunk: list[tuple[np.ndarray, np.ndarray]],
        head: tuple[np.ndarray, np.ndarray],
        meta: dict,
    ) -> None:
        check_layers("<arrays>", trunk, head, meta)
        self.trunk = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in trunk]
        self.head = tuple(np.asarray(x, np.float32) for x in head)
        self.meta = dict(meta)

    @classmethod
    def load(cls, path: str | os.PathLike) -> NumpyActor:
        """Load an exported ``seed_NNN.npz`` (see the module docstring for the format)."""
        trunk, head, meta = read_model_file(path)
        return cls(trunk, head, meta)

    @property
    def obs_size(self) -> int:
        return int(self.trunk[0][0].shape[0])

    @property
    def act_size(self) -> int:
        return int(self.head[0].shape[1]) // 2

    def mean_log_std(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unclamped (mean, log_std) of the pre-tanh Gaussian, as the trained network gives them."""
        x = np.asarray(obs, dtype=np.float32)
        if x.ndim not in (1, 2) or x.shape[-1] != self.obs_size:
            raise ValueError(
                f"obs must have shape ({self.obs_size},) or (batch, {self.obs_size}) for this "
                f"actor ({self.meta.get('framework', '?')}, obs_size={self.obs_size}), "
                f"got {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("obs must be finite (it holds NaN or inf)")
        h = x
        for w, b in self.trunk:
            h = np.maximum(h @ w + b, np.float32(0.0))
        out = h @ self.head[0] + self.head[1]
        return out[..., : self.act_size], out[..., self.act_size :]

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Action tanh(mean) in [-1, 1]: shape (act_size,) for obs (obs_size,), else (batch, act_size)."""
        mean, _ = self.mean_log_std(obs)
        return np.tanh(mean)
