"""Physics steps/s: MJX-JAX, C through the jitted callback path, raw mujoco.rollout (one run).

Usage: .venv/bin/python bench/physics.py [--batch 64 256 1024] [--steps 200] [--no-mjx]
Prints one line per (object type, B) with steps/s and the ratios c/raw and c/mjx.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout

from mjxgrasp.physics import make_physics
from mjxgrasp.physics.scripted import object_ground_truth
from mjxgrasp.scene import build_mjcf, sample_object_params


def bench_backend(backend: str, t: int, b: int, nsub: int, nctrl: int) -> float:
    ph = make_physics(None, b, backend, types=np.full(b, t, np.int32))
    obj = sample_object_params(jax.random.PRNGKey(0), ph.types)
    goal = object_ground_truth(ph, obj)
    st = ph.init(obj, goal)
    u = jnp.concatenate([goal, jnp.full((b, 3), 1.5)], -1)
    run = jax.jit(lambda s: jax.lax.fori_loop(0, nctrl, lambda _, x: ph.step(x, u, nsub), s))
    jax.block_until_ready(run(st))
    t0 = time.perf_counter()
    jax.block_until_ready(run(st))
    return b * nsub * nctrl / (time.perf_counter() - t0)


def bench_raw(t: int, b: int, nsteps: int) -> float:
    m = mujoco.MjModel.from_xml_string(build_mjcf(t))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s0 = np.zeros((b, mujoco.mj_stateSize(m, spec)))
    mujoco.mj_getState(m, d, s0[0], spec)
    s0[:] = s0[0]
    ctrl = np.zeros((b, nsteps, m.nu))
    n = os.cpu_count() or 1
    with rollout.Rollout(nthread=n) as r:
        r.rollout(m, [mujoco.MjData(m) for _ in range(n)], s0, ctrl)
        t0 = time.perf_counter()
        r.rollout(m, [mujoco.MjData(m) for _ in range(n)], s0, ctrl)
        return b * nsteps / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, nargs="+", default=[64, 256, 1024])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--no-mjx", action="store_true")
    a = p.parse_args()
    for t, name in enumerate(("box", "cylinder", "sphere")):
        for b in a.batch:
            raw = bench_raw(t, b, a.steps)
            c = bench_backend("c", t, b, 10, a.steps // 10)
            mjx = 0.0 if a.no_mjx else bench_backend("mjx", t, b, 10, max(1, a.steps // 100))
            print(
                f"type={name} B={b} raw_rollout={raw:.0f} c_jit={c:.0f} mjx={mjx:.0f} "
                f"c/raw={c / raw:.2f} c/mjx={(c / mjx) if mjx else float('nan'):.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
