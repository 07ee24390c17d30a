"""Grasp cases: object + wrist error, the training sampler, the seeded test suite and its CSV format.

A case is one (object, wrist error) pair, thesis section 4.2.2-4.2.3 and SPEC sections 2 and 6. Cases are
a pytree dataclass of arrays, so one case or a batch of them (leading axis) goes straight into jitted code.
The CSV format is the one of the study's own `paper_test_cases.csv`:

    object_type, trans_l2_error, rot_l2_error, wrist_x, wrist_y, wrist_z,
    wrist_roll, wrist_pitch, wrist_yaw, dimension_1, dimension_2, dimension_3, mass, inertia_scaling_factor

with object_type in {box, cylinder, sphere}; dimensions (m): box x, y, z (full lengths), cylinder radius,
height, 0; sphere radius, 0, 0; wrist error in the TCP frame (m, rad); mass in kg.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp import constants
from mjxgrasp.constants import (
    BOX,
    CYLINDER,
    MIN_GROUND_CLEARANCE,
    OBJECT_TYPES,
    PALM_WIDTH,
    SPHERE,
)
from mjxgrasp.scene.objects import ObjectParams, object_height

CSV_COLUMNS: tuple[str, ...] = (
    "object_type",
    "trans_l2_error",
    "rot_l2_error",
    "wrist_x",
    "wrist_y",
    "wrist_z",
    "wrist_roll",
    "wrist_pitch",
    "wrist_yaw",
    "dimension_1",
    "dimension_2",
    "dimension_3",
    "mass",
    "inertia_scaling_factor",
)


WRIST_COLUMNS: tuple[str, ...] = CSV_COLUMNS[3:9]


@dataclasses.dataclass(frozen=True)
class SamplingRanges:
    """Uniform training ranges of thesis table 4.3 and section 4.2.2 (lengths in m, angles in rad)."""

    mass: tuple[float, float] = constants.MASS_RANGE
    box_side: tuple[float, float] = constants.BOX_SIDE_RANGE
    height: tuple[float, float] = constants.HEIGHT_RANGE
    cylinder_radius: tuple[float, float] = constants.CYLINDER_RADIUS_RANGE
    sphere_radius: tuple[float, float] = constants.SPHERE_RADIUS_RANGE
    max_translation_error: float = 0.05
    max_rotation_error: float = math.radians(10.0)
    inertia_scale: float = constants.INERTIA_SCALE


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GraspCase:
    """One grasp case, or a batch of them along a leading axis.

    object_type: int32 (0 box, 1 cylinder, 2 sphere). dims: (3,) as in the CSV. mass: kg.
    inertia_scale: factor on the object's inertia (the public simulator used 10). wrist_error: (6,)
    (x, y, z, roll, pitch, yaw) in the TCP frame. trans_l2_error / rot_l2_error: the case's nominal norms.
    """

    object_type: jax.Array
    dims: jax.Array
    mass: jax.Array
    inertia_scale: jax.Array
    wrist_error: jax.Array
    trans_l2_error: jax.Array
    rot_l2_error: jax.Array

    @property
    def num_cases(self) -> int:
        """Number of cases along the leading axis (1 for an unbatched case)."""
        shape = np.shape(self.object_type)
        return int(shape[0]) if shape else 1

    def replace_error(self, wrist_error) -> GraspCase:
        """The same objects with another wrist error (norms recomputed)."""
        xp = jnp if isinstance(wrist_error, jax.Array) else np
        return dataclasses.replace(
            self,
            wrist_error=wrist_error,
            trans_l2_error=xp.linalg.norm(wrist_error[..., :3], axis=-1),
            rot_l2_error=xp.linalg.norm(wrist_error[..., 3:], axis=-1),
        )

    def take(self, index) -> GraspCase:
        """Cases at `index` (an int, slice or index array) along the leading axis."""
        return jax.tree_util.tree_map(lambda x: x[index], self)


def _uniform(key: jax.Array, low: float, high: float, shape=()) -> jax.Array:
    return jax.random.uniform(key, shape, minval=low, maxval=high)


def sample_object(
    key: jax.Array, ranges: SamplingRanges = SamplingRanges(), object_type=None
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Draw (object_type, dims, mass) uniformly from the training ranges; jit-able.

    object_type: None draws the type uniformly from the three; an int or int array fixes it.
    """
    key_type, key_side, key_height, key_radius, key_sphere, key_mass = jax.random.split(key, 6)
    if object_type is None:
        object_type = jax.random.randint(key_type, (), 0, len(OBJECT_TYPES))
    object_type = jnp.asarray(object_type, jnp.int32)
    sides = _uniform(key_side, *ranges.box_side, shape=(2,))
    height = _uniform(key_height, *ranges.height)
    radius = _uniform(key_radius, *ranges.cylinder_radius)
    sphere_radius = _uniform(key_sphere, *ranges.sphere_radius)
    zero = jnp.zeros_like(height)
    box_dims = jnp.stack([sides[0], sides[1], height])
    cylinder_dims = jnp.stack([radius, height, zero])
    sphere_dims = jnp.stack([sphere_radius, zero, zero])
    dims = jnp.select(
        [object_type == BOX, object_type == CYLINDER], [box_dims, cylinder_dims], sphere_dims
    )
    mass = _uniform(key_mass, *ranges.mass)
    return object_type, dims, mass


def sample_training_case(
    key: jax.Array, ranges: SamplingRanges = SamplingRanges(), object_type=None
) -> GraspCase:
    """A training case: object from table 4.3, each wrist-error component uniform in its range."""
    key_object, key_trans, key_rot = jax.random.split(key, 3)
    object_type, dims, mass = sample_object(key_object, ranges, object_type)
    trans = _uniform(key_trans, -ranges.max_translation_error, ranges.max_translation_error, (3,))
    rot = _uniform(key_rot, -ranges.max_rotation_error, ranges.max_rotation_error, (3,))
    return GraspCase(
        object_type=object_type,
        dims=dims,
        mass=mass,
        inertia_scale=jnp.asarray(ranges.inertia_scale, mass.dtype),
        wrist_error=jnp.concatenate([trans, rot]),
        trans_l2_error=jnp.linalg.norm(trans),
        rot_l2_error=jnp.linalg.norm(rot),
    )


def sample_objects(
    key: jax.Array, types, ranges: SamplingRanges = SamplingRanges()
) -> ObjectParams:
    """Objects of the given per-slot types (B,), drawn as the training cases draw them (the same
    ranges, `[env.ranges]` of the config); for the physics tests and benchmarks."""
    types = jnp.asarray(types, jnp.int32)
    keys = jax.random.split(key, types.shape[0])
    object_type, dims, mass = jax.vmap(lambda k, t: sample_object(k, ranges, t))(keys, types)
    inertia_scale = jnp.full(types.shape, ranges.inertia_scale, jnp.float32)
    return ObjectParams(type=object_type, size=dims, mass=mass, inertia_scale=inertia_scale)


def ground_clearance(height, error_y):
    """SPEC section 2's ground test: object_height / 2 - e_y - 0.084 / 2 (must be >= 0.02 m).

    e_y is the TCP-frame y error, which points down in the world at the ground-truth orientation.
    """
    return 0.5 * height - error_y - 0.5 * PALM_WIDTH


# ----------------------------------------------------------------------------------------------
# The seeded test-suite generator (SPEC section 6, thesis table 4.4), in numpy: it runs once.


def _error_with_norm(rng: np.random.Generator, norm: float, limit: float) -> np.ndarray:
    """A 3-vector of L2 norm `norm`: x, z uniform in [0, +/-norm] clipped to +/-limit, y completes it.

    y is redrawn (with x and z) while it would be imaginary or beyond the limit, as the study did.
    """
    if norm == 0.0:
        return np.zeros(3)
    if norm > math.sqrt(3.0) * limit + 1e-12:
        raise ValueError(f"error norm {norm} cannot be reached with components within +/-{limit}")
    for _ in range(100_000):
        x, z = (
            np.clip(rng.uniform(0.0, norm) * rng.choice((-1.0, 1.0)), -limit, limit) for _ in "xz"
        )
        rest = norm**2 - x**2 - z**2
        if rest < 0.0:
            continue
        y = math.sqrt(rest) * rng.choice((-1.0, 1.0))
        if abs(y) <= limit:
            return np.array([x, y, z])
    raise RuntimeError(f"could not draw an error of norm {norm} within +/-{limit}")


TRANSLATION_CASES_M: tuple[float, ...] = tuple(0.01 * i for i in range(8))
ROTATION_CASES_RAD: tuple[float, ...] = tuple(math.radians(2.0 * i) for i in range(8))
CASE_LETTERS: tuple[str, ...] = tuple("ABCDEFGH")


def generate_test_suite(
    seed: int = 0, objects_per_type: int = 10, ranges: SamplingRanges = SamplingRanges()
) -> GraspCase:
    """The study's test design: objects_per_type objects of each type x the 8 wrist-error cases A-H.

    Rows are ordered by object type (sphere, cylinder, box as in the paper's file), then object, then case.
    Every object's 8 cases share the object. Translation errors that would drive the hand into the ground
    are redrawn (`ground_clearance`), as in the paper's own cases. Deterministic in `seed`.
    """
    if objects_per_type < 1:
        raise ValueError(f"objects_per_type must be >= 1, got {objects_per_type}")
    rng = np.random.default_rng(seed)
    rows = []
    for object_type in (SPHERE, CYLINDER, BOX):
        for _ in range(objects_per_type):
            mass = rng.uniform(*ranges.mass)
            if object_type == BOX:
                dims = [rng.uniform(*ranges.box_side), rng.uniform(*ranges.box_side)]
                dims.append(rng.uniform(*ranges.height))
            elif object_type == CYLINDER:
                dims = [rng.uniform(*ranges.cylinder_radius), rng.uniform(*ranges.height), 0.0]
            else:
                dims = [rng.uniform(*ranges.sphere_radius), 0.0, 0.0]
            height = float(object_height(object_type, np.array(dims)))
            for trans_norm, rot_norm in zip(TRANSLATION_CASES_M, ROTATION_CASES_RAD, strict=True):
                for _ in range(10_000):
                    trans = _error_with_norm(rng, trans_norm, ranges.max_translation_error)
                    if ground_clearance(height, trans[1]) >= MIN_GROUND_CLEARANCE:
                        break
                else:
                    raise RuntimeError(f"no error of norm {trans_norm} clears the ground")
                rot = _error_with_norm(rng, rot_norm, ranges.max_rotation_error)
                rows.append((object_type, dims, mass, trans, rot, trans_norm, rot_norm))
    return GraspCase(
        object_type=np.array([r[0] for r in rows], np.int32),
        dims=np.array([r[1] for r in rows], np.float64),
        mass=np.array([r[2] for r in rows], np.float64),
        inertia_scale=np.full(len(rows), ranges.inertia_scale),
        wrist_error=np.array([np.concatenate([r[3], r[4]]) for r in rows], np.float64),
        trans_l2_error=np.array([r[5] for r in rows], np.float64),
        rot_l2_error=np.array([r[6] for r in rows], np.float64),
    )


def case_letter(trans_l2_error) -> np.ndarray:
    """Wrist-error case letter A-H from the translation norm (0, 1, ..., 7 cm)."""
    index = np.clip(np.rint(np.asarray(trans_l2_error, np.float64) / 0.01).astype(int), 0, 7)
    return np.array(CASE_LETTERS)[index]


# ----------------------------------------------------------------------------------------------
# CSV reading and writing.


class CaseFileError(ValueError):
    """A malformed case file; the message names the file, row and column."""


def _cell(path: str, row_number: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CaseFileError(
            f"{path}: row {row_number}, column '{column}': expected a number, got {text!r}"
        ) from None
    if not math.isfinite(value):
        raise CaseFileError(
            f"{path}: row {row_number}, column '{column}': value {text} is not finite"
        )
    return value


def load_cases(path: str | os.PathLike) -> GraspCase:
    """Read a case file in the format of `paper_test_cases.csv` (numpy arrays, one row per case).

    Raises CaseFileError naming the row (1 = first data row) and the column for any malformed cell, and
    FileNotFoundError for a missing file.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"case file not found: {path}")
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        header = reader.fieldnames or []
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise CaseFileError(
                f"{path}: missing column(s) {missing}; the header must contain {list(CSV_COLUMNS)}"
            )
        types, dims, mass, scale, error, trans, rot = [], [], [], [], [], [], []
        for row_number, row in enumerate(reader, start=1):
            if None in row or any(row[c] is None for c in CSV_COLUMNS):
                raise CaseFileError(
                    f"{path}: row {row_number}: expected {len(header)} cells, got a different count"
                )
            name = row["object_type"].strip()
            if name not in OBJECT_TYPES:
                raise CaseFileError(
                    f"{path}: row {row_number}, column 'object_type': {name!r} is not one of "
                    f"{list(OBJECT_TYPES)}"
                )
            values = {c: _cell(path, row_number, c, row[c]) for c in CSV_COLUMNS[1:]}
            object_type = OBJECT_TYPES.index(name)
            needed = {BOX: 3, CYLINDER: 2, SPHERE: 1}[object_type]
            for i in range(needed):
                column = f"dimension_{i + 1}"
                if values[column] <= 0.0:
                    raise CaseFileError(
                        f"{path}: row {row_number}, column '{column}': a {name} needs a positive "
                        f"size here, got {values[column]}"
                    )
            for column in ("mass", "inertia_scaling_factor"):
                if values[column] <= 0.0:
                    raise CaseFileError(
                        f"{path}: row {row_number}, column '{column}': must be positive, "
                        f"got {values[column]}"
                    )
            types.append(object_type)
            dims.append([values[f"dimension_{i}"] for i in (1, 2, 3)])
            mass.append(values["mass"])
            scale.append(values["inertia_scaling_factor"])
            error.append([values[c] for c in WRIST_COLUMNS])
            trans.append(values["trans_l2_error"])
            rot.append(values["rot_l2_error"])
    if not types:
        raise CaseFileError(f"{path}: no cases (the file has a header but no rows)")
    return GraspCase(
        object_type=np.array(types, np.int32),
        dims=np.array(dims, np.float64),
        mass=np.array(mass, np.float64),
        inertia_scale=np.array(scale, np.float64),
        wrist_error=np.array(error, np.float64),
        trans_l2_error=np.array(trans, np.float64),
        rot_l2_error=np.array(rot, np.float64),
    )


def cases_from_columns(columns: dict[str, np.ndarray]) -> GraspCase:
    """Cases from arrays keyed by CSV_COLUMNS (object_type as names), as a cases table of
    eval.py holds them: the inverse of `case_rows` by column."""
    return GraspCase(
        object_type=np.array(
            [OBJECT_TYPES.index(str(n)) for n in columns["object_type"]], np.int32
        ),
        dims=np.stack([columns[f"dimension_{i}"] for i in (1, 2, 3)], -1).astype(np.float64),
        mass=np.asarray(columns["mass"], np.float64),
        inertia_scale=np.asarray(columns["inertia_scaling_factor"], np.float64),
        wrist_error=np.stack([columns[c] for c in WRIST_COLUMNS], -1).astype(np.float64),
        trans_l2_error=np.asarray(columns["trans_l2_error"], np.float64),
        rot_l2_error=np.asarray(columns["rot_l2_error"], np.float64),
    )


def case_rows(cases: GraspCase) -> list[dict[str, object]]:
    """The cases as CSV rows (dicts keyed by CSV_COLUMNS)."""
    arrays = jax.tree_util.tree_map(np.asarray, cases)
    rows = []
    for i in range(arrays.num_cases):
        error = arrays.wrist_error[i]
        dims = arrays.dims[i]
        rows.append(
            {
                "object_type": OBJECT_TYPES[int(arrays.object_type[i])],
                "trans_l2_error": float(arrays.trans_l2_error[i]),
                "rot_l2_error": float(arrays.rot_l2_error[i]),
                "wrist_x": float(error[0]),
                "wrist_y": float(error[1]),
                "wrist_z": float(error[2]),
                "wrist_roll": float(error[3]),
                "wrist_pitch": float(error[4]),
                "wrist_yaw": float(error[5]),
                "dimension_1": float(dims[0]),
                "dimension_2": float(dims[1]),
                "dimension_3": float(dims[2]),
                "mass": float(arrays.mass[i]),
                "inertia_scaling_factor": float(arrays.inertia_scale[i]),
            }
        )
    return rows


def save_cases(path: str | os.PathLike, cases: GraspCase) -> None:
    """Write cases in the format of `paper_test_cases.csv` (atomically: temp file, then rename)."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    temporary = path + ".tmp"
    with open(temporary, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(CSV_COLUMNS))
        writer.writeheader()
        writer.writerows(case_rows(cases))
    os.replace(temporary, path)


def to_jax(cases: GraspCase, dtype=jnp.float32) -> GraspCase:
    """Numpy cases as JAX arrays (floats in `dtype`, object_type int32)."""
    return GraspCase(
        object_type=jnp.asarray(cases.object_type, jnp.int32),
        dims=jnp.asarray(cases.dims, dtype),
        mass=jnp.asarray(cases.mass, dtype),
        inertia_scale=jnp.asarray(cases.inertia_scale, dtype),
        wrist_error=jnp.asarray(cases.wrist_error, dtype),
        trans_l2_error=jnp.asarray(cases.trans_l2_error, dtype),
        rot_l2_error=jnp.asarray(cases.rot_l2_error, dtype),
    )


# ----------------------------------------------------------------------------------------------
# Redrawing a knocked-over test case's wrist error (the public code's gen_valid_wrist_error_from_l2).

# the redraws' keys derive from this seed and the case's values only
REDRAW_SEED = 34


def case_keys(cases: GraspCase) -> jax.Array:
    """One key per case (B,) from the case's own values (type, dims, mass, inertia, wrist error,
    nominal norms as float32 bits), not its row: the same case gets the same redraws in any
    suite, at any position."""
    values = jnp.concatenate(
        [
            jnp.asarray(cases.object_type, jnp.float32)[:, None],
            jnp.asarray(cases.dims, jnp.float32),
            jnp.asarray(cases.mass, jnp.float32)[:, None],
            jnp.asarray(cases.inertia_scale, jnp.float32)[:, None],
            jnp.asarray(cases.wrist_error, jnp.float32),
            jnp.asarray(cases.trans_l2_error, jnp.float32)[:, None],
            jnp.asarray(cases.rot_l2_error, jnp.float32)[:, None],
        ],
        -1,
    )
    bits = jax.lax.bitcast_convert_type(values, jnp.uint32)

    def one(row):
        key, _ = jax.lax.scan(lambda k, b: (jax.random.fold_in(k, b), None), base, row)
        return key

    base = jax.random.key(REDRAW_SEED)
    return jax.vmap(one)(bits)


def _vectors_with_norm(key: jax.Array, norm: jax.Array, limit: float, count: int):
    """`count` candidate 3-vectors (B, count, 3) of L2 norm `norm` (B,): x, z uniform in
    [0, +/-norm] clipped to +/-limit, y of random sign completes the norm; and whether each is
    valid (y real and within +/-limit)."""
    key_u, key_s = jax.random.split(key)
    shape = norm.shape + (count,)
    u = jax.random.uniform(key_u, shape + (2,))
    signs = jnp.where(jax.random.bernoulli(key_s, 0.5, shape + (3,)), 1.0, -1.0)
    xz = jnp.clip(u * norm[:, None, None] * signs[..., :2], -limit, limit)
    rest = norm[:, None] ** 2 - jnp.sum(xz**2, -1)
    y = jnp.sqrt(jnp.maximum(rest, 0.0)) * signs[..., 2]
    ok = (rest >= 0.0) & (jnp.abs(y) <= limit)
    return jnp.stack([xz[..., 0], y, xz[..., 1]], -1), ok


def redraw_error(
    keys: jax.Array, cases: GraspCase, ranges: SamplingRanges = SamplingRanges(), count: int = 64
) -> jax.Array:
    """New wrist errors (B, 6) with each case's two nominal L2 norms on the same object, as the
    public code's gen_valid_wrist_error_from_l2: each vector's x, z uniform in [0, +/-norm]
    (clipped to the limit), y completing the norm within the limit, the translation clearing the
    ground (`ground_clearance`). The first valid of `count` candidates per case from its key
    (B,); a case with none keeps its own error (same norms). Jit-able."""
    trans_norm = jnp.asarray(cases.trans_l2_error, jnp.float32)
    rot_norm = jnp.asarray(cases.rot_l2_error, jnp.float32)

    def one(key):
        key_t, key_r = jax.random.split(key)
        return key_t, key_r

    key_t, key_r = jax.vmap(one)(keys)

    def draw(k, norm, limit):
        vectors, ok = jax.vmap(lambda kk, n: _vectors_with_norm(kk, n[None], limit, count))(k, norm)
        return vectors[:, 0], ok[:, 0]

    trans, trans_ok = draw(key_t, trans_norm, ranges.max_translation_error)
    rot, rot_ok = draw(key_r, rot_norm, ranges.max_rotation_error)
    height = object_height(jnp.asarray(cases.object_type), jnp.asarray(cases.dims, jnp.float32))
    trans_ok &= ground_clearance(height[:, None], trans[..., 1]) >= MIN_GROUND_CLEARANCE
    given = jnp.asarray(cases.wrist_error, jnp.float32)

    def first(vectors, ok, fallback):
        index = jnp.argmax(ok, axis=1)
        chosen = jnp.take_along_axis(vectors, index[:, None, None], 1)[:, 0]
        return jnp.where(jnp.any(ok, axis=1)[:, None], chosen, fallback)

    return jnp.concatenate(
        [first(trans, trans_ok, given[:, :3]), first(rot, rot_ok, given[:, 3:])], -1
    )
