"""Pure-JAX Cholesky (no LAPACK), patched into MJX while it is traced.

Batched `jax.scipy.linalg.cho_factor` (LAPACK potrf under vmap) hung at random calls on this
CPU (SPEC 9); MJX calls it for the mass matrix (smooth.factor_m / solve_m, implicit) and in
the Newton solver. `unrolled_cholesky()` gives the pure-JAX versions below to the code that
MJX traces inside the block, in that thread only: other threads get the originals, and after
the block every caller does (MJX looks the functions up on jax.scipy.linalg, so the swap is
made there). For the small dense systems here (nv = 23) the loops are cheap.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import jax
import jax.numpy as jnp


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


class _Swap:
    """While any thread is inside `unrolled_cholesky()`, jax.scipy.linalg's cho_factor and
    cho_solve are dispatchers: the unrolled versions for the threads inside the block, the
    originals for every other thread. The last thread out puts the originals back."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.users = 0
        self.local = threading.local()
        self.original: tuple = ()

    def inside(self) -> bool:
        return getattr(self.local, "depth", 0) > 0

    def enter(self) -> None:
        mod = jax.scipy.linalg
        with self.lock:
            if self.users == 0:
                self.original = (mod.cho_factor, mod.cho_solve)
                mod.cho_factor, mod.cho_solve = _cho_factor_dispatch, _cho_solve_dispatch
            self.users += 1
        self.local.depth = getattr(self.local, "depth", 0) + 1

    def exit(self) -> None:
        self.local.depth -= 1
        mod = jax.scipy.linalg
        with self.lock:
            self.users -= 1
            if self.users == 0:
                # `original` stays set: a dispatcher fetched just before this still calls it
                mod.cho_factor, mod.cho_solve = self.original


_SWAP = _Swap()


def _cho_factor_dispatch(*args, **kwargs):
    if _SWAP.inside():
        return cho_factor(*args, **kwargs)
    return _SWAP.original[0](*args, **kwargs)


def _cho_solve_dispatch(*args, **kwargs):
    if _SWAP.inside():
        return cho_solve(*args, **kwargs)
    return _SWAP.original[1](*args, **kwargs)


@contextlib.contextmanager
def unrolled_cholesky() -> Iterator[None]:
    """Within the block (in this thread; nested blocks and other threads' blocks are fine),
    jax.scipy.linalg.cho_factor/cho_solve are the unrolled versions; after the last block, in
    every thread, they are the originals again (also when the block raised)."""
    _SWAP.enter()
    try:
        yield
    finally:
        _SWAP.exit()
