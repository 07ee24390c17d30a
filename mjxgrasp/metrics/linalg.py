"""Pseudoinverse by one-sided Jacobi SVD in plain JAX ops (no LAPACK custom call).

jaxlib's batched LAPACK kernels on CPU (gesdd behind `jnp.linalg.pinv`, potrf behind
`cho_factor`) split their batch over XLA's intra-op thread pool and block until the pieces
finish. When every worker of that pool is itself inside such a kernel (two host devices on
two cores, or two independent kernels scheduled at once), nobody is left to run the pieces and
the program deadlocks (docs/benchmarks.md, issue 15: both `tf_XLAEigen` workers parked in
`jax::ParallelBatchMap` under `lapack_sgesdd_ffi`). The grasp matrices here are 6 x 3C, so a
fixed number of Jacobi sweeps over their 6 rows is cheap, exact to float32 rounding, and
compiles to ordinary element-wise work that any device layout can run.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

# cyclic one-sided Jacobi converges quadratically; for up to 8 orthogonalised columns 10
# sweeps reach float32 rounding from any start (tests/test_metrics.py checks against float64)
JACOBI_SWEEPS = 10


def _round_robin(n: int) -> np.ndarray:
    """(n - 1, n // 2, 2) disjoint column pairs per round; together each pair exactly once."""
    players = list(range(n))
    rounds = []
    for _ in range(n - 1):
        rounds.append([(players[i], players[n - 1 - i]) for i in range(n // 2)])
        players = [players[0], players[-1], *players[1:-1]]
    return np.asarray(rounds, np.int32)


def _rows(x: jax.Array, index: np.ndarray) -> jax.Array:
    """x[index] for a static index list, as slices (XLA CPU fuses these; a gather it does not)."""
    return jnp.concatenate([x[int(r) : int(r) + 1] for r in index], 0)


def _orthogonalise(r: jax.Array, sweeps: int) -> tuple[jax.Array, jax.Array]:
    """Rows of r (k, L), k even, rotated to be mutually orthogonal: returns (v^T r, v^T).

    Each round rotates k / 2 disjoint row pairs at once: the rows are kept ordered as
    (first of each pair..., second of each pair...), so a round is two half-blocks.
    """
    k = r.shape[0]
    half = k // 2
    rounds = _round_robin(k)
    orders = [np.concatenate([p[:, 0], p[:, 1]]) for p in rounds]
    # gathers from the previous round's order to the next; the last one restores 0..k-1
    steps = [
        np.argsort(prev)[nxt]
        for prev, nxt in zip([np.arange(k), *orders[:-1]], orders, strict=True)
    ]
    restore = np.argsort(orders[-1])
    eps, tiny = jnp.finfo(r.dtype).eps, jnp.finfo(r.dtype).tiny

    # rows this small are below pinv's cut-off whatever happens to them; rotating two of them
    # into each other only amplifies rounding (and their gradients, without bound)
    negligible = (eps * eps) * jnp.sum(r * r)

    def rotate(r, vt):
        ri, rj = r[:half], r[half:]
        alpha = jnp.sum(ri * ri, 1, keepdims=True)
        beta = jnp.sum(rj * rj, 1, keepdims=True)
        gamma = jnp.sum(ri * rj, 1, keepdims=True)
        # the rotation that zeroes gamma (Hestenes): t = tan of its angle, written without
        # (beta - alpha) / gamma so that it and its gradient stay finite as gamma -> 0
        skip = (jnp.abs(gamma) <= tiny + eps * jnp.sqrt(alpha * beta)) | (
            alpha + beta <= negligible
        )
        # skipped pairs get harmless stand-ins: a gradient masked out by a where is still
        # computed, and hypot's at (0, 0) is NaN
        d = jnp.where(skip, 1.0, beta - alpha)
        g = jnp.where(skip, 0.0, gamma)
        t = jnp.where(d >= 0, 2.0, -2.0) * g / (jnp.abs(d) + jnp.hypot(d, 2.0 * g))
        c = jax.lax.rsqrt(1.0 + t * t)
        s = c * t
        vi, vj = vt[:half], vt[half:]
        r = jnp.concatenate([c * ri - s * rj, s * ri + c * rj], 0)
        vt = jnp.concatenate([c * vi - s * vj, s * vi + c * vj], 0)
        return r, vt

    def sweep(_, carry):
        r, vt = carry
        for step in steps:
            r, vt = rotate(_rows(r, step), _rows(vt, step))
        return _rows(r, restore), _rows(vt, restore)

    vt = jnp.eye(k, dtype=r.dtype)
    return jax.lax.fori_loop(0, sweeps, sweep, (r, vt))


def pinv(a: jax.Array, sweeps: int = JACOBI_SWEEPS) -> jax.Array:
    """Moore-Penrose pseudoinverse of one (m, n) matrix (vmap it for batches).

    The same cut-off as `jnp.linalg.pinv`: singular values at most 10 max(m, n) eps times the
    largest count as zero.
    """
    a = jnp.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"pinv takes one (m, n) matrix (vmap for batches), got shape {a.shape}")
    if not jnp.issubdtype(a.dtype, jnp.floating):
        a = a.astype(jnp.float32)
    m, n = a.shape
    # orthogonalise the shorter side: the rows of a (m, n) when m <= n, else those of a^T
    rows = a if m <= n else a.T
    k = rows.shape[0]
    if k % 2:
        rows = jnp.concatenate([rows, jnp.zeros((1, rows.shape[1]), rows.dtype)], 0)
    r, vt = _orthogonalise(rows, sweeps)
    r, vt = r[:k], vt[:k, :k]
    # rows = v^T-rotated back: rows = v r with r's rows orthogonal (r = S U^T), so
    # pinv(rows) = r^T diag(1 / s^2) v^T
    # squared singular values throughout: no sqrt, so gradients stay finite at zero rows
    s_sq = jnp.sum(r * r, 1)
    rtol = 10.0 * max(m, n) * jnp.finfo(a.dtype).eps
    keep = s_sq > rtol * rtol * jnp.max(s_sq)
    inv_sq = jnp.where(keep, 1.0 / jnp.where(keep, s_sq, 1.0), 0.0)
    p = (r.T * inv_sq[None, :]) @ vt  # (columns of rows, k)
    return p if m <= n else p.T
