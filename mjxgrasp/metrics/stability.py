"""Grasp matrix and the force-based metrics delta_cur and delta_task (thesis 4.1.3)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjxgrasp.metrics import _checks
from mjxgrasp.metrics.cones import contact_frames, safe_norm
from mjxgrasp.metrics.linalg import pinv


def _cross_matrix(r: jax.Array) -> jax.Array:
    """S(r) with S(r) v = r x v, for rows of r (C, 3) -> (C, 3, 3)."""
    z = jnp.zeros_like(r[:, 0])
    return jnp.stack(
        [
            jnp.stack([z, -r[:, 2], r[:, 1]], -1),
            jnp.stack([r[:, 2], z, -r[:, 0]], -1),
            jnp.stack([-r[:, 1], r[:, 0], z], -1),
        ],
        axis=-2,
    )


def _grasp_matrix(positions, normals, com, mask):
    rot = contact_frames(normals)  # (C, 3, 3), columns n, t1, t2
    torque = _cross_matrix(positions - com[None, :]) @ rot
    blocks = jnp.concatenate([rot, torque], axis=1)  # (C, 6, 3)
    blocks = jnp.where(mask[:, None, None], blocks, 0.0)
    return jnp.transpose(blocks, (1, 0, 2)).reshape(6, -1), rot


def grasp_matrix(positions, normals, com, mask) -> jax.Array:
    """Hard-finger grasp matrix G (6, 3C), Prattichizzo & Trinkle (thesis eqs 4.26-4.31).

    G = [G_1 ... G_C], G_i = [R_i ; S(p_i - com) R_i], R_i = [n_i t1_i t2_i] (contact frame,
    tangents from :func:`mjxgrasp.metrics.tangent_basis`); columns of masked-out contacts are 0.
    G @ lambda is the object wrench (force; torque about com) of contact forces lambda_i given
    in the contact frames. positions, normals (unit, hand into object) and com in one frame.
    """
    c = _checks.contacts_of(positions, "positions")
    positions = _checks.as_float(positions, "positions", (c, 3))
    normals = _checks.as_float(normals, "normals", (c, 3))
    com = _checks.as_float(com, "com", (3,))
    mask = _checks.as_mask(mask, c)
    return _grasp_matrix(positions, normals, com, mask)[0]


def _margins(forces, normals, mu):
    fn = jnp.sum(forces * normals, -1)
    ft_sq = jnp.sum(forces * forces, -1) - fn * fn
    pos = ft_sq > 0
    ft = jnp.where(pos, jnp.sqrt(jnp.where(pos, ft_sq, 1.0)), 0.0)
    return mu * fn - ft


def tangential_margins(forces, normals, mu: float = 1.0) -> jax.Array:
    """Tangential force margin of each contact, mu (f.n) - sqrt(|f|^2 - (f.n)^2), shape (C,).

    Thesis eq 4.19: how much more tangential force contact i resists before slipping (negative
    outside the friction cone). forces: (C, 3) applied by the hand to the object; normals:
    (C, 3) unit, hand into object; same frame.
    """
    c = _checks.contacts_of(forces, "forces")
    _checks.check_mu(mu)
    forces = _checks.as_float(forces, "forces", (c, 3))
    normals = _checks.as_float(normals, "normals", (c, 3))
    return _margins(forces, normals, jnp.asarray(mu, forces.dtype))


def _delta(forces, normals, mask, mu):
    mag = jnp.where(mask, safe_norm(forces), 0.0)
    num = jnp.sum(mag * jnp.where(mask, _margins(forces, normals, mu), 0.0))
    den = jnp.sum(mag)
    pos = den > 0
    return jnp.where(pos, num / jnp.where(pos, den, 1.0), 0.0)


def delta_cur(forces, normals, mask, mu: float = 1.0) -> jax.Array:
    """delta_cur = sum_i |f_i| m_i / sum_i |f_i| over masked contacts (thesis eqs 4.19-4.24).

    m_i from :func:`tangential_margins`. Numerator and denominator run over the same masked
    contacts (a contact pulling on the object counts, with its negative margin). 0, never NaN,
    when no contact is masked in or every masked force is 0.
    """
    c = _checks.contacts_of(forces, "forces")
    _checks.check_mu(mu)
    forces = _checks.as_float(forces, "forces", (c, 3))
    normals = _checks.as_float(normals, "normals", (c, 3))
    mask = _checks.as_mask(mask, c)
    return _delta(forces, normals, mask, jnp.asarray(mu, forces.dtype))


def task_forces(forces, positions, normals, com, mask, task_wrenches) -> jax.Array:
    """Anticipated contact forces f_cur + f_add for each task wrench, shape (q, C, 3).

    lambda = pinv(G) w (SVD pseudoinverse, thesis eq 4.34; a Jacobi SVD, metrics/linalg.py),
    f_add_i = R_i lambda_i; each task wrench separately, the measured forces untouched.
    """
    return _task_forces(*_task_arguments(forces, positions, normals, com, mask, task_wrenches))


def _task_arguments(forces, positions, normals, com, mask, task_wrenches):
    """The task-force arguments checked for shape and cast to the float dtype."""
    c = _checks.contacts_of(forces, "forces")
    return (
        _checks.as_float(forces, "forces", (c, 3)),
        _checks.as_float(positions, "positions", (c, 3)),
        _checks.as_float(normals, "normals", (c, 3)),
        _checks.as_float(com, "com", (3,)),
        _checks.as_mask(mask, c),
        _checks.as_float(task_wrenches, "task_wrenches", (None, 6)),
    )


def _task_forces(forces, positions, normals, com, mask, task_wrenches):
    g, rot = _grasp_matrix(positions, normals, com, mask)
    lam = task_wrenches @ pinv(g).T  # (q, 3C)
    lam = lam.reshape(lam.shape[0], -1, 3)
    f_add = jnp.einsum("cij,qcj->qci", rot, lam)
    f_add = jnp.where(mask[None, :, None], f_add, 0.0)
    return jnp.where(mask[None, :, None], forces[None], 0.0) + f_add


def delta_task(forces, positions, normals, com, mask, task_wrenches, mu: float = 1.0) -> jax.Array:
    """delta_task = min over task wrenches w of delta(f_cur + f_add(w)) (thesis eqs 4.34-4.37).

    task_wrenches: (q, 6) wrenches (force; torque about com) that the contact forces must
    supply, G f_add = w. For lifting against gravity along -z that is w = (0, 0, m g, 0, 0, 0):
    the upward force the grasp has to add (the object wrench to resist is -w; the thesis writes
    it as (0, 0, -f_g, 0, 0, 0) with f_g the gravity force vector's z component). Frames as in
    :func:`grasp_matrix`; forces are applied by the hand to the object. 0 with no contact.
    """
    _checks.check_mu(mu)
    forces, positions, normals, com, mask, task_wrenches = _task_arguments(
        forces, positions, normals, com, mask, task_wrenches
    )
    if task_wrenches.shape[0] == 0:
        raise ValueError("task_wrenches must have shape (q, 6) with q >= 1, got (0, 6)")
    f_task = _task_forces(forces, positions, normals, com, mask, task_wrenches)
    mu = jnp.asarray(mu, forces.dtype)
    deltas = jax.vmap(lambda f: _delta(f, normals, mask, mu))(f_task)
    return jnp.min(deltas)
