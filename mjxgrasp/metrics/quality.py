"""Wrench-space metrics eps_f, eps_tau, eps_w and force closure (thesis 4.1.1-4.1.2)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjxgrasp.metrics import _checks, hull
from mjxgrasp.metrics.cones import _edges, tangent_basis, torque_primitives

# 6-D subsets per lax.map chunk in eps_w (bounds memory; C(28, 6) = 376,740 subsets).
WRENCH_CHUNK = 8192


def _points_mask(mask, num_edges):
    return jnp.repeat(mask, num_edges)


def epsilon_force(normals, mask, mu: float = 1.0, num_edges: int = 4) -> jax.Array:
    """eps_f: radius of the largest origin-centred ball in conv(union of masked cone edges).

    normals: (C, 3) unit, from the hand into the object; mask: (C,) bool. Edges from
    :func:`friction_cone_edges`. 0 unless the origin is strictly inside a full-dimensional hull
    (so 0 for fewer than 2 contacts and for flat sets). Exact (see :mod:`hull`).
    """
    c = _checks.contacts_of(normals, "normals")
    _checks.check_mu(mu)
    m = _checks.check_num_edges(num_edges)
    normals = _checks.as_float(normals, "normals", (c, 3))
    mask = _checks.as_mask(mask, c)
    return _cone_ball(_cone_axes(normals, mu), mask, m)


def epsilon_torque(positions, normals, com, mask, mu: float = 1.0, num_edges: int = 4):
    """eps_tau: as :func:`epsilon_force` for the torques (p_i - com) x e_ij.

    positions: (C, 3) contact points, com: (3,) centre of mass, same frame as normals.
    """
    c = _checks.contacts_of(positions, "positions")
    _checks.check_mu(mu)
    m = _checks.check_num_edges(num_edges)
    positions = _checks.as_float(positions, "positions", (c, 3))
    normals = _checks.as_float(normals, "normals", (c, 3))
    com = _checks.as_float(com, "com", (3,))
    mask = _checks.as_mask(mask, c)
    r = positions - com[None, :]
    axes = tuple(jnp.cross(r, x) for x in _cone_axes(normals, mu))
    return _cone_ball(axes, mask, m)


def _cone_axes(normals, mu):
    """(cos(b) n, sin(b) t1, sin(b) t2): edge j is axes[0] + cos(phi_j) axes[1] + sin(phi_j) axes[2]."""
    t1, t2 = tangent_basis(normals)
    beta = jnp.arctan(jnp.asarray(mu, normals.dtype))
    return jnp.cos(beta) * normals, jnp.sin(beta) * t1, jnp.sin(beta) * t2


def _cone_ball(axes, mask, m):
    eps, _ = hull.cone_inradius(*axes, mask, m)
    return jnp.where(jnp.sum(mask) >= 2, eps, 0.0)


def _wrenches(positions, normals, com, mask, mu, num_edges, torque_scale):
    c = _checks.contacts_of(positions, "positions")
    _checks.check_mu(mu)
    _checks.check_torque_scale(torque_scale)
    m = _checks.check_num_edges(num_edges)
    positions = _checks.as_float(positions, "positions", (c, 3))
    normals = _checks.as_float(normals, "normals", (c, 3))
    com = _checks.as_float(com, "com", (3,))
    mask = _checks.as_mask(mask, c)
    edges = _edges(normals, mu, m)
    torques = torque_primitives(edges, positions, com) * jnp.asarray(torque_scale, edges.dtype)
    pts = jnp.concatenate([edges, torques], -1).reshape(-1, 6)
    return pts, _points_mask(mask, m), mask


def epsilon_wrench(
    positions, normals, com, mask, mu: float = 1.0, num_edges: int = 4, torque_scale: float = 1.0
) -> jax.Array:
    """eps_w (Ferrari-Canny, L1): in-radius of conv of the 6-D wrenches (e_ij, s (p_i-com) x e_ij).

    s = torque_scale. Exact, by enumerating 6-point subsets in lax.map chunks: costly
    (milliseconds per grasp, see docs/metrics.md); meant for evaluation, not training.
    """
    pts, active, mask = _wrenches(positions, normals, com, mask, mu, num_edges, torque_scale)
    eps, _ = hull.inradius(pts, active, chunk=WRENCH_CHUNK)
    return jnp.where(jnp.sum(mask) >= 2, eps, 0.0)


def force_closure(positions, normals, com, mask, mu: float = 1.0, num_edges: int = 4):
    """True when the origin is strictly inside the 6-D wrench hull (eps_w > 0), bool ()."""
    pts, active, mask = _wrenches(positions, normals, com, mask, mu, num_edges, 1.0)
    _, inside = hull.inradius(jax.lax.stop_gradient(pts), active, chunk=WRENCH_CHUNK)
    return inside & (jnp.sum(mask) >= 2)
