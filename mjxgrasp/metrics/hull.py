"""Exact in-radius of the convex hull of a point set about the origin, in 3-D and 6-D.

Method. For a convex polytope K = conv(P) with the origin strictly inside, the radius of the
largest origin-centred ball in K is eps = min over unit u of h(u), h(u) = max_k u . p_k (the
support function), and the minimum is attained at the outward normal of the closest facet.
Every facet is spanned by d points of P (d = dimension), so

    eps = min over d-subsets S of P, over both signs s, of h(s * n_S / |n_S|),

where n_S is the normal of the hyperplane through S, restricted to the sides where S itself
attains the support (S spans a facet, up to a 1e-6 relative tolerance). Any unit direction gives
an upper bound h(u) >= eps, so rounding in n_S (near-degenerate subsets) can never produce a
value below the true eps; the exact facet normals attain it. When the origin is outside or on the boundary, or
the set is flat, some facet direction has h <= 0, and the result is 0. This is exact (no
sampling); it agrees with Qhull's facet offsets to float rounding.

The chosen subset and sign are picked under ``stop_gradient``; the returned value is then
recomputed from the subset's own points, so gradients flow to the facet's points.
"""

from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

# Relative threshold for "strictly inside": eps below REL_TOL * (point-set scale) reads as 0.
REL_TOL = 1e-6


@functools.cache
def subsets(n: int, k: int) -> np.ndarray:
    """All k-subsets of range(n) as an (n choose k, k) int32 array (static under jit)."""
    if n < k:
        return np.zeros((0, k), np.int32)
    return np.array(list(itertools.combinations(range(n), k)), np.int32).reshape(-1, k)


def _scale(points: jax.Array, active: jax.Array) -> jax.Array:
    r = jnp.sum(points * points, -1)
    return jax.lax.stop_gradient(jnp.sqrt(jnp.max(jnp.where(active, r, 0.0))))


def _support_minmax(u: jax.Array, points: jax.Array, active: jax.Array) -> tuple:
    """max_k and min_k of u . p_k over active points, for rows of u (T, d).

    Unrolled over the points with component arrays, so XLA fuses it into one loop over T
    without materialising the (T, N) products.
    """
    comps = [u[:, c] for c in range(u.shape[1])]
    hi = lo = None
    for k in range(points.shape[0]):
        s = comps[0] * points[k, 0]
        for c in range(1, len(comps)):
            s = s + comps[c] * points[k, c]
        s_hi = jnp.where(active[k], s, -jnp.inf)
        s_lo = jnp.where(active[k], s, jnp.inf)
        hi = s_hi if hi is None else jnp.maximum(hi, s_hi)
        lo = s_lo if lo is None else jnp.minimum(lo, s_lo)
    return hi, lo


def _cross3(a: jax.Array, b: jax.Array) -> jax.Array:
    return jnp.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


@functools.cache
def _wedge_tables(dim: int):
    """Index/sign tables for w_{k+1} = w_k ^ v over k-subsets of range(dim)."""
    tables = []
    for k in range(1, dim - 1):
        prev = {s: i for i, s in enumerate(itertools.combinations(range(dim), k))}
        rows_w, rows_v, rows_sign = [], [], []
        for big in itertools.combinations(range(dim), k + 1):
            iw, iv, sg = [], [], []
            for s in big:
                rest = tuple(x for x in big if x != s)
                iw.append(prev[rest])
                iv.append(s)
                sg.append((-1.0) ** sum(1 for x in rest if x > s))
            rows_w.append(iw)
            rows_v.append(iv)
            rows_sign.append(sg)
        tables.append((np.array(rows_w), np.array(rows_v), np.array(rows_sign)))
    # Normal n_j = (-1)^(dim-1-j) * w_{dim-1}[all but j].
    last = {s: i for i, s in enumerate(itertools.combinations(range(dim), dim - 1))}
    idx = np.array([last[tuple(x for x in range(dim) if x != j)] for j in range(dim)])
    sign = np.array([(-1.0) ** (dim - 1 - j) for j in range(dim)])
    return tables, idx, sign


def hyperplane_normals(pts: jax.Array) -> jax.Array:
    """Normals of the hyperplanes through d points in R^d; pts (T, d, d) -> (T, d), unnormalised.

    d = 3 uses the cross product; larger d the generalised cross product of the d-1 edge
    vectors, built as a chain of wedge products from static index tables.
    """
    dim = pts.shape[-1]
    v = pts[:, 1:, :] - pts[:, :1, :]
    if dim == 3:
        return _cross3(v[:, 0], v[:, 1])
    tables, idx, sign = _wedge_tables(dim)
    w = v[:, 0]
    for step, (iw, iv, sg) in enumerate(tables):
        vk = v[:, step + 1]
        w = jnp.sum(w[:, iw] * vk[:, iv] * jnp.asarray(sg, pts.dtype), axis=-1)
    return w[:, idx] * jnp.asarray(sign, pts.dtype)


def _chunk_best(points, active, subset_idx, scale):
    """Best (value, subset row, sign) over the given subsets."""
    dim = points.shape[1]
    # Vertex coordinates by constant one-hot matmuls: far faster than a gather under vmap.
    onehot = jax.nn.one_hot(subset_idx, points.shape[0], dtype=points.dtype)  # (T, d, N)
    pts = jnp.einsum("tvn,nc->tvc", onehot, points)  # (T, d, d)
    n = hyperplane_normals(pts)
    nn = jnp.sqrt(jnp.sum(n * n, -1))
    ok = jnp.all(active[subset_idx], axis=1) & (nn > 1e-12 * scale ** (dim - 1))
    u = n / jnp.where(ok, nn, 1.0)[:, None]
    hi, lo = _support_minmax(u, points, active)
    # A side counts only when the subset's own points are the support there (a facet), so
    # the value can be recomputed from those points.
    own = jnp.sum(u * pts[:, 0], -1)
    tol = REL_TOL * scale
    hi_ok = ok & (own >= hi - tol)
    lo_ok = ok & (own <= lo + tol)
    v_hi = jnp.where(hi_ok, hi, jnp.inf)
    v_lo = jnp.where(lo_ok, -lo, jnp.inf)
    plus = v_hi <= v_lo
    val = jnp.minimum(v_hi, v_lo)
    best = jnp.argmin(val)
    return val[best], best, plus[best]


def inradius(
    points: jax.Array, active: jax.Array, chunk: int | None = None
) -> tuple[jax.Array, jax.Array]:
    """Exact origin in-radius of conv(points[active]) in 3-D or 6-D.

    points: (N, d); active: (N,) bool. Returns (eps, inside): eps >= 0, 0 unless the origin is
    strictly inside a full-dimensional hull; inside = eps > 0. ``chunk`` splits the d-subsets
    into lax.map chunks of that many rows (bounds memory for d = 6).
    """
    n_pts, dim = points.shape
    idx_all = subsets(n_pts, dim)
    if idx_all.shape[0] == 0:
        zero = jnp.zeros((), points.dtype)
        return zero, jnp.zeros((), bool)
    scale = _scale(points, active)
    sg_points = jax.lax.stop_gradient(points)
    if chunk is None or chunk >= idx_all.shape[0]:
        val, best, plus = _chunk_best(sg_points, active, jnp.asarray(idx_all), scale)
        row = idx_all[0] * 0 + jnp.asarray(idx_all)[best]
    else:
        pad = (-idx_all.shape[0]) % chunk
        # Padding rows repeat subset 0; harmless duplicates.
        idx_pad = np.concatenate([idx_all, np.repeat(idx_all[:1], pad, 0)]).reshape(-1, chunk, dim)
        vals, bests, pluses = jax.lax.map(
            lambda ix: _chunk_best(sg_points, active, ix, scale), jnp.asarray(idx_pad)
        )
        c = jnp.argmin(vals)
        val, plus = vals[c], pluses[c]
        row = jnp.asarray(idx_pad)[c, bests[c]]
    inside = val > REL_TOL * scale
    # Differentiable recomputation from the facet's own points.
    fpts = points[row][None]
    n = hyperplane_normals(fpts)[0]
    nsq = jnp.sum(n * n)
    nn = jnp.sqrt(jnp.where(inside, nsq, 1.0))
    sgn = jnp.where(plus, 1.0, -1.0).astype(points.dtype)
    dist = sgn * jnp.dot(n, fpts[0, 0]) / nn
    eps = jnp.where(inside, dist, 0.0)
    return eps, inside
