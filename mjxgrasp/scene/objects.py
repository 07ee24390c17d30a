"""Object parameters: a pytree of per-env arrays and the rigid-body figures derived from them.

Sizes are full extents (SPEC 2, paper_test_cases.csv dimension_1..3):
- box (type 0):      size = (x, y, z) full edge lengths, z is the height;
- cylinder (type 1): size = (radius, height, 0), axis along world z when upright;
- sphere (type 2):   size = (radius, 0, 0).
Unused size entries are ignored (kept for a fixed shape).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.constants import BOX, CYLINDER, INERTIA_SCALE


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ObjectParams:
    """Per-env object figures, each with a leading batch axis (or none for one env).

    type: int32 (0 box, 1 cylinder, 2 sphere); size: (3,) full extents (see module doc);
    mass: kg; inertia_scale: factor on the solid-body inertia (public simulator: 10).
    """

    type: jax.Array
    size: jax.Array
    mass: jax.Array
    inertia_scale: jax.Array


def make_object_params(
    type: jax.Array | np.ndarray | int,
    size: jax.Array | np.ndarray,
    mass: jax.Array | np.ndarray | float,
    inertia_scale: jax.Array | np.ndarray | float = INERTIA_SCALE,
) -> ObjectParams:
    """Build ObjectParams from array-likes, broadcasting mass/inertia_scale to the batch."""
    size = jnp.asarray(size, jnp.float32)
    if size.shape[-1:] != (3,):
        raise ValueError(f"size must have a trailing axis of 3, got shape {size.shape}")
    batch = size.shape[:-1]
    t = jnp.broadcast_to(jnp.asarray(type, jnp.int32), batch)
    m = jnp.broadcast_to(jnp.asarray(mass, jnp.float32), batch)
    s = jnp.broadcast_to(jnp.asarray(inertia_scale, jnp.float32), batch)
    return ObjectParams(type=t, size=size, mass=m, inertia_scale=s)


def object_height(object_type, size):
    """Full height of an upright object (box z, cylinder height, sphere diameter) from its type
    and full extents (..., 3); numpy in, numpy out; jax in, jax out."""
    xp = jnp if isinstance(size, jax.Array) or isinstance(object_type, jax.Array) else np
    size = xp.asarray(size)
    object_type = xp.asarray(object_type)
    return xp.where(
        object_type == BOX,
        size[..., 2],
        xp.where(object_type == CYLINDER, size[..., 1], 2.0 * size[..., 0]),
    )


def geom_size(obj: ObjectParams) -> jax.Array:
    """MuJoCo geom_size (half extents / radius, half-height / radius) of the object geom."""
    s = obj.size
    box = 0.5 * s
    cyl = jnp.stack([s[..., 0], 0.5 * s[..., 1], jnp.zeros_like(s[..., 0])], -1)
    sph = jnp.stack([s[..., 0], jnp.zeros_like(s[..., 0]), jnp.zeros_like(s[..., 0])], -1)
    return jnp.where(
        (obj.type == BOX)[..., None], box, jnp.where((obj.type == CYLINDER)[..., None], cyl, sph)
    )


def geom_aabb(obj: ObjectParams) -> jax.Array:
    """MuJoCo geom_aabb of the object geom in its own frame: (centre 0, half extents), (..., 6)."""
    size = geom_size(obj)
    r = size[..., 0]
    cyl = jnp.stack([r, r, size[..., 1]], -1)
    sph = jnp.stack([r, r, r], -1)
    half = jnp.where(
        (obj.type == BOX)[..., None], size, jnp.where((obj.type == CYLINDER)[..., None], cyl, sph)
    )
    return jnp.concatenate([jnp.zeros_like(half), half], -1)


def geom_rbound(obj: ObjectParams) -> jax.Array:
    """Bounding-sphere radius of the object geom about its centre (MuJoCo geom_rbound)."""
    g = geom_size(obj)
    box = jnp.linalg.norm(g, axis=-1)
    cyl = jnp.sqrt(g[..., 0] ** 2 + g[..., 1] ** 2)
    return jnp.where(obj.type == BOX, box, jnp.where(obj.type == CYLINDER, cyl, g[..., 0]))


def inertia(obj: ObjectParams) -> jax.Array:
    """Principal inertia (3,) about the centre of mass: solid body formula times inertia_scale."""
    s, m = obj.size, obj.mass
    x, y, z = s[..., 0], s[..., 1], s[..., 2]
    box = jnp.stack([y**2 + z**2, x**2 + z**2, x**2 + y**2], -1) * (m / 12.0)[..., None]
    r, h = s[..., 0], s[..., 1]
    ixy = m * (3 * r**2 + h**2) / 12.0
    cyl = jnp.stack([ixy, ixy, 0.5 * m * r**2], -1)
    sph = jnp.broadcast_to((0.4 * m * r**2)[..., None], s.shape)
    i = jnp.where(
        (obj.type == BOX)[..., None], box, jnp.where((obj.type == CYLINDER)[..., None], cyl, sph)
    )
    return i * obj.inertia_scale[..., None]
