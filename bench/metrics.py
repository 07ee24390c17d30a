"""Throughput of the jitted, vmapped metrics against a per-grasp numpy + scipy Qhull loop.

Prints one line per method: grasps/s for eps_f + eps_tau (JAX: the default cone method and the
reference enumeration of all point triples, at each batch size; the Qhull loop), each with its
ratio to the Qhull loop timed in the same run, then the same for delta_task.
Usage: .venv/bin/python bench/metrics.py [--batch 256 4096] [--contacts 7] [--loop 256]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial import ConvexHull, QhullError

import mjxgrasp.metrics as M
from mjxgrasp.metrics import hull
from mjxgrasp.metrics.cones import torque_primitives


def grasps(rng, batch, c):
    dirs = rng.normal(size=(batch, c, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    com = rng.normal(size=(batch, 3)) * 0.01
    pos = com[:, None] + 0.05 * dirs
    nrm = -dirs + 0.3 * rng.normal(size=dirs.shape)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    forces = nrm * rng.uniform(0, 5, size=(batch, c, 1)) + rng.normal(size=dirs.shape)
    mask = np.ones((batch, c), bool)
    return pos, nrm, com, mask, forces


def qhull_eps(points):
    try:
        return max(0.0, -ConvexHull(points).equations[:, -1].max())
    except QhullError:
        return 0.0


def ref_eps_pair(pos, nrm, com, mu=1.0, m=4):
    ref = np.where((np.abs(nrm[:, 2]) < 0.9)[:, None], [0.0, 0, 1], [1.0, 0, 0])
    t1 = ref - (ref * nrm).sum(1, keepdims=True) * nrm
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(nrm, t1)
    b = np.arctan(mu)
    phi = 2 * np.pi * np.arange(m) / m
    e = np.cos(b) * nrm[:, None] + np.sin(b) * (
        np.cos(phi)[None, :, None] * t1[:, None] + np.sin(phi)[None, :, None] * t2[:, None]
    )
    tau = np.cross((pos - com)[:, None], e)
    return qhull_eps(e.reshape(-1, 3)), qhull_eps(tau.reshape(-1, 3))


def ref_delta_task(forces, pos, nrm, com, w, mu=1.0):
    ref = np.where((np.abs(nrm[:, 2]) < 0.9)[:, None], [0.0, 0, 1], [1.0, 0, 0])
    t1 = ref - (ref * nrm).sum(1, keepdims=True) * nrm
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    rot = np.stack([nrm, t1, np.cross(nrm, t1)], -1)
    r = pos - com
    torque = np.cross(r[:, None, :], np.swapaxes(rot, 1, 2))  # rows: r x column
    g = np.concatenate([rot, np.swapaxes(torque, 1, 2)], 1).transpose(1, 0, 2).reshape(6, -1)
    lam = (np.linalg.pinv(g) @ w).reshape(-1, 3)
    f = forces + np.einsum("cij,cj->ci", rot, lam)
    fn = (f * nrm).sum(1)
    mag = np.linalg.norm(f, axis=1)
    marg = mu * fn - np.sqrt(np.maximum(mag**2 - fn**2, 0))
    return (mag * marg).sum() / mag.sum()


def enumeration_pair(p, n, c, m):
    """eps_f, eps_tau by the reference enumeration of all point triples (hull.inradius)."""
    e = M.friction_cone_edges(n)
    active = jnp.repeat(m, e.shape[1])
    ok = jnp.sum(m) >= 2
    pts = (e, torque_primitives(e, p, c))
    return tuple(jnp.where(ok, hull.inradius(x.reshape(-1, 3), active)[0], 0.0) for x in pts)


def timed(fn, *args, repeats=3):
    jax.block_until_ready(fn(*args))  # compile
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, nargs="+", default=[256, 4096])
    ap.add_argument("--contacts", type=int, default=7)
    ap.add_argument("--loop", type=int, default=256, help="grasps timed in the reference loop")
    args = ap.parse_args()
    big = max(args.batch)
    rng = np.random.default_rng(0)
    pos, nrm, com, mask, forces = grasps(rng, big, args.contacts)
    w = np.array([[0.0, 0, 2.943, 0, 0, 0]])
    jpos, jnrm, jcom, jforces = (jnp.asarray(x, jnp.float32) for x in (pos, nrm, com, forces))
    jmask, jw = jnp.asarray(mask), jnp.asarray(w, jnp.float32)

    k = min(args.loop, big)
    t0 = time.perf_counter()
    ref_e = np.array([ref_eps_pair(pos[i], nrm[i], com[i]) for i in range(k)])
    g_ref = k / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    ref_d = [ref_delta_task(forces[i], pos[i], nrm[i], com[i], w[0]) for i in range(k)]
    g_rdt = k / (time.perf_counter() - t0)
    plat = jax.devices()[0].platform
    print(f"C={args.contacts} {plat}: eps_f+eps_tau qhull loop {g_ref:.0f} grasps/s (1.00x)")

    methods = {
        "cone (default)": lambda p, n, c, m: (M.epsilon_force(n, m), M.epsilon_torque(p, n, c, m)),
        "enumeration": enumeration_pair,
    }
    for name, fn in methods.items():
        f = jax.jit(jax.vmap(fn))
        for b in sorted(args.batch):
            a = (jpos[:b], jnrm[:b], jcom[:b], jmask[:b])
            g = b / timed(f, *a, repeats=3 if name.startswith("cone") else 1)
            ef, et = (np.asarray(x)[:k] for x in f(*a))
            kk = min(k, b)
            err = max(np.abs(ef[:kk] - ref_e[:kk, 0]).max(), np.abs(et[:kk] - ref_e[:kk, 1]).max())
            print(
                f"C={args.contacts} B={b} {plat}: eps_f+eps_tau {name} {g:.0f} grasps/s, "
                f"{g / g_ref:.2f}x qhull loop (max |diff| {err:.1e} on {kk})"
            )

    dtask = jax.jit(jax.vmap(lambda f, p, n, c, m: M.delta_task(f, p, n, c, m, jw)))
    t_dt = timed(dtask, jforces, jpos, jnrm, jcom, jmask)
    derr = np.abs(np.asarray(dtask(jforces, jpos, jnrm, jcom, jmask))[:k] - ref_d).max()
    print(
        f"C={args.contacts} B={big} {plat}: delta_task jax {big / t_dt:.0f} grasps/s, "
        f"numpy loop {g_rdt:.0f} grasps/s, {big / t_dt / g_rdt:.1f}x (max |diff| {derr:.1e})"
    )


if __name__ == "__main__":
    main()
