"""Contact frames, friction-cone edges and the force / torque / wrench primitives."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.metrics import _checks


def safe_norm(x: jax.Array, axis: int = -1, keepdims: bool = False) -> jax.Array:
    """Euclidean norm with a finite gradient at 0 (double-where)."""
    sq = jnp.sum(x * x, axis=axis, keepdims=keepdims)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def tangent_basis(normals: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Tangents (t1, t2) of each unit normal n (..., 3), same shape each; the contact readout's
    tangential force components use the same basis.

    ref = e_z if |n_z| < 0.9 else e_x; t1 = normalize(ref - (ref . n) n); t2 = n x t1.
    """
    dtype = normals.dtype
    ez = jnp.array([0.0, 0.0, 1.0], dtype)
    ex = jnp.array([1.0, 0.0, 0.0], dtype)
    ref = jnp.where((jnp.abs(normals[..., 2]) < 0.9)[..., None], ez, ex)
    t1 = ref - jnp.sum(ref * normals, -1, keepdims=True) * normals
    # never near 0: ref is the axis farther from n (|n . ref| < 0.9 for a unit n)
    t1 = t1 / jnp.maximum(jnp.linalg.norm(t1, axis=-1, keepdims=True), 1e-12)
    return t1, jnp.cross(normals, t1)


def contact_frames(normals: jax.Array) -> jax.Array:
    """R_i = [n_i t1_i t2_i] as columns, shape (C, 3, 3)."""
    t1, t2 = tangent_basis(normals)
    return jnp.stack([normals, t1, t2], axis=-1)


def _edges(normals: jax.Array, mu, num_edges: int) -> jax.Array:
    t1, t2 = tangent_basis(normals)
    phi = 2.0 * np.pi * np.arange(num_edges) / num_edges
    cphi = jnp.asarray(np.cos(phi), normals.dtype)
    sphi = jnp.asarray(np.sin(phi), normals.dtype)
    beta = jnp.arctan(jnp.asarray(mu, normals.dtype))
    tang = cphi[None, :, None] * t1[:, None, :] + sphi[None, :, None] * t2[:, None, :]
    return jnp.cos(beta) * normals[:, None, :] + jnp.sin(beta) * tang


def friction_cone_edges(normals: jax.Array, mu: float = 1.0, num_edges: int = 4) -> jax.Array:
    """Unit edges of the linearised friction cone of each contact, shape (C, num_edges, 3).

    normals: (C, 3) unit vectors from the hand into the object.
    e_ij = cos(b) n_i + sin(b) (cos(phi_j) t1_i + sin(phi_j) t2_i), b = atan(mu),
    phi_j = 2 pi j / num_edges, with (t1, t2) from :func:`tangent_basis`.
    """
    _checks.contacts_of(normals, "normals")
    _checks.check_mu(mu)
    num_edges = _checks.check_num_edges(num_edges)
    normals = _checks.as_float(normals, "normals", (None, 3))
    return _edges(normals, mu, num_edges)


def torque_primitives(edges: jax.Array, positions: jax.Array, com: jax.Array) -> jax.Array:
    """(p_i - com) x e_ij, shape (C, m, 3)."""
    r = positions - com[None, :]
    return jnp.cross(r[:, None, :], edges)
