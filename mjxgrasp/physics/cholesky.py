"""Pure-JAX Cholesky (no LAPACK), patched into MJX while it is traced.

Batched `jax.scipy.linalg.cho_factor` (LAPACK potrf under vmap) hung at random calls on this
CPU (SPEC 9); MJX calls it for the mass matrix (smooth.factor_m / solve_m, implicit) and in
the Newton solver. `unrolled_cholesky()` swaps cho_factor/cho_solve for the pure-JAX versions
below during tracing only (the swap is undone on exit, so nothing else in the process sees it).
For the small dense systems here (nv = 23) the loops are cheap.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import jax
import jax.numpy as jnp

_LOCK = threading.RLock()


def cholesky_lower(a: jax.Array) -> jax.Array:
    """Lower factor L of a symmetric positive definite (n, n) matrix, a = L L^T.

    Column by column in a fori_loop (a small graph: fast to compile); columns >= j of L are
    still 0 when column j is made, so L @ L[j] sums over k < j only."""
    n = a.shape[-1]
    idx = jnp.arange(n)

    def body(j, lo):
        s = a[:, j] - lo @ lo[j]
        ljj = jnp.sqrt(jnp.maximum(s[j], 1e-30))
        col = jnp.where(idx > j, s / ljj, jnp.where(idx == j, ljj, 0.0))
        return lo.at[:, j].set(col)

    return jax.lax.fori_loop(0, n, body, jnp.zeros_like(a))


def _solve_lower(lo: jax.Array, b: jax.Array) -> jax.Array:
    """Forward substitution lo y = b for b of shape (n,) or (n, k)."""
    n = lo.shape[-1]

    def body(i, y):
        return y.at[i].set((b[i] - lo[i] @ y) / lo[i, i])

    return jax.lax.fori_loop(0, n, body, jnp.zeros_like(b))


def _solve_upper(up: jax.Array, b: jax.Array) -> jax.Array:
    """Back substitution up x = b."""
    n = up.shape[-1]

    def body(k, x):
        i = n - 1 - k
        return x.at[i].set((b[i] - up[i] @ x) / up[i, i])

    return jax.lax.fori_loop(0, n, body, jnp.zeros_like(b))


def cho_factor(a, lower: bool = False, overwrite_a: bool = False, check_finite: bool = True):
    """Drop-in for jax.scipy.linalg.cho_factor (unbatched, as MJX calls it under vmap)."""
    lo = cholesky_lower(jnp.asarray(a))
    return (lo if lower else jnp.swapaxes(lo, -1, -2)), lower


def cho_solve(c_and_lower, b, overwrite_b: bool = False, check_finite: bool = True):
    """Drop-in for jax.scipy.linalg.cho_solve."""
    c, lower = c_and_lower
    lo = c if lower else jnp.swapaxes(c, -1, -2)
    y = _solve_lower(lo, jnp.asarray(b))
    return _solve_upper(jnp.swapaxes(lo, -1, -2), y)


@contextlib.contextmanager
def unrolled_cholesky() -> Iterator[None]:
    """Within the block, jax.scipy.linalg.cho_factor/cho_solve are the unrolled versions."""
    mod = jax.scipy.linalg
    with _LOCK:
        old = (mod.cho_factor, mod.cho_solve)
        mod.cho_factor, mod.cho_solve = cho_factor, cho_solve
        try:
            yield
        finally:
            mod.cho_factor, mod.cho_solve = old
