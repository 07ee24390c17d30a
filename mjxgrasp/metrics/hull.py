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
:func:`inradius` enumerates all d-subsets (the reference; eps_w uses it).

Cone method (:func:`cone_inradius`, eps_f and eps_tau). The points come as C polygons, contact
l's m points being p_lj = a_l + cos(phi_j) b_l + sin(phi_j) c_l: a linear image of a regular
m-gon, so convex with the points in cyclic order. Two savings, same exactness argument:
- Support: u . p_lj = u.a_l + cos(phi_j) u.b_l + sin(phi_j) u.c_l, three dot products per contact
  instead of m (for m = 4 the max over j is max(|u.b_l|, |u.c_l|)).
- Candidates: a facet that contains two points of one polygon and is not the polygon's plane
  meets the polygon in an edge (consecutive points; a diagonal would have polygon points on both
  sides). So every facet is spanned by (i) a polygon's own three points, (ii) a polygon edge
  (j, j+1) and a point of another contact, or (iii) one point each of three contacts: C +
  C m (C-1) m + C(C,3) m^3 planes (2,919 for C = 7, m = 4, against C(28, 3) = 3,276) tested
  against C polygons instead of C m points. Collapsed polygons (segments, points) keep a
  consecutive pair of distinct points on the segment, so the argument holds there too.
Masked contacts are replaced by a copy of the first active one, which leaves the point set
unchanged and needs no masking in the inner loop.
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
        tables.append((np.array(rows_w, np.int32), np.array(rows_v, np.int32), np.array(rows_sign)))
    # Normal n_j = (-1)^(dim-1-j) * w_{dim-1}[all but j].
    last = {s: i for i, s in enumerate(itertools.combinations(range(dim), dim - 1))}
    idx = np.array([last[tuple(x for x in range(dim) if x != j)] for j in range(dim)], np.int32)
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


@functools.partial(jax.jit, static_argnames="chunk")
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
    # inf: no facet at all (every point on one line or at one spot).
    inside = (val > REL_TOL * scale) & (val < jnp.inf)
    # Differentiable recomputation from the facet's own points.
    fpts = points[row][None]
    n = hyperplane_normals(fpts)[0]
    nsq = jnp.sum(n * n)
    nn = jnp.sqrt(jnp.where(inside, nsq, 1.0))
    sgn = jnp.where(plus, 1.0, -1.0).astype(points.dtype)
    dist = sgn * jnp.dot(n, fpts[0, 0]) / nn
    eps = jnp.where(inside, dist, 0.0)
    return eps, inside


@functools.cache
def _phases(m: int) -> tuple[np.ndarray, np.ndarray]:
    phi = 2.0 * np.pi * np.arange(m) / m
    c, s = np.cos(phi), np.sin(phi)
    if m % 4 == 0:  # exact zeros and ones at the quarter turns
        c[m // 4 :: m // 2] = 0.0
        s[:: m // 2] = 0.0
    return c, s


def _cone_support(u, axes, m):
    """Max and min over all cone points of u . p, for unit rows u = (ux, uy, uz) (any shape).

    Contact l's points are a_l + cos(phi_j) b_l + sin(phi_j) c_l, so u . p_lj = u.a_l +
    cos(phi_j) u.b_l + sin(phi_j) u.c_l: three dot products per contact instead of m. For m = 4
    the extra term is +-u.b or +-u.c, whose max is max(|u.b|, |u.c|).
    """
    cphi, sphi = _phases(m)
    hi = lo = None
    for a, b, c in zip(*axes, strict=True):
        ua = u[0] * a[0] + u[1] * a[1] + u[2] * a[2]
        ub = u[0] * b[0] + u[1] * b[1] + u[2] * b[2]
        uc = u[0] * c[0] + u[1] * c[1] + u[2] * c[2]
        if m == 4:
            top = jnp.maximum(jnp.abs(ub), jnp.abs(uc))
            bottom = -top
        else:
            ts = [cphi[j] * ub + sphi[j] * uc for j in range(m)]
            top = functools.reduce(jnp.maximum, ts)
            bottom = -top if m % 2 == 0 else functools.reduce(jnp.minimum, ts)
        h, l_ = ua + top, ua + bottom
        hi = h if hi is None else jnp.maximum(hi, h)
        lo = l_ if lo is None else jnp.minimum(lo, l_)
    return hi, lo


def _plane_group(p1, p2, p3, axes, m, scale):
    """Best facet over the planes through the points p1[t], p2[t], p3[t]: (value, t).

    p1, p2, p3: (x, y, z) component arrays of one flat shape (T,), so the whole evaluation is
    one fused loop over T. The value is the min over both sides of the planes whose own points
    attain the support (a facet, up to REL_TOL), inf if none: the support h(u), an upper bound
    for every direction. No gradient: the caller passes constants and
    differentiates the chosen plane alone (a near-degenerate candidate's rsqrt overflows, and
    its zero cotangent times inf is NaN).
    """
    e1 = [b - a for a, b in zip(p1, p2, strict=True)]
    e2 = [c - a for a, c in zip(p1, p3, strict=True)]
    n = _cross_components(e1, e2)
    nsq = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
    ok = nsq > (1e-12 * scale**2) ** 2
    inv = jax.lax.rsqrt(jnp.where(ok, nsq, 1.0))
    own = (n[0] * p1[0] + n[1] * p1[1] + n[2] * p1[2]) * inv
    u = [x * inv for x in n]
    hi, lo = _cone_support(u, axes, m)
    tol = REL_TOL * scale
    v_hi = jnp.where(ok & (own >= hi - tol), hi, jnp.inf)
    v_lo = jnp.where(ok & (own <= lo + tol), -lo, jnp.inf)
    val = jnp.minimum(v_hi, v_lo)
    best = jnp.argmin(val)
    return val[best], best


def _cross_components(a, b):
    return [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]


def _flat(x, shape):
    return jnp.broadcast_to(x, shape).reshape(-1)


@functools.partial(jax.jit, static_argnames="num_edges")
def cone_inradius(
    apex: jax.Array, b: jax.Array, c: jax.Array, mask: jax.Array, num_edges: int
) -> tuple[jax.Array, jax.Array]:
    """Exact origin in-radius of the hull of C polygonal cone sections in 3-D.

    Contact l (of C, selected by ``mask``) has the m = num_edges points
    p_lj = apex_l + cos(phi_j) b_l + sin(phi_j) c_l, phi_j = 2 pi j / m; apex, b, c: (C, 3).
    Same result as :func:`inradius` on the C m points, from a smaller candidate set and a
    cheaper support (see module docstring). Returns (eps, inside).
    """
    n_c = apex.shape[0]
    m = num_edges
    cphi, sphi = (jnp.asarray(x, apex.dtype) for x in _phases(m))
    # A masked contact becomes a copy of the first active one: the point set is unchanged.
    first = jnp.argmax(mask)
    apex, b, c = (jnp.where(mask[:, None], x, x[first]) for x in (apex, b, c))
    pts = apex[:, None] + cphi[:, None] * b[:, None] + sphi[:, None] * c[:, None]  # (C, m, 3)
    scale = _scale(pts.reshape(-1, 3), jnp.ones(n_c * m, bool))
    # The facet is chosen on constants; only its own plane is differentiated (below).
    sg = jax.lax.stop_gradient
    axes = [[[x[i][k] for k in range(3)] for i in range(n_c)] for x in sg((apex, b, c))]
    # Component arrays (C, m): every candidate set below is a flat broadcast of these.
    xs = [sg(pts[..., k]) for k in range(3)]
    nx = [jnp.roll(x, -1, axis=1) for x in xs]
    # Each polygon's own plane (vertices 0, 1, 2), then edge (j, j+1) of contact l with every
    # point of every other contact, then one point each of three contacts.
    groups = [
        _plane_group(
            [x[:, 0] for x in xs], [x[:, 1] for x in xs], [x[:, 2] for x in xs], axes, m, scale
        )
    ]
    if n_c >= 2:
        others = np.array([[k for k in range(n_c) if k != i] for i in range(n_c)])
        shape = (n_c, m, n_c - 1, m)
        groups.append(
            _plane_group(
                [_flat(x[:, :, None, None], shape) for x in xs],
                [_flat(x[:, :, None, None], shape) for x in nx],
                [_flat(x[others][:, None], shape) for x in xs],
                axes,
                m,
                scale,
            )
        )
    if n_c >= 3:
        t = subsets(n_c, 3)
        shape = (t.shape[0], m, m, m)
        q = [[x[t[:, i]] for x in xs] for i in range(3)]  # 3 x (x, y, z) x (T, m)
        groups.append(
            _plane_group(
                [_flat(x[:, :, None, None], shape) for x in q[0]],
                [_flat(x[:, None, :, None], shape) for x in q[1]],
                [_flat(x[:, None, None, :], shape) for x in q[2]],
                axes,
                m,
                scale,
            )
        )
    vals, bests = (jnp.stack(x) for x in zip(*groups, strict=True))
    g = jnp.argmin(vals)
    val = vals[g]
    # inf: no facet at all (every point on one line or at one spot).
    inside = (val > REL_TOL * scale) & (val < jnp.inf)
    # The chosen plane's three points, from static tables of flat point indices per group.
    tables = _cone_plane_points(n_c, m)
    offsets = jnp.asarray(np.cumsum([0] + [tb.shape[0] for tb in tables[:-1]]), jnp.int32)
    row = jnp.asarray(np.concatenate(tables))[offsets[g] + bests[g].astype(jnp.int32)]
    p1, p2, p3 = (pts.reshape(-1, 3)[row[i]] for i in range(3))
    n = _cross_components(list(p2 - p1), list(p3 - p1))
    nsq = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
    nsq = jnp.where(inside, nsq, 1.0)
    # The facet's signed offset: +val on the side where the support is its max (hi), -val
    # where it is the min (lo), so |own| is the offset on the chosen side (never 0 inside).
    own = jnp.abs((n[0] * p1[0] + n[1] * p1[1] + n[2] * p1[2]) * jax.lax.rsqrt(nsq))
    # Value: the support h(u) found above; gradient: that of the facet's own offset.
    eps = sg(val) + (own - sg(own))
    return jnp.where(inside, eps, 0.0), inside


@functools.cache
def _cone_plane_points(n_c: int, m: int) -> tuple[np.ndarray, ...]:
    """Per candidate group of :func:`cone_inradius`, the flat indices l m + j of each plane's
    three points, (T_group, 3) in the group's candidate order."""
    l_, j = np.arange(n_c)[:, None], np.arange(m)[None, :]
    tables = [np.stack([np.arange(n_c) * m + k for k in range(3)], 1)]
    if n_c >= 2:
        others = np.array([[k for k in range(n_c) if k != i] for i in range(n_c)])
        shape = (n_c, m, n_c - 1, m)
        p1 = np.broadcast_to((l_ * m + j)[:, :, None, None], shape)
        p2 = np.broadcast_to((l_ * m + (j + 1) % m)[:, :, None, None], shape)
        p3 = np.broadcast_to((others * m)[:, None, :, None] + np.arange(m), shape)
        tables.append(np.stack([p1.reshape(-1), p2.reshape(-1), p3.reshape(-1)], 1))
    if n_c >= 3:
        t = subsets(n_c, 3)
        shape = (t.shape[0], m, m, m)
        ar = np.arange(m)
        p1 = np.broadcast_to((t[:, 0, None] * m + ar)[:, :, None, None], shape)
        p2 = np.broadcast_to((t[:, 1, None] * m + ar)[:, None, :, None], shape)
        p3 = np.broadcast_to((t[:, 2, None] * m + ar)[:, None, None, :], shape)
        tables.append(np.stack([p1.reshape(-1), p2.reshape(-1), p3.reshape(-1)], 1))
    return tuple(x.astype(np.int32) for x in tables)
